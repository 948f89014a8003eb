"""Analysis parameters: packaged defaults, strictly validated overrides ("did you mean")."""

from __future__ import annotations

import copy
import difflib
import json
from functools import lru_cache
from pathlib import Path

import yaml

from pipeline.anatomy.data import DATA_DIR
from pipeline.errors import TrunkstabError
from pipeline.params import POSITIVE, Params, bounds_by_key, build

__all__ = ["ConfigError", "default_params", "load_params", "merge_params", "typed_params"]

DATA_FILES = ("params_default.yaml",)  # read by default_params (stages/deps.py)


class ConfigError(TrunkstabError, ValueError):
    """A params file or key that is not valid; the message names the file and the key."""


@lru_cache(maxsize=1)
def _defaults() -> dict:
    with open(DATA_DIR / "params_default.yaml", encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def default_params() -> dict:
    """A fresh copy of the default parameters."""
    return copy.deepcopy(_defaults())


def _merge(base: dict, override: dict, *, where: str, prefix: str = "") -> None:
    for key, value in override.items():
        dotted = f"{prefix}{key}"
        if key not in base:
            close = difflib.get_close_matches(str(key), list(base), n=1)
            hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
            raise ConfigError(f"{where}: unknown key '{dotted}'{hint}")
        current = base[key]
        if isinstance(current, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"{where}: '{dotted}' must be a mapping, got {value!r}")
            _merge(current, value, where=where, prefix=f"{dotted}.")
            continue
        if current is None or value is None:
            base[key] = value
        elif isinstance(current, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{where}: '{dotted}' must be true or false, got {value!r}")
            base[key] = value
        elif isinstance(current, int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{where}: '{dotted}' must be an integer, got {value!r}")
            base[key] = value
        elif isinstance(current, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where}: '{dotted}' must be a number, got {value!r}")
            base[key] = float(value)
        else:
            if not isinstance(value, type(current)):
                raise ConfigError(f"{where}: '{dotted}' must be {type(current).__name__}, "
                                  f"got {value!r}")
            base[key] = value


# Admissible values: key -> (predicate, what is expected), from the typed sections' bounds
# (pipeline/params.py: each field with its unit, bounds and source).
_RULES = {key: (b.ok, b.text) for key, b in bounds_by_key().items()}


def _validate(params: dict, *, where: str) -> None:
    for dotted, (ok, expected) in _RULES.items():
        value = params
        for part in dotted.split("."):
            value = value[part]
        if isinstance(value, bool) or not ok(value):
            raise ConfigError(f"{where}: '{dotted}' is {value!r}, expected {expected}")
    for group, value in params["model"]["sigma_max_by_group_pa"].items():
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not POSITIVE(value)):
            raise ConfigError(f"{where}: 'model.sigma_max_by_group_pa.{group}' is {value!r}, "
                              "expected a positive number or null")
    band = params["signals"]["emg"]["bandpass_hz"]
    if not (isinstance(band, list) and len(band) == 2 and all(
            isinstance(b, (int, float)) and not isinstance(b, bool) for b in band)
            and 0 < band[0] < band[1]):
        raise ConfigError(f"{where}: 'signals.emg.bandpass_hz' is {band!r}, expected "
                          "[low, high] in Hz with 0 < low < high")
    mvc = params["ingest"]["mvc_tasks"]
    if not (isinstance(mvc, list) and mvc and all(isinstance(t, str) for t in mvc)):
        raise ConfigError(f"{where}: 'ingest.mvc_tasks' is {mvc!r}, expected a non-empty list "
                          "of task names")
    if params["ingest"]["c3d_reader"] not in ("ezc3d", "numpy"):
        raise ConfigError(f"{where}: 'ingest.c3d_reader' is "
                          f"{params['ingest']['c3d_reader']!r}, expected ezc3d or numpy")
    label_map = params["ingest"]["label_map"]
    if label_map is not None and not isinstance(label_map, str):
        raise ConfigError(f"{where}: 'ingest.label_map' must be a path string or null")
    if params["ingest"]["imu_units"] not in (None, "deg", "rad"):
        raise ConfigError(f"{where}: 'ingest.imu_units' is {params['ingest']['imu_units']!r}, "
                          "expected deg, rad or null")
    if params["model"]["masses"] not in ("osim", "seed000"):
        raise ConfigError(f"{where}: 'model.masses' is {params['model']['masses']!r}, "
                          "expected osim or seed000")
    file_mass = params["model"]["osim_subject_mass_kg"]
    if file_mass is not None and (isinstance(file_mass, bool) or not isinstance(
            file_mass, (int, float)) or not POSITIVE(file_mass)):
        raise ConfigError(f"{where}: 'model.osim_subject_mass_kg' is {file_mass!r}, expected a "
                          "positive number (kg) or null")
    bounds = params["equilibrium"]["gain_bounds"]
    if bounds is not None and not (
            isinstance(bounds, list) and len(bounds) == 2
            and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
            and 0 <= bounds[0] < bounds[1]):
        raise ConfigError(f"{where}: 'equilibrium.gain_bounds' is {bounds!r}, expected null or "
                          "[min, max] with 0 <= min < max")
    _validate_frames(params, where=where)
    osim = params["model"]["osim_path"]
    if osim is not None and not isinstance(osim, str):
        raise ConfigError(f"{where}: 'model.osim_path' must be a path string or null")


def _validate_frames(params: dict, *, where: str) -> None:
    from pipeline.vocabulary import ELECTRODES

    fp = params["frames"]
    proxies = fp["electrode_proxies"]
    if proxies is not None:
        if not isinstance(proxies, dict):
            raise ConfigError(f"{where}: 'frames.electrode_proxies' is {proxies!r}, expected "
                              "null or {missing electrode: recorded electrode}")
        for key, value in proxies.items():
            for name in (key, value):
                if name not in ELECTRODES:
                    raise ConfigError(f"{where}: 'frames.electrode_proxies': '{name}' is not "
                                      f"an electrode ({', '.join(ELECTRODES)})")
            if key == value:
                raise ConfigError(f"{where}: 'frames.electrode_proxies': '{key}' maps to "
                                  "itself")
    for key in ("column_map", "emg_column_map"):
        value = fp[key]
        if value is not None and not (isinstance(value, dict)
                                      and all(isinstance(k, str) for k in value)):
            raise ConfigError(f"{where}: 'frames.{key}' is {value!r}, expected null or a "
                              "mapping field -> column (docs/frames.md)")


def merge_params(override: dict | None, *, where: str = "params") -> dict:
    """Defaults with ``override`` applied (nested mapping of the same keys), validated."""
    params = default_params()
    if override:
        if not isinstance(override, dict):
            raise ConfigError(f"{where}: top level must be a mapping")
        _merge(params, override, where=where)
    _validate(params, where=where)
    return params


def load_params(path: str | Path | None) -> dict:
    """Read a YAML or JSON params file over the defaults (``None``: the defaults)."""
    if path is None:
        return default_params()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ConfigError(f"{path}: not valid YAML ({problem}{at})") from None
    return merge_params(data or {}, where=str(path))


def typed_params(params: dict, *, where: str = "params") -> Params:
    """A params mapping (merged and validated: :func:`merge_params`) as typed sections
    (pipeline/params.py), strictly: an unknown or missing key is an error."""
    return build(Params, params, where=where, prefix="", error=ConfigError)
