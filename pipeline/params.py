"""Typed parameters: one dataclass per section of ``pipeline/data/params_default.yaml``.

Each field states its unit, its admissible values (bounds) and its source; the class docstring
lists them (built from the fields, so they cannot disagree), ``docs/params.md`` is generated
from them (``python -m pipeline.params > docs/params.md``; a test keeps it current), and the
bounds are the ones ``pipeline.config`` enforces when a params file is read. The values
themselves live in the defaults file only; ``pipeline.config.typed_params`` turns a merged,
validated params mapping into a :class:`Params` (strictly: an unknown key is an error with a
"did you mean"). The ``uncertainty`` section's values are checked where they are read
(``pipeline.uncertainty.inputs.settings_from_params``: choices, powers of two, addresses);
its fields here state them.
"""

from __future__ import annotations

import math
import sys
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from typing import Any

__all__ = ["Bounds", "POSITIVE", "AT_LEAST_ONE", "NON_NEGATIVE", "NON_NEGATIVE_INT",
           "FRACTION", "Params", "SECTIONS", "bounds_by_key", "markdown_table"]


@dataclass(frozen=True)
class Bounds:
    """Admissible values: ``ok(value)``; ``text`` is what an error says is expected."""

    text: str
    ok: Any

    def __call__(self, value) -> bool:
        return bool(self.ok(value))


def _finite_positive(v) -> bool:
    return v > 0 and math.isfinite(v)


POSITIVE = Bounds("a positive finite number", _finite_positive)
AT_LEAST_ONE = Bounds("an integer >= 1", lambda v: v >= 1)
NON_NEGATIVE = Bounds("a number >= 0", lambda v: v >= 0)
NON_NEGATIVE_INT = Bounds("an integer >= 0", lambda v: v >= 0)
FRACTION = Bounds("a fraction in 0..1", lambda v: 0 <= v <= 1)


def param(unit: str, source: str, doc: str, *, bounds: Bounds | None = None,
          allowed: str | None = None) -> Any:
    """A field: ``unit`` ("-" when dimensionless, "" when not a quantity), ``source`` (a paper,
    a file, or "assumption"), ``doc`` (what it is); ``bounds`` are checked on load,
    ``allowed`` describes admissible values checked elsewhere (choices, shapes)."""
    return field(metadata={"unit": unit, "source": source, "doc": doc, "bounds": bounds,
                           "allowed": allowed})


def section(cls):
    """A frozen dataclass whose docstring lists every field with unit, bounds and source."""
    cls = dataclass(frozen=True)(cls)
    lines = [(cls.__doc__ or "").strip(), "", "Fields:", ""]
    for f in fields(cls):
        if is_dataclass(_type_of(cls, f)):
            lines.append(f"- ``{f.name}``: :class:`{_type_of(cls, f).__name__}`.")
            continue
        m = f.metadata
        lines.append(f"- ``{f.name}`` [{m['unit'] or 'not a quantity'}; "
                     f"{_admissible(m)}]: {m['doc']} Source: {m['source']}.")
    cls.__doc__ = "\n".join(lines)
    return cls


def _admissible(meta) -> str:
    if meta["bounds"] is not None:
        return meta["bounds"].text
    return meta["allowed"] or "any value of its type"


def _type_of(cls, f):
    t = f.type
    if isinstance(t, str):
        t = eval(t, vars(sys.modules[cls.__module__]))  # noqa: S307 - our own annotations
    return t


# ------------------------------------------------------------------------------ sections

_SEED003 = "seed 003"


@section
class SigmaMaxByGroup:
    """Per-group maximal active stress (null: ``model.sigma_max_pa``)."""

    RA: float | None = param("Pa", "seed 003 (group values after Ghezelbash, El Ouaaid et al. "
                             "2018, Table 3, not reproduced)", "rectus abdominis.",
                             allowed="a positive number or null")
    EO: float | None = param("Pa", "as RA", "external oblique.", allowed="as RA")
    IO: float | None = param("Pa", "as RA", "internal oblique.", allowed="as RA")
    Ps: float | None = param("Pa", "as RA", "psoas.", allowed="as RA")
    QL: float | None = param("Pa", "as RA", "quadratus lumborum.", allowed="as RA")
    MF: float | None = param("Pa", "as RA", "multifidus.", allowed="as RA")
    IL: float | None = param("Pa", "as RA", "iliocostalis.", allowed="as RA")
    LTpT: float | None = param("Pa", "as RA", "longissimus thoracis pars thoracis.",
                               allowed="as RA")
    LTpL: float | None = param("Pa", "as RA", "longissimus thoracis pars lumborum.",
                               allowed="as RA")
    LD: float | None = param("Pa", "as RA", "latissimus dorsi.", allowed="as RA")


@section
class ModelParams:
    """``model``: the musculoskeletal model (docs/model.md)."""

    osim_path: str | None = param("", "the packaged LFB model (pipeline/data/lfb)",
                                  "the OpenSim model file; null: the packaged one.",
                                  allowed="a path string or null")
    sigma_max_pa: float = param("Pa", "seeds 000 and 003 (0.6 MPa, after Ghezelbash et al. "
                                "2018)", "maximal active muscle stress.", bounds=POSITIVE)
    sigma_max_by_group_pa: SigmaMaxByGroup = param("Pa", _SEED003, "per-group maximal stress.")
    model_specific_tension_pa: float = param(
        "Pa", "assumption: equal to sigma_max (the LFB file states none)",
        "specific tension that turns the file's max_isometric_force into a PCSA.",
        bounds=POSITIVE)
    passive_muscle_force: bool = param("", "seed 003 (neglected for upright tasks)",
                                       "include passive fibre forces.")
    masses: str = param("", "docs/model.md section 2; seed 000 Table 1",
                        "segment masses and centres of mass from the model file or seed 000.",
                        allowed="osim or seed000")
    osim_subject_mass_kg: float | None = param(
        "kg", "assumption: the packaged file is the reference subject",
        "body mass of the subject the file's masses belong to; null: the reference subject's.",
        allowed="a positive number or null")
    osim_is_scaled: bool = param("", "OpenSim's Scale tool (a lab's own file)",
                                 "the file is already scaled to the subject.")


@section
class SexFactors:
    """A factor per sex."""

    F: float = param("-", "assumption: 1 (no sex difference beyond the scaling laws)",
                     "female.", bounds=POSITIVE)
    M: float = param("-", "as F", "male.", bounds=POSITIVE)


@section
class ScalingParams:
    """``scaling``: subject-specific scaling (seed 003 Fig. S1; docs/model.md section 4)."""

    muscle_area_sex_factor: SexFactors = param("-", _SEED003, "muscle areas by sex.")
    disc_area_sex_factor: SexFactors = param("-", _SEED003, "disc areas by sex.")


@section
class RhythmPrior:
    """``equilibrium.rhythm_prior``: segmental departures from the lumbar rhythm, priced by
    their size against the between-subject spread (docs/model.md section 5)."""

    max_sigmas: float = param("-", "assumption", "bound on each departure in sigma_k.",
                              bounds=Bounds("a number in 0..10", lambda v: 0 <= v <= 10))
    sd_scale: float = param("-", "trunk_model.yaml rhythm_variability (1: the published "
                            "spread)", "multiplies every sigma_k.", bounds=POSITIVE)


@section
class EquilibriumParams:
    """``equilibrium``: the kinematics-driven equilibrium (seed 003 section 2.2)."""

    max_iterations: int = param("-", "assumption", "iterations of the equilibrium loop.",
                                bounds=AT_LEAST_ONE)
    force_change_tol: float = param("-", "seed 003 (< 1 % change between iterations)",
                                    "relative change of muscle forces that ends the loop.",
                                    bounds=POSITIVE)
    residual_tol_rel: float = param("-", "assumption", "level residual over max(|external "
                                    "moment|, 1 N m) accepted as zero.", bounds=POSITIVE)
    osqp_eps: float = param("-", "assumption (the active set is then solved exactly)",
                            "OSQP eps_abs = eps_rel.", bounds=POSITIVE)
    osqp_max_iter: int = param("-", "assumption", "OSQP iteration limit.",
                               bounds=AT_LEAST_ONE)
    rhythm_prior: RhythmPrior = param("-", "docs/model.md section 5", "the rhythm prior.")
    emg_gain_sd: float = param("-", "Dankaerts et al. 2004 (between-day SE 4-36 %, mean 17 %); "
                               "assumption 0.3", "relative SD of a fascicle's force given its "
                               "electrode's nEMG (EMG-assisted mode).", bounds=POSITIVE)
    cubed_stress_scale_pa: float = param("Pa", "assumption: the maximal stress",
                                         "stress that makes the minimum-cubed-stress "
                                         "criterion dimensionless.", bounds=POSITIVE)
    gain_bounds: list | None = param("-", "seed 003 Eq. 3 (none)", "bounds [min, max] on the "
                                     "EMG-assisted gains; null: none.",
                                     allowed="null or [min, max] with 0 <= min < max")


@section
class FramesParams:
    """``frames``: recorded trials frame by frame (trunkstab frames, the lift stage;
    docs/frames.md)."""

    acceleration_half_window_s: float = param(
        "s", "assumption (passes a lift's content; docs/frames.md)", "half-window of the "
        "least-squares quadratic for the dynamic mode's accelerations.", bounds=POSITIVE)
    acceleration_min_points: int = param(
        "-", "a quadratic needs three frames", "fewest frames of that fit.",
        bounds=Bounds("an integer >= 3 (a quadratic needs three frames)",
                      lambda v: isinstance(v, int) and v >= 3))
    electrode_proxies: dict | None = param(
        "", "docs/frames.md", "{missing electrode: recorded electrode whose nEMG it takes}; "
        "null: none.", allowed="null or a mapping between electrodes")
    column_map: dict | None = param("", "docs/frames.md", "column map of frames files; null: "
                                    "the field names.", allowed="null or a mapping")
    emg_column_map: dict | None = param("", "docs/frames.md", "column map of EMG (.sto) files.",
                                        allowed="null or a mapping")
    warm_start: bool = param("", "docs/frames.md (speed)", "start each frame from the "
                             "previous frame's solution.")
    stability_every: int = param(
        "frames", "assumption", "the lift stage's margins and critical q every N frames.",
        bounds=Bounds("an integer >= 0 (0: no stability)",
                      lambda v: isinstance(v, int) and v >= 0))


@section
class StabilityParams:
    """``stability``: buckling margins and trunk stiffness (seed 003; docs/model.md
    section 6)."""

    q: float = param("-", "seed 003 (q = 70 for the margins)", "the stiffness coefficient "
                     "of the margins.", bounds=POSITIVE)
    q_stiffness: float = param("-", "seed 003 Eq. 8 (q = 5)", "the stiffness coefficient of "
                               "trunk stiffness.", bounds=POSITIVE)


@section
class EmgParams:
    """``signals.emg``: raw EMG processing (seed 003 section 2.1; docs/signals.md)."""

    bandpass_hz: list = param("Hz", "seed 003 (30-450 Hz)", "band-pass edges [low, high].",
                              allowed="[low, high] with 0 < low < high")
    bandpass_order: int = param("-", "seed 003 (8th-order zero-lag: N = 4)", "scipy's N of "
                                "the band-pass.", bounds=AT_LEAST_ONE)
    envelope_cutoff_hz: float = param("Hz", "assumption (2-3 Hz suits static holds; "
                                      "docs/signals.md)", "envelope low-pass cut-off.",
                                      bounds=POSITIVE)
    envelope_order: int = param("-", "seed 003 (fourth-order zero-lag)", "envelope low-pass "
                                "order.", bounds=AT_LEAST_ONE)
    min_rate_hz: float = param("Hz", "2 x the 450 Hz band edge", "lowest EMG sampling rate "
                               "accepted.", bounds=POSITIVE)
    mvc_edge_s: float = param("s", "assumption", "envelope samples this close to a trial's "
                              "ends are not MVC peaks.", bounds=NON_NEGATIVE)


@section
class ImuParams:
    """``signals.imu``: inclination filtering."""

    lowpass_hz: float = param("Hz", "seed 003 (zero-lag fourth-order Butterworth, 3 Hz)",
                              "low-pass cut-off.", bounds=POSITIVE)
    order: int = param("-", _SEED003, "low-pass order.", bounds=AT_LEAST_ONE)


@section
class HoldParams:
    """``signals.hold``: the steady window of each hold."""

    window_start_s: float = param("s", "assumption (the demo holds last 5 s)", "window start.",
                                  bounds=NON_NEGATIVE)
    window_duration_s: float = param("s", "assumption", "window length.", bounds=POSITIVE)


@section
class QualityParams:
    """``signals.quality``: channel quality checks (docs/signals.md)."""

    flat_rms_v: float = param("V", "assumption", "raw rms (mean removed) below this: a flat "
                              "channel, an error.", bounds=POSITIVE)
    clip_flag_fraction: float = param("-", "assumption", "share of samples at the extreme "
                                      "values flagged above this.", bounds=FRACTION)
    clip_error_fraction: float = param("-", "assumption", "... and an error above this.",
                                       bounds=FRACTION)
    hum_band_hz: float = param("Hz", "assumption", "half-width of the 50/60 Hz line bands.",
                               bounds=POSITIVE)
    hum_flag_ratio: float = param("-", "assumption", "line-band share of the 20-450 Hz raw "
                                  "power flagged above this.", bounds=FRACTION)
    nemg_flag: float = param("-", "assumption (MVC not maximal)", "task nEMG flagged above "
                             "this.", bounds=POSITIVE)


@section
class SignalsParams:
    """``signals``: raw-signal processing (trunkstab ingest; seed 003 section 2.1). Orders are
    scipy's N; every filter runs forward and backward."""

    emg: EmgParams = param("", _SEED003, "EMG.")
    imu: ImuParams = param("", _SEED003, "IMU inclinations.")
    hold: HoldParams = param("", "assumption", "hold windows.")
    quality: QualityParams = param("", "assumption", "quality checks.")


@section
class IngestParams:
    """``ingest``: reading a subject's recordings (docs/signals.md)."""

    c3d_reader: str = param("", "docs/signals.md (the project's bounded reader, or ezc3d in "
                            "a guarded worker)", "C3D data reader.", allowed="numpy or ezc3d")
    label_map: str | None = param("", "a lab's own labels", "TSV (source_label, channel); "
                                  "null: none.", allowed="a path string or null")
    imu_units: str | None = param("", "docs/signals.md", "units of IMU inclinations whose file "
                                  "states none; null: such a file is an error.",
                                  allowed="deg, rad or null")
    mvc_tasks: list = param("", _SEED003, "the MVC tasks.",
                            allowed="a non-empty list of task names")
    mcap_raw_emg: bool = param("", "assumption", "raw EMG (integer microvolts) in the MCAP.")
    mcap_envelope_rate_hz: float = param("Hz", "assumption", "rate at which envelopes and IMU "
                                         "angles are logged.", bounds=POSITIVE)


@section
class SynthParams:
    """``synth``: the demo cohort (docs/signals.md, the demo cohort)."""

    seed: int = param("-", "assumption", "the demo cohort is a pure function of this seed.")
    n_female: int = param("subjects", "assumption", "women in the demo cohort.",
                          bounds=NON_NEGATIVE_INT)
    n_male: int = param("subjects", "assumption", "men in the demo cohort.",
                        bounds=NON_NEGATIVE_INT)
    workers: int = param("processes", "assumption (results do not depend on it)",
                         "processes of the synth stage.", bounds=AT_LEAST_ONE)


_UNC = "docs/uncertainty.md section 2"


@section
class SensitivityParams:
    """``uncertainty.sensitivity``: global sensitivity of reference subject-tasks (Morris
    screening, then Sobol indices; SALib)."""

    subject_tasks: list = param("", _UNC, "reference subject-tasks for the indices; [] none.",
                                allowed="a list of 'sub-XX/task'")
    sobol_n: int = param("samples", _UNC + " (N (G + 2) analyses)", "Saltelli base sample.",
                         allowed="a power of 2 (>= 2)")
    max_sobol_inputs: int = param("groups", _UNC, "more input groups than this: Morris "
                                  "screening first.", allowed="an integer >= 1")
    morris_trajectories: int = param("trajectories", _UNC + " (r (G + 1) analyses)",
                                     "Morris trajectories r.", allowed="an integer >= 2")
    morris_levels: int = param("levels", "SALib's default (4)", "Morris grid levels.",
                               allowed="an integer >= 2")
    conf_level: float = param("-", "assumption (the usual 95 %)", "bootstrap confidence of "
                              "the indices.", allowed="a fraction in (0, 1)")
    num_resamples: int = param("resamples", "assumption", "bootstrap resamples.",
                               allowed="an integer >= 10")


@section
class UncertaintyParams:
    """``uncertainty``: parameter uncertainty over the cohort (trunkstab uncertainty, the
    uncertainty stage; the input laws in pipeline/data/uncertainty.yaml)."""

    inputs: str | None = param("", "pipeline/data/uncertainty.yaml (each law with its source)",
                               "declared input laws; null: the packaged file.",
                               allowed="a path string or null")
    seed: int = param("-", "assumption", "every draw is a pure function of this seed.",
                      allowed="an integer >= 0")
    draws: int = param("draws", _UNC + " (resolves the 95 % sign rule)",
                       "draws per subject-task.", allowed="an integer >= 2 (a power of 2 "
                       "for sobol)")
    sampler: str = param("", _UNC, "sampling design.", allowed="lhs or sobol")
    batch_size: int = param("analyses", "docs/uncertainty.md section 4 (about 2 s of work per "
                            "task)", "analyses per Dask task.", allowed="an integer >= 1")
    workers: int | None = param("processes", "assumption (results do not depend on it)",
                                "local cluster workers; null: the cores.",
                                allowed="an integer >= 1 or null")
    scheduler: str | None = param("", "docs/uncertainty.md section 4", "an existing Dask "
                                  "cluster; null: a local one.",
                                  allowed="null or an address such as tcp://host:8786")
    interval: float = param("-", "assumption (a 90 % interval)", "central interval reported "
                            "per output.", allowed="a fraction in (0, 1)")
    survive_fraction: float = param("-", "assumption (95 % of draws)", "a finding survives: "
                                    "its sign in at least this share of draws.",
                                    allowed="a fraction in (0, 1)")
    sensitivity: SensitivityParams = param("", _UNC, "global sensitivity.")


@dataclass(frozen=True)
class Params:
    """Every section of the params, typed."""

    model: ModelParams
    scaling: ScalingParams
    equilibrium: EquilibriumParams
    frames: FramesParams
    stability: StabilityParams
    signals: SignalsParams
    ingest: IngestParams
    synth: SynthParams
    uncertainty: UncertaintyParams


SECTIONS = {f.name: _type_of(Params, f) for f in fields(Params)}


def walk(cls=None, prefix: str = ""):
    """``(dotted key, field, owning class)`` of every leaf field, in file order."""
    items = SECTIONS.items() if cls is None else ((f.name, _type_of(cls, f))
                                                  for f in fields(cls))
    for name, t in items:
        if cls is None:
            yield from walk(t, f"{name}.")
            continue
        f = next(x for x in fields(cls) if x.name == name)
        if is_dataclass(t):
            yield from walk(t, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", f, cls


def bounds_by_key() -> dict[str, Bounds]:
    """``{dotted key: Bounds}`` of every bounded field (what pipeline.config enforces)."""
    return {key: f.metadata["bounds"] for key, f, _ in walk() if f.metadata["bounds"]}


def build(cls, data: dict, *, where: str, prefix: str, error) -> Any:
    """``cls`` from a mapping, strictly: an unknown key (with a "did you mean") or a missing
    one raises ``error`` (pipeline.config.ConfigError)."""
    import difflib

    if not isinstance(data, dict):
        raise error(f"{where}: '{prefix.rstrip('.')}' must be a mapping, got {data!r}")
    names = [f.name for f in fields(cls)]
    for key in data:
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
            raise error(f"{where}: unknown key '{prefix}{key}'{hint}")
    values = {}
    for f in fields(cls):
        if f.name not in data:
            if f.default is not MISSING or f.default_factory is not MISSING:
                continue
            raise error(f"{where}: missing key '{prefix}{f.name}'")
        t = _type_of(cls, f)
        value = data[f.name]
        values[f.name] = (build(t, value, where=where, prefix=f"{prefix}{f.name}.", error=error)
                          if is_dataclass(t) else value)
    return cls(**values)


def markdown_table() -> str:
    """The parameter table of docs/params.md."""
    rows = ["# Parameters", "",
            "Generated by `python -m pipeline.params > docs/params.md` from the typed sections",
            "of `pipeline/params.py` (the values: `pipeline/data/params_default.yaml`); a test",
            "keeps it current. Unknown keys in a params file are errors (\"did you mean\").",
            "", "| key | unit | admissible | source | meaning |", "|---|---|---|---|---|"]
    for key, f, _ in walk():
        m = f.metadata
        rows.append(f"| `{key}` | {m['unit'] or '–'} | {_admissible(m)} | {m['source']} | "
                    f"{m['doc']} |")
    rows += [""]
    return "\n".join(rows)


if __name__ == "__main__":
    sys.stdout.write(markdown_table())
