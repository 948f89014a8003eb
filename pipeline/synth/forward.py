"""The demo truth's forward model: how it differs from the pipeline's inverse model.

The pipeline analyses a subject with the published lumbar rhythm (as the centre of its prior),
one maximal stress (0.6 MPa), no passive fibre force, no prescribed co-activation, nEMG
proportional to force and one muscle per electrode. The truth a demo subject is generated
from differs in each of these, one switch per difference (``DIFFERENCES``), with values drawn
per subject from ``synth_cohort.yaml: forward_model`` (each with its source or marked as an
assumption there):

- ``rhythm``: the subject's own lumbar rhythm, shares drawn around the published one with the
  published between-subject spread of segmental shares;
- ``sigma_max``: a maximal stress per muscle group (a subject factor times a group factor);
- ``passive_fibre``: passive fibre force on (Thelen 2003 curve, the file's parameters), with
  no fascicle stretched beyond the subject's ``standing_stretch_max`` optimal lengths in
  relaxed standing;
- ``coactivation``: abdominal (EO, IO, RA) excitation floors per subject, rising with the
  hand-load moment, EO's larger in females; the truth recruitment is minimum cubed stress of
  the forces above these floors;
- ``emg_nonlinearity``: activation ``a = (exp(A u) - 1) / (exp(A) - 1)`` of excitation
  (nEMG) ``u``, ``A <= 0`` per subject and group (A = 0: linear);
- ``crosstalk``: per subject, a neighbour's signal picked up by an electrode.

With every switch off the forward model is the pipeline's own physiology solved by minimum
cubed stress (the baseline of the one-difference-at-a-time study, ``pipeline.synth.drivers``).
All draws come from one generator in a fixed order (``draw_forward``), so a subject's truth is
a pure function of the seed and its index.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np

from pipeline.anatomy.posture import TaskSpec
from pipeline.anatomy.subject import Subject
from pipeline.mechanics.equilibrium import build_task, solve_equilibrium
from pipeline.mechanics.kinematics import rhythm_angles
from pipeline.mechanics.muscle_paths import PathLayout
from pipeline.stability.trunk import trunk_stability
from pipeline.vocabulary import parse_task

__all__ = ["DIFFERENCES", "ABDOMINAL_GROUPS", "ForwardDraws", "draw_forward", "truth_params",
           "truth_model", "activation_of_excitation", "excitation_of_activation",
           "hand_moment_nm", "ForwardTask", "solve_forward_task", "forward_model_record"]

DIFFERENCES = ("rhythm", "sigma_max", "passive_fibre", "coactivation", "emg_nonlinearity",
               "crosstalk")
ABDOMINAL_GROUPS = ("EO", "IO", "RA")


@dataclass(frozen=True)
class ForwardDraws:
    """One subject's values of every difference (whether or not a switch uses them)."""

    rhythm: np.ndarray                 # (6,) shares of the T11-S1 rotation, L5S1 first
    sigma_max_pa: dict[str, float]     # per muscle group
    standing_stretch_max: float        # passive fibres: cap of the standing fibre stretch
    coactivation_floor: dict[str, float]  # abdominal group -> excitation floor (fraction MVC)
    coactivation_per_nm: float         # growth of every floor per N m of hand-load moment
    nonlinearity_a: dict[str, float]   # muscle group -> A (<= 0)
    crosstalk: tuple[tuple[str, str, float], ...]  # (electrode, neighbour, fraction)


def _lognormal(rng: np.random.Generator, *, mean: float, sd: float) -> float:
    """A log-normal draw with the given arithmetic mean and SD."""
    s2 = np.log1p((sd / mean) ** 2)
    return float(mean * np.exp(rng.normal(-0.5 * s2, np.sqrt(s2))))


def draw_forward(rng: np.random.Generator, *, subject: Subject, model, data: dict
                 ) -> ForwardDraws:
    """Draw a subject's forward-model values (``synth_cohort.yaml: forward_model``).
    ``model`` is the subject's pipeline model (its rhythm and the rhythm's published spread)."""
    fm = data["forward_model"]
    # rhythm: log-normal shares with the published coefficient of variation, renormalised
    cv = np.asarray(model.rhythm_rom_cv, dtype=float)
    s = np.sqrt(np.log1p(cv**2))
    shares = np.asarray(model.rhythm, dtype=float) * np.exp(rng.normal(-0.5 * s**2, s))
    rhythm = shares / shares.sum()
    sm = fm["sigma_max"]
    groups = sorted(set(model.anatomy.muscles.groups))
    common = rng.normal(0.0, sm["subject_log_sd"])
    sigma = {}
    for g in groups:
        value = sm["median_pa"] * np.exp(common + rng.normal(0.0, sm["group_log_sd"]))
        sigma[g] = float(np.clip(value, *sm["limits_pa"]))
    pf = fm["passive_fibre"]
    stretch = float(rng.uniform(*pf["standing_stretch_max"]))
    co = fm["coactivation"]
    floors = {}
    for g in ABDOMINAL_GROUPS:
        spec = co["floor"][g][subject.sex]
        floors[g] = float(np.clip(_lognormal(rng, mean=spec["mean"], sd=spec["sd"]),
                                  *co["floor_limits"]))
    growth = co["per_nm"]
    per_nm = _lognormal(rng, mean=growth["mean"], sd=growth["sd"])
    lo, hi = fm["emg_nonlinearity"]["a_range"]
    nonlin = {g: float(rng.uniform(lo, hi)) for g in groups}
    ct = fm["crosstalk"]
    cross = tuple((dst, src, float(c * rng.uniform(*ct["subject_factor"])))
                  for dst, src, c in ct["pairs"])
    return ForwardDraws(rhythm=rhythm, sigma_max_pa=sigma, standing_stretch_max=stretch,
                        coactivation_floor=floors, coactivation_per_nm=per_nm,
                        nonlinearity_a=nonlin, crosstalk=cross)


def truth_params(base: dict, draws: ForwardDraws, switches) -> dict:
    """The params the truth's model is built and solved with: the packaged defaults plus the
    per-group maximal stresses and passive fibre force when those switches are on."""
    params = copy.deepcopy(base)
    if "sigma_max" in switches:
        params["model"]["sigma_max_by_group_pa"] = dict(draws.sigma_max_pa)
    params["model"]["passive_muscle_force"] = "passive_fibre" in switches
    return params


def truth_model(subject: Subject, draws: ForwardDraws, switches, *, base_params: dict):
    """(model, layout, params) of the truth: the subject's scaled model with the switched-on
    differences (rhythm replaced, per-group maximal stress, optimal fibre lengths so that no
    fascicle is stretched beyond ``standing_stretch_max`` in relaxed standing)."""
    from pipeline.analysis import subject_model

    params = truth_params(base_params, draws, switches)
    model, layout = subject_model(subject, params)
    if "rhythm" in switches:
        model = replace(model, rhythm=np.array(draws.rhythm, dtype=float))
    if "passive_fibre" in switches:
        m = model.anatomy.muscles
        stand = build_task(model, layout, spec=TaskSpec(posture="stand", hand_load_n=0.0),
                           pelvis_angle_rad=0.0, segment_angle_rad=np.zeros(6), params=params)
        fibre = (stand.paths.length_m - m.tendon_slack_length_m) / np.cos(m.pennation_angle_rad)
        l_opt = np.maximum(m.optimal_fiber_length_m, fibre / draws.standing_stretch_max)
        muscles = replace(m, optimal_fiber_length_m=l_opt)
        model = replace(model, anatomy=replace(model.anatomy, muscles=muscles))
        layout = PathLayout.from_muscles(muscles)
    return model, layout, params


def activation_of_excitation(u, a_shape: float):
    """``a = (exp(A u) - 1) / (exp(A) - 1)``; A = 0 is the identity."""
    u = np.asarray(u, dtype=float)
    if a_shape == 0.0:
        return u
    return np.expm1(a_shape * u) / np.expm1(a_shape)


def excitation_of_activation(a, a_shape: float):
    """Inverse of :func:`activation_of_excitation`."""
    a = np.asarray(a, dtype=float)
    if a_shape == 0.0:
        return a
    return np.log1p(a * np.expm1(a_shape)) / a_shape


def hand_moment_nm(model, layout, *, spec: TaskSpec, pelvis_angle_rad: float,
                   segment_angle_rad, params: dict) -> float:
    """Hand load times its lever in front of the L5-S1 centre (seed 003's external moment)."""
    task = build_task(model, layout, spec=spec, pelvis_angle_rad=pelvis_angle_rad,
                      segment_angle_rad=np.asarray(segment_angle_rad), params=params)
    return float(spec.hand_load_n * (task.arms.grip_m[0] - task.frames.centre_m[0, 0]))


@dataclass
class ForwardTask:
    force_n: np.ndarray            # active + passive tension per fascicle
    active_force_n: np.ndarray
    activation: dict[str, float]   # electrode -> group force / group maximal force
    excitation: dict[str, float]   # electrode -> its group's excitation (what EMG measures)
    hand_moment_nm: float
    l5s1_compression_n: float
    l5s1_shear_n: float
    converged: bool
    stability: dict[str, float | None]


def solve_forward_task(model, layout, params: dict, draws: ForwardDraws, switches, *,
                       task: str, t11_deg: float, s1_deg: float, electrode_groups: dict,
                       q: float, q_stiffness: float) -> ForwardTask:
    """Solve one hold task of the truth: minimum cubed stress of the forces above the
    abdominal floors, at the true rotations spread by the truth model's rhythm; its stability
    with the pipeline's stability analysis (q, q_stiffness)."""
    posture, load = parse_task(task)
    spec = TaskSpec(posture=posture, hand_load_n=load / 100.0 * model.weight_n)
    pelvis, segments = rhythm_angles(model.rhythm, s1_flexion_rad=np.radians(s1_deg),
                                     t11_flexion_rad=np.radians(t11_deg))
    moment = hand_moment_nm(model, layout, spec=spec, pelvis_angle_rad=pelvis,
                            segment_angle_rad=segments, params=params)
    muscles = model.anatomy.muscles
    fmax = model.max_active_force_n
    groups = np.asarray(muscles.groups)
    shape = {g: (draws.nonlinearity_a[g] if "emg_nonlinearity" in switches else 0.0)
             for g in sorted(set(muscles.groups))}
    floor = np.zeros(fmax.size)
    if "coactivation" in switches:
        for g in ABDOMINAL_GROUPS:
            u = draws.coactivation_floor[g] + draws.coactivation_per_nm * max(moment, 0.0)
            floor[groups == g] = float(activation_of_excitation(min(u, 1.0), shape[g])) \
                * fmax[groups == g]
    eq = solve_equilibrium(model, layout, spec=spec, pelvis_angle_rad=pelvis,
                           segment_angle_rad=segments, recruitment="min-cubed-stress",
                           params=params, min_force_n=floor)
    total = eq.force_n + eq.task.passive_muscle_force_n
    activation, excitation = {}, {}
    for electrode, group in electrode_groups.items():
        sel = groups == group
        a = float(eq.force_n[sel].sum() / fmax[sel].sum())
        activation[electrode] = a
        excitation[electrode] = float(excitation_of_activation(min(a, 1.0), shape[group]))
    stab = {"sm_hand_n": None, "sm_t1_n": None, "critical_q": None,
            "trunk_stiffness_first": None, "trunk_stiffness_second": None,
            "trunk_stiffness_total": None, "stable": None}
    if eq.feasible:
        st = trunk_stability(model, eq, q=q, q_stiffness=q_stiffness)
        ts = st.trunk_stiffness_nm_per_rad

        def finite(x):
            return None if x is None or not np.isfinite(x) else float(x)
        stab = {"sm_hand_n": finite(st.sm_hand_n), "sm_t1_n": finite(st.sm_t1_n),
                "critical_q": finite(st.critical_q),
                "trunk_stiffness_first": float(ts["first"]),
                "trunk_stiffness_second": float(ts["second"]),
                "trunk_stiffness_total": float(ts["total"]), "stable": bool(st.stable)}
    return ForwardTask(force_n=total, active_force_n=eq.force_n.copy(), activation=activation,
                       excitation=excitation, hand_moment_nm=moment,
                       l5s1_compression_n=float(eq.compression_n[0]),
                       l5s1_shear_n=float(eq.shear_n[0]),
                       converged=bool(eq.converged and eq.feasible), stability=stab)


def forward_model_record(draws: ForwardDraws, model, *, published_rhythm, data: dict,
                         passive_standing_n: float | None) -> dict:
    """The truth file's ``forward_model`` section: every difference from the pipeline's
    inverse model, what the pipeline assumes instead, its source and this subject's value."""
    fm = data["forward_model"]
    levels = list(model.anatomy.level_names)
    return {
        "recruitment": {
            "truth": "minimum sum of cubed stresses of the forces above the abdominal "
                     "co-activation floors (coactivation), the rhythm prior as in the "
                     "pipeline",
            "pipeline": "EMG-assisted optimisation of seed 003 Eq. 2-3",
            "source": fm["recruitment_note"]},
        "rhythm": {
            "truth": dict(zip(levels, map(float, draws.rhythm), strict=True)),
            "pipeline": dict(zip(levels, map(float, published_rhythm), strict=True)),
            "source": fm["rhythm"]["source"]},
        "sigma_max": {"truth_pa": dict(draws.sigma_max_pa),
                      "pipeline_pa": float(model.sigma_max_pa),
                      "source": fm["sigma_max"]["source"]},
        "passive_fibre": {"truth": "on", "pipeline": "off",
                          "standing_stretch_max": draws.standing_stretch_max,
                          "passive_force_relaxed_standing_n": passive_standing_n,
                          "source": fm["passive_fibre"]["source"]},
        "coactivation": {"excitation_floor": dict(draws.coactivation_floor),
                         "growth_per_nm_hand_moment": draws.coactivation_per_nm,
                         "pipeline": "none prescribed (the gains decide)",
                         "source": fm["coactivation"]["source"]},
        "emg_nonlinearity": {"a_by_group": dict(draws.nonlinearity_a),
                             "form": "activation = (exp(A u) - 1) / (exp(A) - 1)",
                             "pipeline": "linear (A = 0)",
                             "source": fm["emg_nonlinearity"]["source"]},
        "crosstalk": {"pairs": [{"electrode": d, "picks_up": s, "fraction": c}
                                for d, s, c in draws.crosstalk],
                      "pipeline": "none (each electrode sees its own muscles)",
                      "source": fm["crosstalk"]["source"]},
    }
