"""A whole-body-vibration MCAP as a rerun recording (rerun-sdk 0.41): entity paths, blueprint.

The MCAP is the one ``trunkstab wbv ... --out DIR`` writes (``DIR/wbv.mcap``,
:func:`pipeline.wbv.simulate.write_mcap`): topics ``/wbv/seat``, ``/wbv/l5s1``, ``/wbv/levels``,
``/wbv/accel``, ``/wbv/muscles`` (active model only), ``/wbv/stability`` (unless the run skipped
it) and ``/wbv/summary`` (the JSON summary, at t = 0), log time = simulated time in ns. A file
is taken for a WBV MCAP when it has a ``/wbv/summary`` channel (:func:`is_wbv_mcap`).

The recording has one timeline, ``sim_time`` (duration: the MCAP's log time), and every
temporal row is one MCAP message (or one field of it), sent with ``send_columns`` (no wall-clock
``log_time``), so the recording's content is deterministic.

Entity paths (stable; docs/viewer.md has the table), all ``Scalars``: ``/seat/accel_ms2``,
``/seat/base_reaction_n``, ``/l5s1/{compression_n,shear_n}``,
``/levels/<level>/{compression_n,shear_n}``, ``/accel/{head_ms2,l3_ms2}``,
``/stability/critical_q`` (NaN where the MCAP has null: no q <= q_max stabilises the trunk),
``/muscles/groups/<group>/force_n`` (sum of the group's fascicle forces; groups by the name
prefixes of ``muscle_groups`` in ``pipeline/data/trunk_model.yaml``, ``other`` for a name that
matches none), ``/muscles/largest/<fascicle>/force_n`` (the :data:`LARGEST_MUSCLES` fascicles
with the largest peak force over the run, fascicles that never carry force left out); text:
``/results/summary`` (TextDocument + AnyValues of the key results), ``/results/about``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from pipeline.io.mcap_log import read_channel_metadata
from pipeline.viewer.read import ViewerError, read_topics
from pipeline.viewer.recording import APPLICATION_ID, write_rrd
from pipeline.viewer.style import COMPRESSION_RGB, SHEAR_RGB

__all__ = ["SIM_TIMELINE", "SUMMARY_TOPIC", "REQUIRED_TOPICS", "LARGEST_MUSCLES", "WbvLog",
           "Series", "is_wbv_mcap", "read_wbv_log", "muscle_groups", "largest_muscles",
           "wbv_series", "log_wbv", "default_blueprint", "open_recording",
           "save_wbv_recording"]

SIM_TIMELINE = "sim_time"
SUMMARY_TOPIC = "/wbv/summary"
REQUIRED_TOPICS = ("/wbv/seat", "/wbv/l5s1", "/wbv/levels", "/wbv/accel")
LARGEST_MUSCLES = 10  # /muscles/largest: this many fascicles, by peak force over the run
_OTHER_GROUP = "other"
_WALL_CLOCK_KEYS = ("wall_s", "simulated_s_per_wall_s")  # left out of the recording id

_SEAT = (120, 120, 120)
_HEAD = (215, 25, 25)
_L3 = (240, 150, 0)
_BASE = (40, 120, 220)
_CRITICAL_Q = (110, 60, 190)


@dataclass
class WbvLog:
    """What the viewer reads of a WBV MCAP: per topic the log times (ns) and the values."""

    path: Path
    summary: dict
    muscle_names: list[str]
    levels: list[str]
    seat: tuple[np.ndarray, np.ndarray, np.ndarray]  # t ns, accel m/s^2, base reaction N
    l5s1: tuple[np.ndarray, np.ndarray, np.ndarray]  # t ns, compression N, shear N
    level_loads: tuple[np.ndarray, np.ndarray, np.ndarray]  # t ns, (N, L) compression, shear
    accel: tuple[np.ndarray, np.ndarray, np.ndarray]  # t ns, head m/s^2, L3 m/s^2
    muscles: tuple[np.ndarray, np.ndarray] | None  # t ns, (N, muscles) N; None: passive
    stability: tuple[np.ndarray, np.ndarray] | None  # t ns, critical q (NaN: none)
    counts: dict[str, int]  # messages per topic
    notes: list[str] = field(default_factory=list)  # expected (e.g. passive model): about panel
    warnings: list[str] = field(default_factory=list)  # unexpected: also on stderr

    @property
    def label(self) -> str:
        s = self.summary
        exc = (s.get("excitation") or {}).get("kind", "unknown excitation")
        return (f"WBV run ({s.get('posture', '?')}, {s.get('muscles', '?')} model, "
                f"{s.get('buttocks', '?')} buttocks, {exc}, "
                f"{_fmt(s.get('duration_s'), 'g', 's')})")


@dataclass(frozen=True)
class Series:
    """One scalar plot line: entity path, legend name, values on ``sim_time``."""

    entity: str
    name: str
    time_ns: np.ndarray
    values: np.ndarray
    colour: tuple[int, int, int] | None = None
    points: bool = False  # also draw markers (sparse series)


def is_wbv_mcap(path: str | Path) -> bool:
    """True when ``path`` is an MCAP with a ``/wbv/summary`` channel (False when unreadable:
    the subject reader then reports the file)."""
    try:
        return SUMMARY_TOPIC in read_channel_metadata(path)
    except Exception:  # not an MCAP, truncated, ...: not ours to judge here
        return False


def _columns(path: Path, rows: list[tuple[int, dict]], topic: str, keys: tuple[str, ...]):
    try:
        t = np.array([t for t, _ in rows], dtype=np.int64)
        values = [np.array([np.nan if m[k] is None else m[k] for _, m in rows], dtype=np.float64)
                  for k in keys]
    except (KeyError, TypeError, ValueError) as exc:
        raise ViewerError(f"{path}: {topic}: a message without a numeric {exc} field "
                          f"(fields: {', '.join(keys)})") from None
    order = np.argsort(t, kind="stable")
    return (t[order], *[v[order] for v in values])


def read_wbv_log(path: str | Path) -> WbvLog:
    """Read a WBV MCAP (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"{path}: no such MCAP file")
    topics = read_topics(path, kind="WBV", required=(SUMMARY_TOPIC, *REQUIRED_TOPICS),
                         written_by="trunkstab wbv --out DIR")
    summary = dict(topics[SUMMARY_TOPIC][0][1])
    names = [str(n) for n in summary.pop("muscle_names", None) or []]
    summary.pop("topics", None)
    notes: list[str] = []
    warnings: list[str] = []
    rows = topics["/wbv/levels"]
    levels = [str(n) for n in rows[0][1].get("levels") or []]
    try:
        t_lv = np.array([t for t, _ in rows], dtype=np.int64)
        comp = np.array([m["compression_n"] for _, m in rows], dtype=np.float64)
        shear = np.array([m["shear_n"] for _, m in rows], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise ViewerError(f"{path}: /wbv/levels: messages without compression_n and shear_n "
                          f"arrays of one length ({type(exc).__name__}: {exc})") from None
    if comp.ndim != 2 or comp.shape != shear.shape or comp.shape[1] != len(levels):
        raise ViewerError(f"{path}: /wbv/levels: compression_n and shear_n do not have one "
                          f"value per level ({', '.join(levels)})")
    order = np.argsort(t_lv, kind="stable")
    muscles = None
    if topics.get("/wbv/muscles"):
        rows = topics["/wbv/muscles"]
        try:
            forces = np.array([m["force_n"] for _, m in rows], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise ViewerError(f"{path}: /wbv/muscles: messages without force_n arrays of one "
                              f"length ({type(exc).__name__}: {exc})") from None
        if forces.ndim != 2 or forces.shape[1] != len(names):
            raise ViewerError(f"{path}: /wbv/muscles: {forces.shape[-1]} forces per message, "
                              f"but /wbv/summary names {len(names)} muscles")
        t_mus = np.array([t for t, _ in rows], dtype=np.int64)
        k = np.argsort(t_mus, kind="stable")
        muscles = (t_mus[k], forces[k])
    elif summary.get("muscles") == "passive":
        notes.append("no /wbv/muscles (passive model): no muscle force plots")
    else:
        warnings.append(f"no /wbv/muscles although the summary names a "
                        f"{summary.get('muscles', 'unknown')} model: no muscle force plots")
    stability = None
    if topics.get("/wbv/stability"):
        stability = _columns(path, topics["/wbv/stability"], "/wbv/stability", ("critical_q",))
        if not np.any(np.isfinite(stability[1])):
            notes.append("critical q is null (no q <= q_max stabilises the trunk) at every "
                         "sample" + (" (the passive model has no muscles)"
                                     if summary.get("muscles") == "passive" else ""))
    elif summary.get("critical_q_every_s") is None:
        notes.append("no /wbv/stability (the run skipped the critical-q series): no critical-q "
                     "plot")
    else:
        warnings.append("no /wbv/stability although the summary has a critical-q interval: no "
                        "critical-q plot")
    return WbvLog(
        path=path, summary=summary, muscle_names=names, levels=levels,
        seat=_columns(path, topics["/wbv/seat"], "/wbv/seat", ("accel_ms2", "base_reaction_n")),
        l5s1=_columns(path, topics["/wbv/l5s1"], "/wbv/l5s1", ("compression_n", "shear_n")),
        level_loads=(t_lv[order], comp[order], shear[order]),
        accel=_columns(path, topics["/wbv/accel"], "/wbv/accel", ("head_ms2", "l3_ms2")),
        muscles=muscles, stability=stability,
        counts={t: len(r) for t, r in topics.items()}, notes=notes, warnings=warnings)


# ----------------------------------------------------------------------------------------------
# muscles: group sums and the largest fascicles
# ----------------------------------------------------------------------------------------------


def muscle_groups(names: list[str]) -> dict[str, list[int]]:
    """Fascicle indices per group (the first ``muscle_groups`` prefix of trunk_model.yaml that
    a name starts with; ``other`` if none), groups in the table's order."""
    from pipeline.anatomy.data import trunk_model_data

    table = trunk_model_data()["muscle_groups"]
    out: dict[str, list[int]] = {e["group"]: [] for e in table}
    for i, name in enumerate(names):
        group = next((e["group"] for e in table if name.startswith(e["prefix"])), _OTHER_GROUP)
        out.setdefault(group, []).append(i)
    return {g: idx for g, idx in out.items() if idx}


def largest_muscles(forces_n: np.ndarray, n: int = LARGEST_MUSCLES) -> list[int]:
    """Indices of the ``n`` fascicles with the largest peak force (descending; ties in MCAP
    order); fascicles whose force is never above zero are left out."""
    peak = np.max(forces_n, axis=0) if forces_n.size else np.zeros(forces_n.shape[1])
    order = sorted(range(peak.size), key=lambda i: (-peak[i], i))
    return [i for i in order[:n] if peak[i] > 0.0]


# ----------------------------------------------------------------------------------------------
# what is plotted
# ----------------------------------------------------------------------------------------------


def _esc(name: str) -> str:
    return rr.escape_entity_path_part(name)


def wbv_series(log: WbvLog) -> list[Series]:
    """Every scalar line of the recording, in the order of docs/viewer.md's table."""
    t, a, base = log.seat
    out = [Series("/seat/accel_ms2", "seat acceleration (m/s^2)", t, a, _SEAT),
           Series("/seat/base_reaction_n", "base reaction (N)", t, base, _BASE)]
    t, c, s = log.l5s1
    out += [Series("/l5s1/compression_n", "L5-S1 compression (N)", t, c, COMPRESSION_RGB),
            Series("/l5s1/shear_n", "L5-S1 shear (N)", t, s, SHEAR_RGB)]
    t, comp, shear = log.level_loads
    for k, level in enumerate(log.levels):
        out.append(Series(f"/levels/{_esc(level)}/compression_n", f"{level} compression (N)",
                          t, comp[:, k]))
    for k, level in enumerate(log.levels):
        out.append(Series(f"/levels/{_esc(level)}/shear_n", f"{level} shear (N)", t,
                          shear[:, k]))
    t, head, l3 = log.accel
    out += [Series("/accel/head_ms2", "head acceleration (m/s^2)", t, head, _HEAD),
            Series("/accel/l3_ms2", "L3 acceleration (m/s^2)", t, l3, _L3)]
    if log.stability is not None:
        t, cq = log.stability
        out.append(Series("/stability/critical_q", "critical q", t, cq, _CRITICAL_Q,
                          points=True))
    if log.muscles is not None:
        t, forces = log.muscles
        for group, idx in muscle_groups(log.muscle_names).items():
            out.append(Series(f"/muscles/groups/{_esc(group)}/force_n",
                              f"{group} (sum of {len(idx)}, N)", t,
                              forces[:, idx].sum(axis=1)))
        for i in largest_muscles(forces):
            name = log.muscle_names[i]
            out.append(Series(f"/muscles/largest/{_esc(name)}/force_n", f"{name} (N)", t,
                              forces[:, i]))
    return out


def _fmt(value, spec: str, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "none"
    return f"{value:{spec}}{(' ' + unit) if unit else ''}"


def _excitation_text(exc: dict | None) -> str:
    if not exc:
        return "excitation not recorded"
    kind = exc.get("kind", "?")
    rest = ", ".join(f"{k} {v}" for k, v in exc.items() if k != "kind")
    return f"{kind} excitation" + (f" ({rest})" if rest else "")


def _summary_markdown(log: WbvLog) -> str:
    s = log.summary
    integ = s.get("integration") or {}
    freqs = s.get("natural_frequencies_hz") or []
    every = s.get("critical_q_every_s")
    lines = [
        f"## Whole-body vibration: {s.get('posture', '?')} posture, {s.get('muscles', '?')} "
        f"model, {s.get('buttocks', '?')} buttocks",
        "",
        f"{_excitation_text(s.get('excitation'))}; {_fmt(s.get('duration_s'), 'g', 's')} "
        f"simulated at dt {_fmt(integ.get('dt_s'), 'g', 's')} (HHT alpha "
        f"{_fmt(integ.get('alpha'), 'g')}); seated mass "
        f"{_fmt(s.get('seated_mass_kg'), '.2f', 'kg')}",
        "",
        "| result | value |",
        "|---|---|",
        f"| apparent mass peak | {_fmt(s.get('apms_peak_hz'), '.2f', 'Hz')} (normalised "
        f"{_fmt(s.get('apms_peak_normalised'), '.2f')}) |",
        f"| seat-to-head transmissibility peak | {_fmt(s.get('stht_peak_hz'), '.2f', 'Hz')} "
        f"(modulus {_fmt(s.get('stht_peak_modulus'), '.2f')}) |",
    ]
    if "apms_at_excitation_kg" in s or "stht_at_excitation" in s:
        lines.append(f"| at the excitation frequency: apparent mass / transmissibility | "
                     f"{_fmt(s.get('apms_at_excitation_kg'), '.2f', 'kg')} / "
                     f"{_fmt(s.get('stht_at_excitation'), '.2f')} |")
    lines += [
        "| natural frequencies | " + (", ".join(f"{f:.2f}" for f in freqs) + " Hz"
                                     if freqs else "none") + " |",
        f"| seat acceleration r.m.s. | {_fmt(s.get('seat_accel_rms_ms2'), '.3g', 'm/s^2')} |",
        f"| L5-S1 compression static / min / max | "
        f"{_fmt(s.get('l5s1_compression_static_n'), '.1f')} / "
        f"{_fmt(s.get('l5s1_compression_min_n'), '.1f')} / "
        f"{_fmt(s.get('l5s1_compression_max_n'), '.1f', 'N')} |",
        f"| L5-S1 shear static / min / max | {_fmt(s.get('l5s1_shear_static_n'), '.1f')} / "
        f"{_fmt(s.get('l5s1_shear_min_n'), '.1f')} / "
        f"{_fmt(s.get('l5s1_shear_max_n'), '.1f', 'N')} |",
        f"| base reaction min / max | {_fmt(s.get('base_reaction_min_n'), '.1f')} / "
        f"{_fmt(s.get('base_reaction_max_n'), '.1f', 'N')} |",
        f"| head acceleration peak (absolute) | "
        f"{_fmt(s.get('head_accel_peak_ms2'), '.3g', 'm/s^2')} |",
        f"| critical q min / max | {_fmt(s.get('critical_q_min'), '.3g')} / "
        f"{_fmt(s.get('critical_q_max'), '.3g')}"
        + (f" (every {every:g} s)" if isinstance(every, (int, float)) else "") + " |",
    ]
    levels = s.get("levels_max") or []
    if levels:
        lines += ["", "| level | compression max N | shear min N | shear max N |",
                  "|---|---|---|---|"]
        lines += [f"| {lv.get('name')} | {_fmt(lv.get('compression_max_n'), '.1f')} | "
                  f"{_fmt(lv.get('shear_min_n'), '.1f')} | {_fmt(lv.get('shear_max_n'), '.1f')} |"
                  for lv in levels]
    lines += ["", "Compression positive squeezing the segment, shear positive pushing the body "
              "above anteriorly; accelerations absolute, vertical."]
    return "\n".join(lines) + "\n"


def _scalar_results(summary: dict) -> dict:
    keys = ("apms_peak_hz", "apms_peak_normalised", "stht_peak_hz", "stht_peak_modulus",
            "seat_accel_rms_ms2", "l5s1_compression_static_n", "l5s1_compression_min_n",
            "l5s1_compression_max_n", "l5s1_shear_static_n", "l5s1_shear_min_n",
            "l5s1_shear_max_n", "base_reaction_min_n", "base_reaction_max_n",
            "head_accel_peak_ms2", "critical_q_min", "critical_q_max", "seated_mass_kg",
            "duration_s")
    # AnyValues drops None; NaN marks "none" explicitly.
    out = {k: float("nan") if summary.get(k) is None else float(summary[k]) for k in keys}
    out["natural_frequencies_hz"] = [float(f) for f in summary.get("natural_frequencies_hz")
                                     or []]
    return out


def _about_markdown(log: WbvLog, series: list[Series], notes: list[str]) -> str:
    groups = [x for x in series if x.entity.startswith("/muscles/groups/")]
    largest = [x for x in series if x.entity.startswith("/muscles/largest/")]
    counts = ", ".join(f"`{t}` {n}" for t, n in log.counts.items())
    lines = [
        f"## {log.path.name}: {log.label}",
        "",
        f"Messages: {counts}. Timeline `{SIM_TIMELINE}`: the MCAP's log time (simulated time); "
        "every plotted point is one MCAP message.",
        "",
        "Plots: seat acceleration and base reaction (`/seat/*`, MCAP `/wbv/seat`), L5-S1 "
        "compression and shear (`/l5s1/*`, `/wbv/l5s1`), every level's compression and shear "
        "(`/levels/<level>/*`, `/wbv/levels`), absolute vertical head and L3 accelerations "
        "(`/accel/*`, `/wbv/accel`), critical q (`/stability/critical_q`, `/wbv/stability`; "
        "no point where the MCAP has null: no q <= q_max stabilises the trunk).",
    ]
    if log.muscles is not None:
        lines += ["", f"Muscles (MCAP `/wbv/muscles`, {len(log.muscle_names)} fascicles): "
                  f"`/muscles/groups/*` the sum of each group's forces ({len(groups)} groups by "
                  "the name prefixes of `muscle_groups` in pipeline/data/trunk_model.yaml); "
                  f"`/muscles/largest/*` the {len(largest)} fascicles with the largest peak "
                  f"force over the run (at most {LARGEST_MUSCLES}; fascicles that never carry "
                  "force are left out): " + ", ".join(x.entity.split("/")[3] for x in largest)
                  + "."]
    if notes:
        lines += ["", "Notes:"] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def log_wbv(rec: rr.RecordingStream, log: WbvLog) -> list[str]:
    """Log everything of ``log`` to ``rec``; returns the warnings (in ``/results/about`` with
    the notes)."""
    notes = [f"WARNING: {w}" for w in log.warnings] + list(log.notes)
    rec.send_recording_name(f"{log.label}: {log.path.name}")
    rec.send_property("trunkstab", rr.AnyValues(kind="wbv", source_mcap=log.path.name,
                                                posture=str(log.summary.get("posture")),
                                                muscles=str(log.summary.get("muscles")),
                                                buttocks=str(log.summary.get("buttocks"))))
    series = wbv_series(log)
    for x in series:
        style = rr.SeriesLines(names=x.name, widths=1.5,
                               **({"colors": [x.colour]} if x.colour else {}))
        if x.points:
            rec.log(x.entity, style, rr.SeriesPoints(names=x.name, marker_sizes=2.0,
                                                     **({"colors": [x.colour]}
                                                        if x.colour else {})), static=True)
        else:
            rec.log(x.entity, style, static=True)
        rec.send_columns(x.entity, indexes=[rr.TimeColumn(
            SIM_TIMELINE, duration=x.time_ns.astype("timedelta64[ns]"))],
            columns=rr.Scalars.columns(scalars=x.values))
    rec.log("/results/summary", rr.TextDocument(_summary_markdown(log),
                                                media_type=rr.MediaType.MARKDOWN),
            rr.AnyValues(**_scalar_results(log.summary)), static=True)
    rec.log("/results/about", rr.TextDocument(_about_markdown(log, series, notes),
                                              media_type=rr.MediaType.MARKDOWN), static=True)
    return list(log.warnings)


def default_blueprint(log: WbvLog) -> rrb.Blueprint:
    """Left: accelerations (seat, head, L3), base reaction, L5-S1 loads. Right: tabs with the
    level compressions and shears (and the muscle plots), the critical q, and the results and
    about texts. The time panel is on ``sim_time``."""
    levels = [_esc(lv) for lv in log.levels]
    left = rrb.Vertical(
        rrb.TimeSeriesView(name="accelerations (m/s^2)", origin="/",
                           contents=["/seat/accel_ms2", "/accel/head_ms2", "/accel/l3_ms2"]),
        rrb.TimeSeriesView(name="base reaction (N)", origin="/seat",
                           contents=["/seat/base_reaction_n"]),
        rrb.TimeSeriesView(name="L5-S1 compression and shear (N)", origin="/l5s1"))
    tabs = [rrb.TimeSeriesView(name="level compression (N)", origin="/levels",
                               contents=[f"/levels/{lv}/compression_n" for lv in levels]),
            rrb.TimeSeriesView(name="level shear (N)", origin="/levels",
                               contents=[f"/levels/{lv}/shear_n" for lv in levels])]
    if log.muscles is not None:
        tabs += [rrb.TimeSeriesView(name="muscle groups (N)", origin="/muscles/groups"),
                 rrb.TimeSeriesView(name=f"{LARGEST_MUSCLES} largest muscles (N)",
                                    origin="/muscles/largest")]
    right = [rrb.Tabs(*tabs)]
    if log.stability is not None:
        right.append(rrb.TimeSeriesView(name="critical q", origin="/stability",
                                        plot_legend=rrb.PlotLegend(visible=False)))
    right.append(rrb.Tabs(rrb.TextDocumentView(name="results", origin="/results/summary"),
                          rrb.TextDocumentView(name="about", origin="/results/about")))
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*right), column_shares=[1, 1]),
        rrb.TimePanel(timeline=SIM_TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def _recording_id(log: WbvLog) -> str:
    """``wbv-<12 hex>``: a digest of the summary without its wall-clock fields (the same run
    gives the same id; runs that differ in any setting or result do not)."""
    keep = {k: v for k, v in log.summary.items() if k not in _WALL_CLOCK_KEYS}
    text = json.dumps(keep, sort_keys=True, default=str)
    return "wbv-" + hashlib.sha256(text.encode()).hexdigest()[:12]


def open_recording(log: WbvLog) -> rr.RecordingStream:
    """A recording stream for ``log`` (deterministic id; no automatic properties)."""
    return rr.RecordingStream(APPLICATION_ID, recording_id=_recording_id(log),
                              send_properties=False)


def save_wbv_recording(mcap: str | Path, rrd: str | Path) -> WbvLog:
    """Read ``mcap`` and write the recording with its default blueprint to ``rrd``
    (atomically)."""
    log = read_wbv_log(mcap)
    write_rrd(open_recording(log), rrd, blueprint=default_blueprint(log),
              log_into=lambda rec: log_wbv(rec, log))
    return log
