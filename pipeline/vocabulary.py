"""The project's vocabulary in one place: the names of the electrodes, the tasks and the lumbar
levels, and how a task's name is made and read.

- Electrodes: the seven surface electrodes of seed 003 (left/right averaged), the keys of
  every nEMG table, in the order of ``pipeline/data/trunk_model.yaml: electrodes``; the
  abdominal ones are those of the muscle groups whose role is ``abdominal``.
- Levels: the lumbar motion segments, L5-S1 up to T12-L1 (``trunk_model.yaml: levels``).
- Tasks: relaxed standing (``stand``), the nine holds of seed 003 (``<posture><load %>``:
  three load positions by three hand loads, 0, 5 and 10 % of body weight) and the four MVC
  tasks; ``task_name`` and ``parse_task`` turn one form into the other.

Every module that names an electrode, a level or a task takes it from here (the data file is
read through ``pipeline.anatomy.data``, so editing it re-runs every stage that can see it:
docs/pipeline.md).
"""

from __future__ import annotations

import re

from pipeline.anatomy.data import trunk_model_data

__all__ = ["ELECTRODES", "ABDOMINAL_ELECTRODES", "BACK_ELECTRODES", "LEVELS",
           "HOLD_POSTURES", "POSTURES", "LOADS_PCT", "POSTURE_LOADS", "HOLD_TASKS",
           "SEED_TASKS", "MVC_TASKS", "TASKS", "task_name", "parse_task"]

_DATA = trunk_model_data()
ELECTRODES: tuple[str, ...] = tuple(_DATA["electrodes"])
ABDOMINAL_ELECTRODES: tuple[str, ...] = tuple(sorted(
    {g["electrode"] for g in _DATA["muscle_groups"] if g["role"] == "abdominal"},
    key=ELECTRODES.index))
BACK_ELECTRODES: tuple[str, ...] = tuple(e for e in ELECTRODES if e not in ABDOMINAL_ELECTRODES)
LEVELS: tuple[str, ...] = tuple(_DATA["levels"])

HOLD_POSTURES = ("l5s1", "shoulder", "extended")  # where the hands hold the load (seed 003)
POSTURES = ("stand", *HOLD_POSTURES)
LOADS_PCT = (0, 5, 10)                              # hand load, % of body weight (seed 003)
POSTURE_LOADS = tuple((p, load) for p in HOLD_POSTURES for load in LOADS_PCT)
SEED_TASKS = tuple(f"{p}{load:02d}" for p, load in POSTURE_LOADS)  # the nine seed 003 holds
HOLD_TASKS = ("stand", *SEED_TASKS)
MVC_TASKS = ("mvcflex", "mvcext", "mvclat", "mvcaxial")
TASKS = HOLD_TASKS + MVC_TASKS
_TASK_RE = re.compile(rf"({'|'.join(HOLD_POSTURES)})(\d\d)")


def task_name(posture: str, load_pct: float) -> str:
    """``task_name("shoulder", 10) == "shoulder10"``; relaxed standing is ``stand``."""
    return "stand" if posture == "stand" else f"{posture}{int(round(load_pct)):02d}"


def parse_task(task: str) -> tuple[str, float]:
    """``"shoulder10" -> ("shoulder", 10.0)``; ``"stand" -> ("stand", 0.0)``."""
    if task == "stand":
        return "stand", 0.0
    m = _TASK_RE.fullmatch(task)
    if not m:
        raise ValueError(f"task '{task}': expected stand or <l5s1|shoulder|extended><load %>")
    return m.group(1), float(m.group(2))
