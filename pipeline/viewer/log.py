"""A subject's MCAP log logged to a rerun recording (rerun-sdk 0.41): entity paths and values.

The input is the :class:`pipeline.viewer.read.SubjectLog` of the MCAP. The recording keeps the
MCAP's session axis as the ``session_time`` timeline (duration) and adds a ``task`` timeline
(sequence: the task's index in the MCAP, in time order), so a task is selected by scrubbing
either one. Tasks without a model state (MVC trials, unanalysed tasks) clear the model entities
at their first recording.

Entity paths (stable; docs/viewer.md has the table): ``/spine/{pelvis,vertebrae/<L5..L1>,torso,
arms,discs,levels,origins,landmarks}``, ``/muscles/<fascicle>``, ``/loads/<level>``,
``/loads/hand``, ``/modes/{hand,t1,vibration}``, ``/emg/<channel>/{raw_uv,envelope_uv,nemg}``,
``/imu/<sensor>_deg``, ``/trials``, ``/results/{summary,about}``.

The anatomy-derived points come from :mod:`pipeline.viewer.geometry`, the text from
:mod:`pipeline.viewer.text`; the display choices shared with other modules are in
:mod:`pipeline.viewer.style`, those of this module alone below.

Output is deterministic in content: every temporal row is sent with ``send_columns`` on the two
timelines only (no wall-clock ``log_time``); rerun's own row and chunk ids differ between runs.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from pipeline.viewer.geometry import (
    BODIES,
    GEOMETRY_TOL_M,
    Geometry,
    Placed,
    hull,
    logged_pose,
    place,
    subject_geometry,
)
from pipeline.viewer.read import SubjectLog, TaskState
from pipeline.viewer.style import (
    COMPRESSION_RGB,
    HAND_LOAD,
    LOAD_SCALE_M_PER_N,
    MODE_DISPLAY_M,
    MUSCLE_MIN_RADIUS_M,
    MUSCLE_RADIUS_M_PER_N,
    SESSION_TIMELINE,
    SHEAR_RGB,
    SILENT,
    TASK_TIMELINE,
    force_colour,
)
from pipeline.viewer.text import about_markdown, margin_text, scalar_results, summary_markdown

__all__ = ["log_subject", "muscle_entity"]

_ORIGIN_RADIUS_M = 0.002
_LEVEL_RADIUS_M = 0.004
_OUTLINE_RADIUS_M = 0.0015

_BONE = (226, 214, 190)
_DISC = (120, 170, 210)
_ORIGIN = (90, 90, 90)
_MODE_COLOURS = {"hand": (0, 170, 120), "t1": (150, 60, 200), "vibration": (110, 110, 110)}
_SIGNAL_COLOURS = {"raw_uv": (150, 150, 150), "envelope_uv": (215, 25, 25),
                   "nemg": None}
_MODES = ("hand", "t1", "vibration")


def _xyz(points_m) -> np.ndarray:
    p = np.asarray(points_m, dtype=float).reshape(-1, 2)
    return np.column_stack([p, np.zeros(len(p))])


def muscle_entity(name: str) -> str:
    return f"/muscles/{rr.escape_entity_path_part(name)}"


def _times(state: TaskState) -> list:
    return [rr.TimeColumn(SESSION_TIMELINE,
                          duration=np.array([state.time_ns], dtype="timedelta64[ns]")),
            rr.TimeColumn(TASK_TIMELINE, sequence=[state.index])]


def _send_row(rec: rr.RecordingStream, entity: str, times: list, *archetypes) -> None:
    """One row of ``archetypes`` at ``times`` (send_columns: no wall-clock log_time)."""
    columns = []
    for archetype in archetypes:
        for batch in archetype.as_component_batches():
            columns.append(batch.partition([len(batch.as_arrow_array())]))
    rec.send_columns(entity, indexes=times, columns=columns)


def _log_spine(rec, times, geo: Geometry | None, state: TaskState, pose, placed: Placed | None
               ) -> None:
    origins = _xyz(pose.origin_m)
    _send_row(rec, "/spine/origins", times,
              rr.Points3D(origins, radii=_ORIGIN_RADIUS_M, colors=[_ORIGIN],
                          labels=[f"{b} origin" for b in BODIES], show_labels=False))
    if geo is None or placed is None:
        return
    anat, model = geo.anatomy, geo.model
    centre = placed.centre_m
    _send_row(rec, "/spine/levels", times,
              rr.Points3D(_xyz(centre), radii=_LEVEL_RADIUS_M, colors=[_DISC],
                          labels=list(anat.level_names), show_labels=False))
    disc_h = model.passive.disc_height_m
    disc_side = np.sqrt(model.passive.disc_area_m2)
    strips = [_xyz([centre[k] - 0.5 * disc_side[k] * placed.anterior[k],
                    centre[k] + 0.5 * disc_side[k] * placed.anterior[k]]) for k in range(6)]
    _send_row(rec, "/spine/discs", times,
              rr.LineStrips3D(strips, radii=[float(0.5 * h) for h in disc_h], colors=[_DISC],
                              labels=list(anat.level_names), show_labels=False))
    for b in range(1, 6):
        lower, upper = centre[b - 1], centre[b]
        axis = upper - lower
        length = float(np.linalg.norm(axis))
        half_height = max(0.5 * (length - 0.5 * disc_h[b - 1] - 0.5 * disc_h[b]), 0.25 * length)
        side = float(0.5 * (disc_side[b - 1] + disc_side[b]))
        angle = math.atan2(axis[1], axis[0]) - 0.5 * math.pi
        mid = 0.5 * (lower + upper)
        _send_row(rec, f"/spine/vertebrae/{BODIES[b]}", times,
                  rr.Boxes3D(centers=_xyz(mid), half_sizes=[[0.5 * side, half_height, 0.5 * side]],
                             rotations=[rr.RotationAxisAngle(axis=[0.0, 0.0, 1.0],
                                                             radians=angle)],
                             colors=[_BONE], fill_mode=rr.components.FillMode.Solid,
                             labels=[BODIES[b]], show_labels=False))
    pelvis = hull(pose.point(0, geo.outline_local_m[0]))
    _send_row(rec, "/spine/pelvis", times,
              rr.LineStrips3D([_xyz(pelvis)], radii=_OUTLINE_RADIUS_M, colors=[_BONE],
                              labels=["pelvis"], show_labels=False))
    torso = hull(pose.point(6, geo.outline_local_m[6]))
    _send_row(rec, "/spine/torso", times,
              rr.LineStrips3D([_xyz(torso), _xyz([centre[5], placed.t1_m])],
                              radii=[_OUTLINE_RADIUS_M, 2 * _OUTLINE_RADIUS_M], colors=[_BONE],
                              labels=["torso outline", "thoracic line T12-L1 to T1"],
                              show_labels=False))
    marks = [placed.t1_m, placed.shoulder_m]
    labels = ["T1", "shoulder"]
    if placed.grip_m is not None:
        marks.append(placed.grip_m)
        labels.append("grip")
        _send_row(rec, "/spine/arms", times,
                  rr.LineStrips3D([_xyz([placed.shoulder_m, placed.elbow_m, placed.grip_m])],
                                  radii=2 * _OUTLINE_RADIUS_M, colors=[_BONE],
                                  labels=["arms (both, lumped)"], show_labels=False))
    _send_row(rec, "/spine/landmarks", times,
              rr.Points3D(_xyz(marks), radii=_LEVEL_RADIUS_M, colors=[_ORIGIN], labels=labels,
                          show_labels=False))


def _log_muscles(rec, times, state: TaskState) -> None:
    for mus in state.muscles:
        force = float(mus["force_n"])
        fmax = float(mus["max_force_n"])
        fraction = force / fmax if fmax > 0 else 0.0
        colour = force_colour(fraction) if force > 0 else SILENT
        radius = MUSCLE_MIN_RADIUS_M + MUSCLE_RADIUS_M_PER_N * max(force, 0.0)
        _send_row(rec, muscle_entity(mus["name"]), times,
                  rr.LineStrips3D([_xyz(mus["path_m"])], radii=radius, colors=[colour],
                                  labels=[f"{mus['name']} {force:.0f} N"], show_labels=False),
                  rr.AnyValues(force_n=force, max_force_n=fmax, force_fraction=fraction,
                               group=str(mus.get("group", ""))))


def _log_loads(rec, times, state: TaskState, placed: Placed | None) -> None:
    for k, lv in enumerate(state.levels):
        values = rr.AnyValues(**{key: float(lv[key]) for key in (
            "compression_n", "shear_n", "external_moment_nm", "muscle_moment_nm",
            "passive_moment_nm", "residual_nm") if lv.get(key) is not None})
        entity = f"/loads/{rr.escape_entity_path_part(lv['name'])}"
        if placed is None or k >= len(placed.centre_m):
            _send_row(rec, entity, times, values)
            continue
        c, s = float(lv["compression_n"]), float(lv["shear_n"])
        origin = _xyz(placed.centre_m[k])[0]
        vectors = [_xyz(-c * LOAD_SCALE_M_PER_N * placed.superior[k])[0],
                   _xyz(s * LOAD_SCALE_M_PER_N * placed.anterior[k])[0]]
        _send_row(rec, entity, times,
                  rr.Arrows3D(vectors=vectors, origins=[origin, origin],
                              colors=[COMPRESSION_RGB, SHEAR_RGB], radii=0.0015,
                              labels=[f"{lv['name']} compression {c:.0f} N",
                                      f"{lv['name']} shear {s:.0f} N"],
                              show_labels=False), values)
    hand = state.summary.get("hand_load_n")
    if placed is not None and placed.grip_m is not None and hand:
        _send_row(rec, "/loads/hand", times,
                  rr.Arrows3D(vectors=[[0.0, -float(hand) * LOAD_SCALE_M_PER_N, 0.0]],
                              origins=_xyz(placed.grip_m), colors=[HAND_LOAD], radii=0.0015,
                              labels=[f"hand load {float(hand):.0f} N"], show_labels=True),
                  rr.AnyValues(hand_load_n=float(hand)))
    else:
        _send_row(rec, "/loads/hand", times, rr.Clear(recursive=False))


def _mode_strips(mode: list[dict], pose, placed: Placed) -> tuple[list[np.ndarray], float]:
    """Displaced axis of each body (L5 ... torso) and the display scale (m per mode unit)."""
    from pipeline.mechanics.kinematics import perp2

    by_body = {m["body"]: m for m in mode}
    segs, rates = [], []
    for b in range(1, 7):
        entry = by_body[BODIES[b]]
        pts = np.array([placed.centre_m[b - 1], placed.centre_m[b] if b < 6 else placed.t1_m])
        d = np.array([entry["dx"], entry["dy"]], dtype=float)
        v = d + float(entry["dphi"]) * perp2(pts - pose.origin_m[b])
        segs.append(pts)
        rates.append(v)
    peak = max(float(np.max(np.linalg.norm(v, axis=1))) for v in rates)
    scale = MODE_DISPLAY_M / peak if peak > 0 else 0.0
    return [_xyz(p + scale * v) for p, v in zip(segs, rates, strict=True)], scale


def _log_modes(rec, times, state: TaskState, pose, placed: Placed | None) -> None:
    s = state.summary
    what = {"hand": f"hand-load buckling mode (margin {margin_text(s, 'sm_hand_n')})",
            "t1": f"T1-load buckling mode (margin {margin_text(s, 'sm_t1_n')})",
            "vibration": "first vibration mode ("
                         + (f"{s['natural_frequencies_hz'][0]:.2f} Hz"
                            if s.get("natural_frequencies_hz") else "none") + ")"}
    for key in _MODES:
        mode = state.buckling.get(key) or []
        if not mode or placed is None:
            _send_row(rec, f"/modes/{key}", times, rr.Clear(recursive=False))
            continue
        strips, scale = _mode_strips(mode, pose, placed)
        labels = [""] * (len(strips) - 1) + [what[key]]
        _send_row(rec, f"/modes/{key}", times,
                  rr.LineStrips3D(strips, radii=0.002, colors=[_MODE_COLOURS[key]],
                                  labels=labels, show_labels=False),
                  rr.AnyValues(display_scale_m_per_unit=scale, description=what[key]))


def _log_signals(rec, log: SubjectLog) -> None:
    def send(entity: str, t_ns: np.ndarray, values: np.ndarray) -> None:
        rec.send_columns(entity, indexes=[rr.TimeColumn(
            SESSION_TIMELINE, duration=t_ns.astype("timedelta64[ns]"))],
            columns=rr.Scalars.columns(scalars=values))

    names = {"raw_uv": "raw (uV)", "envelope_uv": "envelope (uV)",
             "nemg": "nEMG (fraction of MVC)"}
    for ch in log.emg_channels:
        series = {}
        if ch in log.raw_uv:
            series["raw_uv"] = log.raw_uv[ch]
        if ch in log.nemg:
            if ch in log.mvc_v:
                t, v = log.nemg[ch]
                series["envelope_uv"] = (t, v * log.mvc_v[ch] * 1e6)
            series["nemg"] = log.nemg[ch]
        for key, (t, v) in series.items():
            entity = f"/emg/{rr.escape_entity_path_part(ch)}/{key}"
            colour = _SIGNAL_COLOURS[key]
            rec.log(entity, rr.SeriesLines(names=f"{ch} {names[key]}",
                                           widths=1.0 if key == "raw_uv" else 2.0,
                                           **({"colors": [colour]} if colour else {})),
                    static=True)
            send(entity, t, v)
    for name, (t, v) in log.imu_deg.items():
        entity = f"/imu/{rr.escape_entity_path_part(name)}"
        rec.log(entity, rr.SeriesLines(names=name, widths=2.0), static=True)
        send(entity, t, v)
    for trial in log.trials:
        rec.send_columns("/trials", indexes=[rr.TimeColumn(
            SESSION_TIMELINE, duration=np.array([trial.start_ns], dtype="timedelta64[ns]"))],
            columns=rr.TextLog.columns(text=[f"{trial.task} run {trial.run} ({trial.file}, "
                                             f"{trial.duration_s:g} s)"], level=["INFO"]))


def log_subject(rec: rr.RecordingStream, log: SubjectLog, *, params: dict) -> list[str]:
    """Log everything of ``log`` to ``rec``; returns the notes (also in ``/results/about``)."""
    notes = list(log.notes)
    rec.send_recording_name(f"{log.participant_id} trunk model"
                            + (f" ({log.task})" if log.task else ""))
    rec.send_property("trunkstab", rr.AnyValues(participant_id=log.participant_id,
                                                source_mcap=log.path.name,
                                                task_name=log.task or "all"))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    geometries: dict[tuple, Geometry | None] = {}
    errors: dict[str, float] = {}
    for state in log.tasks.values():
        times = _times(state)
        pose = logged_pose(state)
        subject = state.summary.get("subject")
        key = tuple(sorted(subject.items())) if isinstance(subject, dict) else None
        if key not in geometries:
            try:
                if key is None:
                    raise KeyError("/model/summary has no subject")
                geometries[key] = subject_geometry(subject, params=params)
            except (ValueError, KeyError, TypeError) as exc:
                geometries[key] = None
                notes.append(f"no anatomy for subject {subject}: {exc}; drawing the logged "
                             "origins, muscle paths and values only")
        geo = geometries[key]
        placed = place(geo, state, pose) if geo is not None else None
        if placed is not None:
            errors[state.name] = placed.error_m
        _log_spine(rec, times, geo, state, pose, placed)
        _log_muscles(rec, times, state)
        _log_loads(rec, times, state, placed)
        _log_modes(rec, times, state, pose, placed)
        _send_row(rec, "/results/summary", times,
                  rr.TextDocument(summary_markdown(log, state), media_type=rr.MediaType.MARKDOWN),
                  rr.AnyValues(task_name=state.name, **scalar_results(state.summary)))
    bad = {k: v for k, v in errors.items() if v > GEOMETRY_TOL_M}
    if bad:
        notes.append("anatomy check failed for " + ", ".join(
            f"{k} ({v * 1e3:.2g} mm)" for k, v in bad.items()))
    # Tasks recorded without a model state: clear the model entities at their first recording.
    first_start: dict[str, int] = {}
    for trial in log.trials:
        first_start.setdefault(trial.task, trial.start_ns)
    for name, start in first_start.items():
        if name in log.tasks:
            continue
        times = [rr.TimeColumn(SESSION_TIMELINE,
                               duration=np.array([start], dtype="timedelta64[ns]"))]
        for root in ("/spine", "/muscles", "/loads", "/modes"):
            _send_row(rec, root, times, rr.Clear(recursive=True))
        _send_row(rec, "/results/summary", times,
                  rr.TextDocument(f"## {name} ({log.participant_id})\n\nNo model state for "
                                  "this task (MVC trial, or not analysed).\n",
                                  media_type=rr.MediaType.MARKDOWN))
    _log_signals(rec, log)
    rec.log("/results/about", rr.TextDocument(about_markdown(log, errors, notes),
                                              media_type=rr.MediaType.MARKDOWN), static=True)
    return notes
