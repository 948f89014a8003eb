"""A trial's frames MCAP as a rerun recording (``trunkstab view --mcap FILE``; rerun-sdk 0.41).

The MCAP is the one ``trunkstab frames ... --mcap FILE`` (or the lift stage) writes
(:mod:`pipeline.io.frames_log`), recognised by its ``/frames/summary`` channel
(:func:`is_frames_mcap`). One timeline, ``trial_time`` (duration: the MCAP's log time, from
the trial's first frame); every temporal row is one MCAP message sent with ``send_columns``
(deterministic content).

Entity paths: the model animated over the lift, ``/spine/origins`` (body origins),
``/spine/levels`` (level centres), ``/spine/chain`` (pelvis origin through the level centres
to the torso origin), ``/spine/arms`` (shoulder, elbow, grip), ``/muscles/<fascicle>`` (path,
radius and colour by force as in the subject viewer), ``/loads/<level>`` (compression arrow),
``/loads/hand`` (the hand load); plots, all ``Scalars``: ``/l5s1/extension_moment_nm``,
``/l5s1/compression_n``, ``/l5s1/shear_n``, ``/l5s1/inertial_moment_nm``,
``/levels/<level>/compression_n``, ``/stability/{sm_hand_n,critical_q}`` (frames where
computed); text: ``/results/summary``, ``/results/about``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from pipeline.io.frames_log import SUMMARY_TOPIC
from pipeline.io.mcap_log import read_channel_metadata
from pipeline.viewer.read import read_topics
from pipeline.viewer.recording import APPLICATION_ID, write_rrd
from pipeline.viewer.style import (
    COMPRESSION_RGB,
    EYE_POSITION_M,
    EYE_TARGET_M,
    GRID_SPACING_M,
    GRID_Z_M,
    HAND_LOAD,
    LOAD_SCALE_M_PER_N,
    MUSCLE_MIN_RADIUS_M,
    MUSCLE_RADIUS_M_PER_N,
    SHEAR_RGB,
    SILENT,
    force_colour,
)

__all__ = ["TRIAL_TIMELINE", "FramesLog", "is_frames_mcap", "read_frames_log", "log_frames",
           "default_blueprint", "open_recording", "save_frames_recording"]

TRIAL_TIMELINE = "trial_time"
REQUIRED = ("/frames/segments", "/frames/levels", "/frames/muscles", "/frames/hand",
            "/frames/l5s1")
_BONE = (226, 214, 190)
_ORIGIN = (90, 90, 90)
_MOMENT = (40, 40, 40)
_INERTIAL = (110, 60, 190)


@dataclass
class FramesLog:
    path: Path
    summary: dict
    topics: dict[str, tuple[np.ndarray, list[dict]]]  # topic -> (t ns, payloads), time order
    notes: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        s = self.summary
        return (f"{Path(str(s.get('source', '?')).split(' + ')[0]).name}: {s.get('frames')} "
                f"frames, {'dynamic' if s.get('dynamic') else 'quasi-static'}, "
                f"{s.get('recruitment')}")


def is_frames_mcap(path: str | Path) -> bool:
    try:
        return SUMMARY_TOPIC in read_channel_metadata(path)
    except Exception:  # not an MCAP or damaged: the subject reader reports it
        return False


def read_frames_log(path: str | Path) -> FramesLog:
    path = Path(path)
    found = read_topics(path, kind="frames", required=(SUMMARY_TOPIC, *REQUIRED),
                        written_by="trunkstab frames --mcap FILE")
    summary = dict(found.pop(SUMMARY_TOPIC)[0][1])
    topics = {}
    for topic, rows in found.items():
        rows.sort(key=lambda r: r[0])
        topics[topic] = (np.array([t for t, _ in rows], dtype=np.int64), [m for _, m in rows])
    notes = []
    if summary.get("unsolved"):
        notes.append(f"{summary['unsolved']} frame(s) unsolved (their loads are drawn; see "
                     "the results table's status and residual columns)")
    if "/frames/stability" not in topics:
        notes.append("no margins in this trial (trunkstab frames --stability-every N)")
    return FramesLog(path=path, summary=summary, topics=topics, notes=notes)


def _xyz(points) -> np.ndarray:
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack([p, np.zeros(len(p))])


def _index(t_ns: np.ndarray) -> list:
    return [rr.TimeColumn(TRIAL_TIMELINE, duration=t_ns.astype("timedelta64[ns]"))]


def _esc(name: str) -> str:
    return rr.escape_entity_path_part(name)


def _scalars(rec, entity: str, name: str, t_ns, values, colour=None, points=False) -> None:
    style = rr.SeriesLines(names=name, widths=1.5, **({"colors": [colour]} if colour else {}))
    if points:
        rec.log(entity, style, rr.SeriesPoints(names=name, marker_sizes=3.0,
                                               **({"colors": [colour]} if colour else {})),
                static=True)
    else:
        rec.log(entity, style, static=True)
    v = np.array([np.nan if x is None else x for x in values], dtype=float)
    rec.send_columns(entity, indexes=_index(np.asarray(t_ns)),
                     columns=rr.Scalars.columns(scalars=v))


def _model(rec, log: FramesLog) -> None:
    t_seg, segs = log.topics["/frames/segments"]
    n = len(segs)
    origins = [_xyz(np.column_stack([s["x_m"], s["y_m"]])) for s in segs]
    rec.send_columns("/spine/origins", indexes=_index(t_seg), columns=rr.Points3D.columns(
        positions=np.concatenate(origins), radii=np.full(7 * n, 0.002),
        colors=np.tile(_ORIGIN, (7 * n, 1))).partition([7] * n))
    t_lv, levels = log.topics["/frames/levels"]
    centres = [_xyz(np.column_stack([lv["centre_x_m"], lv["centre_y_m"]])) for lv in levels]
    k = len(centres[0])
    rec.send_columns("/spine/levels", indexes=_index(t_lv), columns=rr.Points3D.columns(
        positions=np.concatenate(centres), radii=np.full(k * len(levels), 0.004),
        colors=np.tile((120, 170, 210), (k * len(levels), 1))).partition([k] * len(levels)))
    by_time = {int(t): o for t, o in zip(t_seg, origins, strict=True)}
    chain = [np.vstack([by_time.get(int(t), c[:1])[0:1], c, by_time.get(int(t), c[-1:])[-1:]])
             for t, c in zip(t_lv, centres, strict=True)]
    rec.send_columns("/spine/chain", indexes=_index(t_lv), columns=rr.LineStrips3D.columns(
        strips=chain, radii=np.full(len(chain), 0.003), colors=np.tile(_BONE, (len(chain), 1))
    ).partition([1] * len(chain)))
    names = log.summary["levels"]
    for j, name in enumerate(names):
        comp = np.array([lv["compression_n"][j] or 0.0 for lv in levels])
        sup = np.array([[lv["superior_x"][j], lv["superior_y"][j]] for lv in levels])
        vec = _xyz(-comp[:, None] * LOAD_SCALE_M_PER_N * sup)
        rec.send_columns(f"/loads/{_esc(name)}", indexes=_index(t_lv),
                         columns=rr.Arrows3D.columns(
                             vectors=vec, origins=np.stack([c[j] for c in centres]),
                             radii=np.full(len(levels), 0.0015),
                             colors=np.tile(COMPRESSION_RGB, (len(levels), 1))
                         ).partition([1] * len(levels)))
    t_h, hands = log.topics["/frames/hand"]
    arms = [_xyz([h["shoulder_m"], h["elbow_m"], h["grip_m"]]) for h in hands]
    rec.send_columns("/spine/arms", indexes=_index(t_h), columns=rr.LineStrips3D.columns(
        strips=arms, radii=np.full(len(arms), 0.003), colors=np.tile(_BONE, (len(arms), 1))
    ).partition([1] * len(arms)))
    load = np.array([h["load_n"] for h in hands], dtype=float)
    rec.send_columns("/loads/hand", indexes=_index(t_h), columns=rr.Arrows3D.columns(
        vectors=_xyz(np.column_stack([np.zeros_like(load), -load * LOAD_SCALE_M_PER_N])),
        origins=np.stack([a[2] for a in arms]), radii=np.full(len(arms), 0.0015),
        colors=np.tile(HAND_LOAD, (len(arms), 1))).partition([1] * len(arms)))
    t_m, muscles = log.topics["/frames/muscles"]
    fmax = np.asarray(log.summary["max_force_n"], dtype=float)
    forces = np.array([m["force_n"] for m in muscles], dtype=float)  # (frames, muscles)
    for i, name in enumerate(log.summary["muscle_names"]):
        f = np.nan_to_num(forces[:, i])
        strips = [_xyz(m["path_m"][i]) for m in muscles]
        colours = [(force_colour(x / fmax[i]) if x > 0 else SILENT) for x in f]
        rec.send_columns(f"/muscles/{_esc(name)}", indexes=_index(t_m),
                         columns=rr.LineStrips3D.columns(
                             strips=strips,
                             radii=MUSCLE_MIN_RADIUS_M + MUSCLE_RADIUS_M_PER_N
                             * np.maximum(f, 0.0), colors=colours).partition([1] * len(f)))


def _plots(rec, log: FramesLog) -> None:
    t, l5 = log.topics["/frames/l5s1"]
    for key, name, colour in (("extension_moment_nm", "L5-S1 tissue extension moment (N m)",
                               _MOMENT),
                              ("inertial_moment_nm", "inertial loads' moment at L5-S1 (N m)",
                               _INERTIAL),
                              ("compression_n", "L5-S1 compression (N)", COMPRESSION_RGB),
                              ("shear_n", "L5-S1 shear (N)", SHEAR_RGB)):
        _scalars(rec, f"/l5s1/{key}", name, t, [m.get(key) for m in l5], colour)
    t_lv, levels = log.topics["/frames/levels"]
    for j, name in enumerate(log.summary["levels"]):
        _scalars(rec, f"/levels/{_esc(name)}/compression_n", f"{name} compression (N)", t_lv,
                 [lv["compression_n"][j] for lv in levels])
    if "/frames/stability" in log.topics:
        t_s, st = log.topics["/frames/stability"]
        _scalars(rec, "/stability/sm_hand_n", "hand-load margin (N)", t_s,
                 [m.get("sm_hand_n") for m in st], (0, 170, 120), points=True)
        _scalars(rec, "/stability/critical_q", "critical q", t_s,
                 [m.get("critical_q") for m in st], (110, 60, 190), points=True)


def _fmt(value, spec: str, unit: str = "") -> str:
    if value is None:
        return "none"
    return f"{value:{spec}}" + (f" {unit}" if unit else "")


def _summary_markdown(log: FramesLog) -> str:
    s = log.summary
    subj = s.get("subject") or {}
    lines = [
        f"## {log.label}",
        "",
        f"subject {subj.get('sex')} {subj.get('age_yr')} y, {subj.get('height_m')} m, "
        f"{subj.get('mass_kg')} kg; {s.get('solved')} of {s.get('frames')} frames solved "
        f"({s.get('infeasible')} infeasible, {s.get('not_converged')} not converged); "
        f"{_fmt(s.get('ms_per_frame'), '.1f', 'ms')} per frame",
        "",
        "| result | value |",
        "|---|---|",
        f"| peak L5-S1 compression | {_fmt(s.get('peak_l5s1_compression_n'), '.0f', 'N')} at "
        f"{_fmt(s.get('peak_l5s1_compression_time_s'), '.2f', 's')} |",
        f"| peak L5-S1 extension moment | "
        f"{_fmt(s.get('peak_l5s1_extension_moment_nm'), '.1f', 'N m')} at "
        f"{_fmt(s.get('peak_l5s1_extension_moment_time_s'), '.2f', 's')} |",
        f"| electrodes measured | {', '.join(s.get('electrodes_measured') or []) or 'none'} |",
        f"| recruited without EMG | {', '.join(s.get('electrodes_optimised') or []) or 'none'} |",
        "",
        "Moments on the body above the level, extension positive; the tissue moment is the "
        "muscles' and the passive segment's. Time: from the trial's first frame "
        f"(t = {_fmt(s.get('time_origin_s'), 'g', 's')} in the file).",
    ]
    return "\n".join(lines) + "\n"


def _about_markdown(log: FramesLog, notes: list[str]) -> str:
    counts = ", ".join(f"`{t}` {len(v[1])}" for t, v in log.topics.items())
    lines = [f"## {log.path.name}", "", f"Messages: {counts}. Timeline `{TRIAL_TIMELINE}`: "
             "the MCAP's log time; every point is one frame.", "",
             "3-D: body origins, level centres and the spinal chain, arms, fascicles (radius "
             "and colour by force over maximal force), compression arrows (1 kN = 50 mm) and "
             "the hand load. Plots: `/l5s1/*`, `/levels/<level>/compression_n`, "
             "`/stability/*`."]
    if notes:
        lines += ["", "Notes:"] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def log_frames(rec: rr.RecordingStream, log: FramesLog) -> list[str]:
    """Log everything of ``log`` to ``rec``; returns the notes (also in ``/results/about``)."""
    rec.send_recording_name(log.label)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    _model(rec, log)
    _plots(rec, log)
    rec.log("/results/summary", rr.TextDocument(_summary_markdown(log),
                                                media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log("/results/about", rr.TextDocument(_about_markdown(log, log.notes),
                                              media_type=rr.MediaType.MARKDOWN), static=True)
    return []


def default_blueprint(log: FramesLog) -> rrb.Blueprint:
    """The animated model left; the L5-S1 moment and compression plots right, with the level
    compressions, the stability and the texts in tabs; the time panel on ``trial_time``."""
    spatial = rrb.Spatial3DView(
        name="trunk over the trial", origin="/",
        contents=["/spine/**", "/muscles/**", "/loads/**"],
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital,
                                       position=[EYE_POSITION_M[0], EYE_POSITION_M[1] - 0.1,
                                                 EYE_POSITION_M[2] + 0.5],
                                       look_target=EYE_TARGET_M, eye_up=[0.0, 1.0, 0.0]),
        line_grid=rrb.LineGrid3D(visible=True, spacing=GRID_SPACING_M,
                                 plane=rr.components.Plane3D(normal=[0.0, 0.0, 1.0],
                                                             distance=GRID_Z_M)))
    moment = rrb.TimeSeriesView(name="L5-S1 moments (N m)", origin="/l5s1",
                                contents=["/l5s1/extension_moment_nm",
                                          "/l5s1/inertial_moment_nm"])
    comp = rrb.TimeSeriesView(name="L5-S1 compression and shear (N)", origin="/l5s1",
                              contents=["/l5s1/compression_n", "/l5s1/shear_n"])
    tabs = [rrb.TimeSeriesView(name="level compression (N)", origin="/levels")]
    if "/frames/stability" in log.topics:
        tabs.append(rrb.TimeSeriesView(name="stability", origin="/stability"))
    tabs += [rrb.TextDocumentView(name="results", origin="/results/summary"),
             rrb.TextDocumentView(name="about", origin="/results/about")]
    return rrb.Blueprint(
        rrb.Horizontal(spatial, rrb.Vertical(moment, comp, rrb.Tabs(*tabs)),
                       column_shares=[3, 2]),
        rrb.TimePanel(timeline=TRIAL_TIMELINE, state="expanded"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def open_recording(log: FramesLog) -> rr.RecordingStream:
    keep = {k: v for k, v in log.summary.items() if k not in ("wall_s", "ms_per_frame")}
    digest = hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode())
    return rr.RecordingStream(APPLICATION_ID, recording_id="frames-" + digest.hexdigest()[:12],
                              send_properties=False)


def save_frames_recording(mcap: str | Path, rrd: str | Path) -> FramesLog:
    """Read ``mcap`` and write the recording with its default blueprint to ``rrd``
    (atomically)."""
    log = read_frames_log(mcap)
    write_rrd(open_recording(log), rrd, blueprint=default_blueprint(log),
              log_into=lambda rec: log_frames(rec, log))
    return log
