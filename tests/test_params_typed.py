"""Typed parameters (pipeline/params.py): one dataclass per section, strict, documented."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline import config, params
from pipeline.config import ConfigError, default_params, merge_params, typed_params

ROOT = Path(__file__).resolve().parents[1]


def _leaves(d: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in d.items():
        # a mapping-valued parameter whose default is null stays one key
        if isinstance(v, dict):
            out |= _leaves(v, f"{prefix}{k}.")
        else:
            out.add(prefix + k)
    return out


def test_the_typed_sections_are_exactly_the_defaults_keys():
    defaults = default_params()
    assert set(defaults) == set(params.SECTIONS)
    typed = {key for key, _, _ in params.walk()}
    assert typed == _leaves(defaults)


def test_every_field_has_its_unit_bounds_and_source_in_the_docstring():
    for key, f, owner in params.walk():
        m = f.metadata
        assert isinstance(m["unit"], str) and m["source"] and m["doc"], key
        line = next(x for x in owner.__doc__.splitlines() if x.startswith(f"- ``{f.name}``"))
        assert m["source"] in line and (m["unit"] or "not a quantity") in line, key
        admissible = m["bounds"].text if m["bounds"] else m["allowed"] or "any value"
        assert admissible in line, key


def test_the_defaults_load_typed_and_admit_their_bounds():
    p = typed_params(merge_params(None))
    assert p.stability.q == 70.0 and p.signals.emg.bandpass_hz == [30.0, 450.0]
    assert p.equilibrium.rhythm_prior.max_sigmas == 4.0
    assert p.model.sigma_max_by_group_pa.RA is None and p.uncertainty.sensitivity.sobol_n == \
        default_params()["uncertainty"]["sensitivity"]["sobol_n"]
    for key, bounds in params.bounds_by_key().items():
        value = default_params()
        for part in key.split("."):
            value = value[part]
        assert bounds(value), key


def test_typed_loading_is_strict():
    data = merge_params(None)
    data["stabilty"] = data.pop("stability")
    with pytest.raises(ConfigError, match="unknown key 'stabilty'; did you mean 'stability'"):
        typed_params(data)
    data = merge_params(None)
    data["signals"]["emg"]["envelope_cutof_hz"] = data["signals"]["emg"].pop(
        "envelope_cutoff_hz")
    with pytest.raises(ConfigError, match="did you mean 'signals.emg.envelope_cutoff_hz'"):
        typed_params(data)
    data = merge_params(None)
    del data["frames"]["warm_start"]
    with pytest.raises(ConfigError, match="missing key 'frames.warm_start'"):
        typed_params(data)


def test_the_config_enforces_the_typed_bounds():
    assert {k: v[1] for k, v in config._RULES.items()} == \
        {k: b.text for k, b in params.bounds_by_key().items()}
    with pytest.raises(ConfigError, match="'signals.quality.hum_flag_ratio' is 2.0, expected a "
                                          "fraction in 0..1"):
        merge_params({"signals": {"quality": {"hum_flag_ratio": 2}}})


def test_the_docs_parameter_table_is_generated_from_the_dataclasses():
    assert (ROOT / "docs" / "params.md").read_text() == params.markdown_table(), \
        "docs/params.md is stale: python -m pipeline.params > docs/params.md"
