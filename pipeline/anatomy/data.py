"""Packaged model data: the LFB OpenSim model and ``trunk_model.yaml`` (numbers with sources)."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

import yaml

__all__ = ["DATA_DIR", "LFB_OSIM", "trunk_model_data"]

DATA_DIR = Path(str(resources.files("pipeline") / "data"))
LFB_OSIM = DATA_DIR / "lfb" / "lumbarModel_unscaled.osim"
# the files of pipeline/data this module reads (stages/deps.py: a stage that imports it
# depends on them)
DATA_FILES = ("trunk_model.yaml", "lfb/lumbarModel_unscaled.osim")


@lru_cache(maxsize=4)
def trunk_model_data(path: str | None = None) -> dict:
    """The trunk-model data table (``pipeline/data/trunk_model.yaml`` unless ``path`` is given)."""
    file = Path(path) if path else DATA_DIR / "trunk_model.yaml"
    with open(file, encoding="utf-8") as fh:
        return yaml.safe_load(fh)
