"""The subject recording's text: a task's results (``/results/summary``: the markdown table and
the scalar values logged beside it) and the about panel (``/results/about``), see docs/viewer.md.
"""

from __future__ import annotations

import math

from pipeline.viewer.geometry import GEOMETRY_TOL_M
from pipeline.viewer.read import SubjectLog, TaskState
from pipeline.viewer.style import (
    LOAD_SCALE_M_PER_N,
    MODE_DISPLAY_M,
    MUSCLE_MIN_RADIUS_M,
    MUSCLE_RADIUS_M_PER_N,
    SESSION_TIMELINE,
    TASK_TIMELINE,
)

__all__ = ["margin_text", "summary_markdown", "scalar_results", "about_markdown"]


def _fmt(value, spec: str, unit: str = "") -> str:
    if value is None:
        return "none"
    if isinstance(value, float) and not math.isfinite(value):
        return "none"
    return f"{value:{spec}}{(' ' + unit) if unit else ''}"


def margin_text(summary: dict, key: str) -> str:
    if summary.get("stable") is None:
        return "not analysed"
    value = summary.get(key)
    return _fmt(value, ".1f", "N") if value is not None else "none (no finite buckling load)"


def summary_markdown(log: SubjectLog, state: TaskState) -> str:
    from pipeline.vocabulary import parse_task

    s = state.summary
    ts = s.get("trunk_stiffness_nm_per_rad") or {}
    freqs = s.get("natural_frequencies_hz") or []
    stable = {True: "yes", False: "NO", None: "not analysed"}[s.get("stable")]
    try:
        posture = parse_task(state.name)[0]
    except ValueError:
        posture = state.name
    lines = [
        f"## {state.name} ({log.participant_id})",
        "",
        f"posture {posture}, hand load {_fmt(s.get('load_pct'), 'g', '% BW')}"
        f" ({_fmt(s.get('hand_load_n'), '.1f', 'N')}), recruitment {s.get('recruitment')}; "
        f"{'converged' if s.get('converged') else 'NOT converged'}, "
        f"{'feasible' if s.get('feasible') else 'INFEASIBLE'} "
        f"({s.get('iterations')} iterations)",
        "",
        "| result | value |",
        "|---|---|",
        f"| stable at q = {_fmt(s.get('q'), 'g')} | {stable} |",
        f"| buckling margin, hand load | {margin_text(s, 'sm_hand_n')} |",
        f"| buckling margin, T1 load | {margin_text(s, 'sm_t1_n')} |",
        f"| critical q | {_fmt(s.get('critical_q'), '.3g')} |",
        f"| trunk stiffness at q = {_fmt(ts.get('q'), 'g')}: first / second / total | "
        f"{_fmt(ts.get('first'), '.1f')} / {_fmt(ts.get('second'), '.1f')} / "
        f"{_fmt(ts.get('total'), '.1f', 'N m/rad')} |",
        "| lowest natural frequencies | "
        + (", ".join(f"{f:.2f}" for f in freqs[:3]) + " Hz" if freqs else "none") + " |",
        f"| L5-S1 compression / shear | {_fmt(s.get('l5s1_compression_n'), '.1f')} / "
        f"{_fmt(s.get('l5s1_shear_n'), '.1f', 'N')} |",
        f"| force coactivity | {_fmt(s.get('force_coactivity'), '.3f')} |",
        "",
        "| level | compression N | shear N | external N m | muscle N m | passive N m |",
        "|---|---|---|---|---|---|",
    ]
    for lv in state.levels:
        lines.append(f"| {lv['name']} | {_fmt(lv.get('compression_n'), '.1f')} | "
                     f"{_fmt(lv.get('shear_n'), '.1f')} | "
                     f"{_fmt(lv.get('external_moment_nm'), '.2f')} | "
                     f"{_fmt(lv.get('muscle_moment_nm'), '.2f')} | "
                     f"{_fmt(lv.get('passive_moment_nm'), '.2f')} |")
    lines += ["", "Moments on the body above the level, extension positive; compression "
              "positive squeezing the segment, shear positive pushing the body above anteriorly."]
    return "\n".join(lines) + "\n"


def scalar_results(summary: dict) -> dict:
    ts = summary.get("trunk_stiffness_nm_per_rad") or {}
    out = {k: summary.get(k) for k in ("q", "sm_hand_n", "sm_t1_n", "critical_q",
                                       "l5s1_compression_n", "l5s1_shear_n", "force_coactivity",
                                       "hand_load_n", "load_pct")}
    out.update({f"trunk_stiffness_{k}_nm_per_rad": ts.get(k) for k in ("first", "second",
                                                                       "total")})
    out["stable"] = summary.get("stable")
    # AnyValues drops None; NaN marks "none" (not finite / not analysed) explicitly.
    return {k: (float("nan") if v is None else (float(v) if not isinstance(v, bool) else v))
            for k, v in out.items()}


def about_markdown(log: SubjectLog, errors: dict[str, float], notes: list[str]) -> str:
    worst = max(errors.values()) if errors else None
    lines = [
        f"## {log.participant_id}: {log.path.name}",
        "",
        f"Tasks with a model state ({len(log.tasks)}): "
        + (", ".join(f"{s.index}: {s.name}" for s in log.tasks.values()) or "none")
        + f" (the `{TASK_TIMELINE}` timeline's index); all on `{SESSION_TIMELINE}`, the "
          "session axis of the MCAP (recordings end to end, 1 s apart).",
        "",
        "Sagittal model in the x-y plane: x anterior, y superior (m), z lateral. Drawn from the "
        "MCAP: body origins (`/spine/origins`), muscle paths (`/muscles/*`: colour = force / "
        "maximal active force, blue to yellow to red, grey = no force; radius "
        f"{MUSCLE_MIN_RADIUS_M * 1e3:g} mm + {MUSCLE_RADIUS_M_PER_N * 1e6:g} mm per kN), "
        f"level loads (`/loads/*`: {LOAD_SCALE_M_PER_N * 1e6:g} mm per kN; compression red "
        "along the disc normal, shear orange along the disc plane, both the load of the body "
        "above on the segment), buckling and vibration modes (`/modes/*`, rigid-body "
        f"displacement of each body's axis, largest point moved {MODE_DISPLAY_M * 1e3:g} mm; "
        "sign arbitrary).",
        "",
        "From the subject-scaled reference anatomy placed with the logged poses: level centres, "
        "disc planes (`/spine/discs`: side = sqrt(disc area), thickness = disc height), "
        "vertebral bodies (`/spine/vertebrae/*`: boxes between the discs, cross-section of the "
        "disc area; display only), pelvis and torso outlines (convex hulls of the body's model "
        "points: joint centres, T1, shoulder, muscle attachments except the abdominal wall), "
        "arms (both, lumped) and the grip.",
        "",
        "Anatomy check (largest distance between the anatomy's points and the logged chain): "
        + ("no model state" if worst is None else f"{worst:.1e} m"
           + (" - OK" if worst <= GEOMETRY_TOL_M else " - WARNING: the anatomy does not match "
              "the logged model (other model file or parameters?); the anatomy-derived "
              "drawing is approximate")),
    ]
    units = [(t, m["units"]) for t, m in log.channel_metadata.items() if m.get("units")]
    if units:
        lines += ["", "Units of the MCAP's channels (channel metadata):"]
        lines += [f"- `{t}`: {u}" for t, u in units]
    if notes:
        lines += ["", "Notes:"] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"
