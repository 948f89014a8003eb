"""Declared input distributions (``pipeline/data/uncertainty.yaml``) and the run's settings
(params ``uncertainty``), each checked with a one-line error naming the key.

An :class:`InputSpace` lists the scalar coordinates of one subject-task's draw: the lab-level
inputs (shared by the cohort), the subject-level ones and the subject-task ones; an input
declared ``per: electrode`` gives seven coordinates (``mvc_effort.multifidus``, ...). Every
coordinate maps a unit-cube value ``u`` to the input's value by its inverse CDF
(:meth:`Distribution.ppf`), so the cohort's Latin hypercube, SALib's Sobol points and Morris
grids all go through the same transform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy import stats as sps

from pipeline.anatomy.data import DATA_DIR, trunk_model_data
from pipeline.errors import TrunkstabError
from pipeline.vocabulary import ELECTRODES

__all__ = ["UncertaintyError", "Distribution", "InputDecl", "InputSpace", "Settings",
           "LEVELS", "DISTS", "KNOWN_INPUTS", "load_inputs", "settings_from_params",
           "default_inputs_file"]

DATA_FILES = ("uncertainty.yaml",)  # read by load_inputs (stages/deps.py)
LEVELS = ("lab", "subject", "subject_task")
DISTS = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "lognormal": ("sigma",),
         "normal": ("mean", "sd")}
# the inputs the model knows how to apply (pipeline/uncertainty/model.py), and their level
KNOWN_INPUTS = {"sigma_max_pa": "lab", "q": "lab", "q_stiffness": "lab",
                "rhythm_sd_scale": "lab", "muscle_area_factor": "subject",
                "disc_area_factor": "subject", "moment_arm_factor": "subject",
                "passive_stiffness_factor": "subject", "mvc_effort": "subject",
                "emg_noise": "subject_task"}
# admissible ``per`` of each input (None: one value)
PER = {"sigma_max_pa": (None, "group"), "mvc_effort": ("electrode",),
       "emg_noise": ("electrode",)}
MUSCLE_GROUPS = tuple(dict.fromkeys(g["group"] for g in trunk_model_data()["muscle_groups"]))
TRUNCATION = 0.005  # normal / lognormal: central 99 %


class UncertaintyError(TrunkstabError, ValueError):
    """A bad distribution file or ``uncertainty`` setting; the message names the key."""


def default_inputs_file() -> Path:
    return DATA_DIR / "uncertainty.yaml"


@dataclass(frozen=True)
class Distribution:
    kind: str
    args: tuple[float, ...]

    def ppf(self, u) -> np.ndarray:
        """Inverse CDF of unit-cube coordinates (arrays broadcast)."""
        u = np.asarray(u, dtype=float)
        if self.kind == "uniform":
            lo, hi = self.args
            return lo + (hi - lo) * u
        if self.kind == "loguniform":
            lo, hi = self.args
            return np.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u)
        v = TRUNCATION + (1.0 - 2.0 * TRUNCATION) * u
        if self.kind == "lognormal":
            (sigma,) = self.args
            return np.exp(sigma * sps.norm.ppf(v))
        mean, sd = self.args
        return mean + sd * sps.norm.ppf(v)

    def bounds(self) -> tuple[float, float]:
        lo, hi = self.ppf([0.0, 1.0])
        return float(lo), float(hi)


@dataclass(frozen=True)
class InputDecl:
    name: str
    dist: Distribution
    level: str
    per: str | None
    source: str

    @property
    def coordinates(self) -> tuple[str, ...]:
        if self.per == "electrode":
            return tuple(f"{self.name}.{e}" for e in ELECTRODES)
        if self.per == "group":
            return tuple(f"{self.name}.{g}" for g in MUSCLE_GROUPS)
        return (self.name,)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not \
            math.isfinite(value):
        raise UncertaintyError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _decl(name: str, entry, where: str) -> InputDecl:
    w = f"{where}: inputs.{name}"
    if not isinstance(entry, dict):
        raise UncertaintyError(f"{w}: expected a mapping with dist, level, source")
    if name not in KNOWN_INPUTS:
        raise UncertaintyError(f"{w}: unknown input; expected one of "
                               f"{', '.join(KNOWN_INPUTS)}")
    kind = entry.get("dist")
    if kind not in DISTS:
        raise UncertaintyError(f"{w}.dist: {kind!r}, expected one of {', '.join(DISTS)}")
    args = tuple(_number(entry.get(k), f"{w}.{k}") for k in DISTS[kind])
    if kind in ("uniform", "loguniform") and not args[0] < args[1]:
        raise UncertaintyError(f"{w}: low {args[0]} must be below high {args[1]}")
    if kind == "loguniform" and args[0] <= 0:
        raise UncertaintyError(f"{w}.low: {args[0]} must be > 0 for a log-uniform law")
    if kind in ("lognormal", "normal") and args[-1] <= 0:
        raise UncertaintyError(f"{w}.{DISTS[kind][-1]}: {args[-1]} must be > 0")
    level = entry.get("level")
    if level != KNOWN_INPUTS[name]:
        raise UncertaintyError(f"{w}.level: {level!r}, expected {KNOWN_INPUTS[name]} (where "
                               "this input acts)")
    per = entry.get("per")
    expected = PER.get(name, (None,))
    if per not in expected:
        what = " or ".join("nothing" if p is None else p for p in expected)
        raise UncertaintyError(f"{w}.per: {per!r}, expected {what}")
    source = entry.get("source")
    if not isinstance(source, str) or not source.strip():
        raise UncertaintyError(f"{w}.source: every distribution needs its published source "
                               "or 'assumption: <reason>'")
    allowed = {"dist", "level", "per", "source", "enters", "checked", *DISTS[kind]}
    extra = sorted(set(entry) - allowed)
    if extra:
        raise UncertaintyError(f"{w}: unknown key(s) {', '.join(extra)} for dist {kind}")
    return InputDecl(name, Distribution(kind, args), level, per, source.strip())


def load_inputs(path: str | Path | None = None) -> dict[str, InputDecl]:
    """The declared inputs of ``path`` (default: the packaged ``uncertainty.yaml``)."""
    path = Path(path) if path is not None else default_inputs_file()
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UncertaintyError(f"{path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise UncertaintyError(f"{path}: not valid YAML ({type(exc).__name__})") from None
    if not isinstance(data, dict) or not isinstance(data.get("inputs"), dict) or \
            not data["inputs"]:
        raise UncertaintyError(f"{path}: expected a mapping 'inputs' of at least one input")
    return {name: _decl(name, entry, str(path)) for name, entry in data["inputs"].items()}


class InputSpace:
    """The coordinates of one subject-task's draw, lab first, then subject, subject-task."""

    def __init__(self, decls: dict[str, InputDecl]):
        self.decls = dict(decls)
        self.blocks: dict[str, list[tuple[str, InputDecl]]] = {lv: [] for lv in LEVELS}
        for d in self.decls.values():
            for c in d.coordinates:
                self.blocks[d.level].append((c, d))

    @property
    def names(self) -> list[str]:
        return [c for lv in LEVELS for c, _ in self.blocks[lv]]

    def block_names(self, level: str) -> list[str]:
        return [c for c, _ in self.blocks[level]]

    def transform(self, level: str, u: np.ndarray) -> np.ndarray:
        """(n, d_level) unit coordinates of one block -> values."""
        u = np.atleast_2d(u)
        cols = [d.dist.ppf(u[:, j]) for j, (_, d) in enumerate(self.blocks[level])]
        return np.column_stack(cols) if cols else np.zeros((u.shape[0], 0))

    def transform_all(self, u: np.ndarray) -> np.ndarray:
        """(n, D) unit coordinates over :attr:`names` -> values."""
        u = np.atleast_2d(u)
        out, j = [], 0
        for lv in LEVELS:
            k = len(self.blocks[lv])
            out.append(self.transform(lv, u[:, j:j + k]))
            j += k
        return np.column_stack(out)

    def groups(self) -> dict[str, str]:
        """coordinate -> its input's name (electrode coordinates grouped per input)."""
        return {c: d.name for lv in LEVELS for c, d in self.blocks[lv]}


@dataclass(frozen=True)
class Settings:
    inputs_file: str | None
    seed: int
    draws: int
    sampler: str
    batch_size: int
    workers: int | None
    scheduler: str | None
    interval: float
    survive_fraction: float
    sensitivity_subject_tasks: tuple[str, ...]
    sobol_n: int
    max_sobol_inputs: int
    morris_trajectories: int
    morris_levels: int
    conf_level: float
    num_resamples: int


def _int(v, key: str, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise UncertaintyError(f"uncertainty.{key}: {v!r}, expected an integer >= {lo}")
    return v


def _power_of_two(v, key: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 2 or v & (v - 1):
        raise UncertaintyError(f"uncertainty.{key}: {v!r}, expected a power of 2 (>= 2)")
    return v


def _frac(v, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < 1.0:
        raise UncertaintyError(f"uncertainty.{key}: {v!r}, expected a fraction in (0, 1)")
    return float(v)


def settings_from_params(params: dict) -> Settings:
    """Check and read params ``uncertainty``."""
    u = params.get("uncertainty")
    if not isinstance(u, dict):
        raise UncertaintyError("uncertainty: missing section in params")
    sampler = u["sampler"]
    if sampler not in ("lhs", "sobol"):
        raise UncertaintyError(f"uncertainty.sampler: {sampler!r}, expected lhs or sobol")
    draws = _int(u["draws"], "draws", 2)
    if sampler == "sobol" and draws & (draws - 1):
        raise UncertaintyError(f"uncertainty.draws: {draws}, expected a power of 2 for the "
                               "sobol sampler")
    workers = u["workers"]
    if workers is not None:
        _int(workers, "workers", 1)
    scheduler = u["scheduler"]
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise UncertaintyError(f"uncertainty.scheduler: {scheduler!r}, expected null or an "
                               "address such as tcp://host:8786")
    inputs = u["inputs"]
    if inputs is not None and not isinstance(inputs, str):
        raise UncertaintyError(f"uncertainty.inputs: {inputs!r}, expected null or a path")
    s = u["sensitivity"]
    tasks = s["subject_tasks"]
    if not isinstance(tasks, list) or not all(isinstance(t, str) and t.count("/") == 1
                                              for t in tasks):
        raise UncertaintyError(f"uncertainty.sensitivity.subject_tasks: {tasks!r}, expected "
                               "a list of 'sub-XX/task' (e.g. sub-01/shoulder10)")
    seed = _int(u["seed"], "seed", 0)
    return Settings(
        inputs_file=inputs, seed=seed, draws=draws, sampler=sampler,
        batch_size=_int(u["batch_size"], "batch_size", 1), workers=workers,
        scheduler=scheduler, interval=_frac(u["interval"], "interval"),
        survive_fraction=_frac(u["survive_fraction"], "survive_fraction"),
        sensitivity_subject_tasks=tuple(tasks),
        sobol_n=_power_of_two(s["sobol_n"], "sensitivity.sobol_n"),
        max_sobol_inputs=_int(s["max_sobol_inputs"], "sensitivity.max_sobol_inputs", 1),
        morris_trajectories=_int(s["morris_trajectories"], "sensitivity.morris_trajectories",
                                 2),
        morris_levels=_int(s["morris_levels"], "sensitivity.morris_levels", 2),
        conf_level=_frac(s["conf_level"], "sensitivity.conf_level"),
        num_resamples=_int(s["num_resamples"], "sensitivity.num_resamples", 10))
