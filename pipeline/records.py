"""Typed records of what passes between the pipeline's stages, each with one to/from JSON.

- :class:`Nemg`: the normalised EMG of the seven electrodes (fraction of MVC), in electrode
  order (``pipeline.vocabulary.ELECTRODES``): the one form nEMG has from the ingest tables
  (``nemg_<electrode>`` columns) through the solve record to the cohort table.
- :class:`ParticipantRecord`: a participant's anthropometrics (``subject()``: the
  :class:`~pipeline.anatomy.subject.Subject`).
- :class:`ScaleRecord`: ``build/scale/sub-XX.json``: the participant, the scaled model's
  summary and the status record; ``model(params)`` builds the scaled model once for a stage
  and checks it against the summary (a params change since the scale stage is an error, not
  a silently different model).
- :class:`SolvedTask`, :class:`SolveRecord`: ``build/solve/sub-XX/sub-XX_solve.json``: per
  task the analysis (``TaskAnalysis.to_dict``), the exact record of the solution
  (``pipeline.analysis.equilibrium_record``), the rotations and the ingest flags, or the
  reason it could not be analysed.
- :class:`StabilityTask`, :class:`StabilityRecord`: ``build/stability/sub-XX/
  sub-XX_stability.json``: per task the margins, critical q, frequencies, trunk stiffness,
  buckling modes and force coactivity.

``to_json`` gives the mapping written (keys in the order the files have always had, so the
records change no output byte); ``from_json`` reads one strictly: a missing key is a
:class:`RecordError` naming the file and the key. Docs: docs/pipeline.md (the stages).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import TrunkstabError
from pipeline.io.atomic import write_json_atomic
from pipeline.vocabulary import ELECTRODES

__all__ = ["RecordError", "Nemg", "ParticipantRecord", "ScaleRecord", "SolvedTask",
           "SolveRecord", "StabilityTask", "StabilityRecord", "NEMG_PREFIX"]

NEMG_PREFIX = "nemg_"  # the nEMG columns of the ingest tasks table and the cohort table


class RecordError(TrunkstabError, ValueError):
    """A stage record that cannot be read (names the file and the key)."""


def _need(d, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(d, dict):
        raise RecordError(f"{where}: expected a JSON object, got {type(d).__name__}")
    missing = [k for k in keys if k not in d]
    if missing:
        raise RecordError(f"{where}: missing key(s) {', '.join(missing)}")


def _read_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RecordError(f"{path}: cannot read ({exc})") from None


class _FileRecord:
    """``write``/``read`` of a record that is a whole file (``to_json``/``from_json``)."""

    def write(self, path) -> None:
        write_json_atomic(path, self.to_json())

    @classmethod
    def read(cls, path):
        return cls.from_json(_read_json(path), where=str(path))


# ------------------------------------------------------------------------------ nEMG


class Nemg(Mapping):
    """nEMG per electrode (fraction of MVC, a float each; its range is checked where it is
    used, ``pipeline.analysis.muscle_nemg``), read-only, iterated in electrode order."""

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, float]):
        unknown = [k for k in values if k not in ELECTRODES]
        missing = [e for e in ELECTRODES if e not in values]
        if unknown or missing:
            raise RecordError("nemg: " + "; ".join(
                ([f"unknown electrode(s) {', '.join(unknown)}"] if unknown else [])
                + ([f"missing electrode(s) {', '.join(missing)}"] if missing else []))
                + f" (expected {', '.join(ELECTRODES)})")
        self._values = {e: float(values[e]) for e in ELECTRODES}

    def __getitem__(self, electrode: str) -> float:
        return self._values[electrode]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Nemg({self._values!r})"

    def to_json(self) -> dict[str, float]:
        return dict(self._values)

    @classmethod
    def from_json(cls, d: Mapping[str, float]) -> Nemg:
        return cls(d)

    def to_columns(self) -> dict[str, float]:
        """``{nemg_<electrode>: value}`` (the tables' columns)."""
        return {NEMG_PREFIX + e: v for e, v in self._values.items()}

    @classmethod
    def from_columns(cls, row: Mapping) -> Nemg:
        """From a table row with ``nemg_<electrode>`` columns."""
        return cls({e: row[NEMG_PREFIX + e] for e in ELECTRODES})


# ------------------------------------------------------------------------------ scale

_PARTICIPANT_KEYS = ("participant_id", "sex", "age_yr", "height_m", "mass_kg")
_SUMMARY_KEYS = ("length_scale", "muscle_area_scale", "disc_area_scale", "segment_mass_kg",
                 "arm_mass_kg", "max_force_by_group_n")


@dataclass(frozen=True)
class ParticipantRecord:
    participant_id: str
    sex: str
    age_yr: float
    height_m: float
    mass_kg: float

    def subject(self):
        from pipeline.anatomy.subject import Subject

        return Subject(sex=self.sex, age_yr=self.age_yr, height_m=self.height_m,
                       mass_kg=self.mass_kg)

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in _PARTICIPANT_KEYS}

    @classmethod
    def from_json(cls, d: dict, *, where: str = "participant") -> ParticipantRecord:
        _need(d, _PARTICIPANT_KEYS, where)
        return cls(**{k: d[k] for k in _PARTICIPANT_KEYS})


@dataclass(frozen=True)
class ScaleRecord(_FileRecord):
    """One participant's scale file: the summary of the scaled model (None for a participant
    excluded at scaling) and the status record."""

    status_record: dict
    participant: ParticipantRecord | None = None
    summary: dict | None = None  # _SUMMARY_KEYS: scales, masses (kg), strength per group (N)

    def to_json(self) -> dict:
        if self.participant is None:
            return {"status_record": self.status_record}
        return {"participant": self.participant.to_json(), **self.summary,
                "status_record": self.status_record}

    @classmethod
    def from_json(cls, d: dict, *, where: str = "scale record") -> ScaleRecord:
        _need(d, ("status_record",), where)
        if "participant" not in d:
            return cls(status_record=d["status_record"])
        _need(d, _SUMMARY_KEYS, where)
        return cls(status_record=d["status_record"],
                   participant=ParticipantRecord.from_json(d["participant"],
                                                           where=f"{where}: participant"),
                   summary={k: d[k] for k in _SUMMARY_KEYS})


    @staticmethod
    def summarise(model) -> dict:
        """The summary of a scaled :class:`~pipeline.anatomy.subject.SubjectModel`."""
        strength: dict[str, float] = {}
        for g, f in zip(model.anatomy.muscles.groups, model.max_active_force_n, strict=True):
            strength[g] = strength.get(g, 0.0) + float(f)
        return {"length_scale": model.length_scale,
                "muscle_area_scale": model.muscle_area_scale,
                "disc_area_scale": model.disc_area_scale,
                "segment_mass_kg": float(np.sum(model.mass_kg)),
                "arm_mass_kg": float(sum(model.arm_segment_mass_kg.values())),
                "max_force_by_group_n": dict(sorted(strength.items()))}

    def model(self, params: dict):
        """The scaled model and its path layout for ``params``, built once, and required to
        be the model this record summarises (same scales, masses and strengths)."""
        from pipeline.analysis import subject_model

        if self.participant is None:
            raise RecordError(f"{self.status_record.get('participant_id', '?')}: excluded at "
                              "scaling, no model")
        scaled = subject_model(self.participant.subject(), params)
        now = self.summarise(scaled[0])
        if now != self.summary:
            diff = [k for k in _SUMMARY_KEYS if now[k] != self.summary[k]]
            raise RecordError(f"{self.participant.participant_id}: the model built now differs "
                              f"from the scale stage's ({', '.join(diff)}): re-run the scale "
                              "stage with these params")
        return scaled


# ------------------------------------------------------------------------------ solve


@dataclass(frozen=True)
class SolvedTask:
    """One task of a subject's solve record: solved (``result``, ``record``) or not
    (``error``)."""

    error: str | None = None
    result: dict | None = None           # TaskAnalysis.to_dict()
    record: dict | None = None           # pipeline.analysis.equilibrium_record
    t11_deg: float | None = None
    s1_deg: float | None = None
    ingest_flags: tuple[str, ...] = ()

    @property
    def solved(self) -> bool:
        return self.error is None

    @property
    def nemg(self) -> Nemg | None:
        n = None if self.record is None else self.record["nemg"]
        return None if n is None else Nemg.from_json(n)

    def to_json(self) -> dict:
        if self.error is not None:
            return {"error": self.error}
        return {"result": self.result, "record": self.record, "t11_deg": self.t11_deg,
                "s1_deg": self.s1_deg, "ingest_flags": list(self.ingest_flags)}

    @classmethod
    def from_json(cls, d: dict, *, where: str) -> SolvedTask:
        if isinstance(d, dict) and "error" in d:
            return cls(error=str(d["error"]))
        _need(d, ("result", "record", "t11_deg", "s1_deg", "ingest_flags"), where)
        return cls(result=d["result"], record=d["record"], t11_deg=d["t11_deg"],
                   s1_deg=d["s1_deg"], ingest_flags=tuple(d["ingest_flags"]))


@dataclass(frozen=True)
class SolveRecord(_FileRecord):
    participant_id: str
    tasks: dict[str, SolvedTask] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"participant_id": self.participant_id,
                "tasks": {t: s.to_json() for t, s in self.tasks.items()}}

    @classmethod
    def from_json(cls, d: dict, *, where: str = "solve record") -> SolveRecord:
        _need(d, ("participant_id", "tasks"), where)
        return cls(d["participant_id"], {t: SolvedTask.from_json(s, where=f"{where}: {t}")
                                         for t, s in d["tasks"].items()})



# ------------------------------------------------------------------------------ stability

_STABILITY_KEYS = ("stable", "q", "sm_hand_n", "sm_t1_n", "critical_q",
                   "natural_frequencies_hz", "trunk_stiffness_nm_per_rad", "buckling_modes",
                   "force_coactivity")


@dataclass(frozen=True)
class StabilityTask:
    stable: bool | None
    q: float
    sm_hand_n: float | None
    sm_t1_n: float | None
    critical_q: float | None
    natural_frequencies_hz: list
    trunk_stiffness_nm_per_rad: dict | None
    buckling_modes: dict | None
    force_coactivity: float | None

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in _STABILITY_KEYS}

    @classmethod
    def from_json(cls, d: dict, *, where: str = "stability task") -> StabilityTask:
        _need(d, _STABILITY_KEYS, where)
        return cls(**{k: d[k] for k in _STABILITY_KEYS})

    @classmethod
    def from_analysis(cls, analysis_dict: dict) -> StabilityTask:
        """From ``TaskAnalysis.to_dict()`` of an analysis with its stability."""
        return cls(**{k: analysis_dict[k] for k in _STABILITY_KEYS})


@dataclass(frozen=True)
class StabilityRecord(_FileRecord):
    participant_id: str
    q: float
    q_stiffness: float
    tasks: dict[str, StabilityTask] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"participant_id": self.participant_id, "q": self.q,
                "q_stiffness": self.q_stiffness,
                "tasks": {t: s.to_json() for t, s in self.tasks.items()}}

    @classmethod
    def from_json(cls, d: dict, *, where: str = "stability record") -> StabilityRecord:
        _need(d, ("participant_id", "q", "q_stiffness", "tasks"), where)
        return cls(d["participant_id"], d["q"], d["q_stiffness"],
                   {t: StabilityTask.from_json(s, where=f"{where}: {t}")
                    for t, s in d["tasks"].items()})

