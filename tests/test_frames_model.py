"""A lab's own scaled model (``model.osim_is_scaled``) and electrode subsets.

The scaled model file is written by the test: the packaged LFB file with every length times
s_L = H / H_ref, masses times M / M_ref, inertias times (M / M_ref) s_L^2 and strengths times
(M / M_ref) / s_L, i.e. what the ratio scaling of docs/model.md section 4 does to the file. Read
as the subject's own file it must give the subject's analysis of the packaged file exactly
(to rounding), and read as a reference file it is scaled a second time (the bug the option
removes). Electrode subsets: proxies against the same trial with the proxied column written
out; missing electrodes recruited without EMG against their documented price.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pipeline.analysis import analyze_task, subject_model
from pipeline.anatomy.data import LFB_OSIM
from pipeline.anatomy.subject import Subject
from pipeline.config import ConfigError, merge_params
from pipeline.frames import analyze_frames
from pipeline.vocabulary import ELECTRODES

from .test_frames_dynamic import _table

REF_H, REF_M = 1.730, 75.1  # the reference subject (trunk_model.yaml), typed by hand
SUBJECT = Subject(sex="F", age_yr=30.0, height_m=1.90, mass_kg=88.0)
LENGTH_TAGS = ("location", "translation", "mass_center", "radius", "length", "dimensions",
               "optimal_fiber_length", "tendon_slack_length")


def _scaled_osim(path, *, s_l: float, s_m: float):
    tree = ET.parse(LFB_OSIM)
    for elem in tree.iter():
        if elem.text is None or not elem.text.strip():
            continue
        factor = None
        if elem.tag in LENGTH_TAGS:
            factor = s_l
        elif elem.tag == "mass":
            factor = s_m
        elif elem.tag == "inertia":
            factor = s_m * s_l**2
        elif elem.tag == "max_isometric_force":
            factor = s_m / s_l
        if factor is not None:
            values = [float(v) * factor for v in elem.text.split()]
            elem.text = " ".join(repr(v) for v in values)
    tree.write(path)
    return path


@pytest.fixture(scope="module")
def scaled_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("lab") / "lab_subject_scaled.osim"
    return _scaled_osim(path, s_l=SUBJECT.height_m / REF_H, s_m=SUBJECT.mass_kg / REF_M)


def test_a_scaled_file_used_as_the_subjects_own_gives_the_scaled_analysis(scaled_file,
                                                                         nemg_example):
    packaged = merge_params(None)
    own = merge_params({"model": {"osim_path": str(scaled_file), "osim_is_scaled": True}})
    m_ref, _ = subject_model(SUBJECT, packaged)
    m_own, _ = subject_model(SUBJECT, own)
    np.testing.assert_allclose(m_own.max_active_force_n, m_ref.max_active_force_n, rtol=1e-12)
    np.testing.assert_allclose(m_own.mass_kg, m_ref.mass_kg, rtol=1e-12)
    np.testing.assert_allclose(m_own.mass_local_m, m_ref.mass_local_m, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(m_own.mass_inertia_kg_m2, m_ref.mass_inertia_kg_m2, rtol=1e-9)
    np.testing.assert_allclose(m_own.anatomy.joint_in_parent_m, m_ref.anatomy.joint_in_parent_m,
                               rtol=1e-9, atol=1e-15)
    assert m_own.passive.disc_area_m2 == pytest.approx(m_ref.passive.disc_area_m2, rel=1e-12)
    kwargs = dict(subject=SUBJECT, hand_lever_m=0.45, hand_height_m=-0.1, load_kg=10.0,
                  t11_flexion_deg=35.0, s1_flexion_deg=12.0, recruitment="emg-assisted",
                  nemg=nemg_example, stability=False)
    a_ref = analyze_task(params=packaged, **kwargs).equilibrium
    a_own = analyze_task(params=own, **kwargs).equilibrium
    np.testing.assert_allclose(a_own.compression_n, a_ref.compression_n, rtol=1e-6)
    np.testing.assert_allclose(a_own.external_moment_nm, a_ref.external_moment_nm, rtol=1e-6)


def test_without_the_flag_the_file_is_scaled_a_second_time(scaled_file):
    twice = merge_params({"model": {"osim_path": str(scaled_file)}})
    m_twice, _ = subject_model(SUBJECT, twice)
    m_ref, _ = subject_model(SUBJECT, merge_params(None))
    s_l = SUBJECT.height_m / REF_H
    s_m = SUBJECT.mass_kg / REF_M
    np.testing.assert_allclose(m_twice.anatomy.joint_in_parent_m,
                               s_l * m_ref.anatomy.joint_in_parent_m, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(m_twice.mass_kg, s_m * m_ref.mass_kg, rtol=1e-12)
    np.testing.assert_allclose(m_twice.max_active_force_n,
                               s_m / s_l * m_ref.max_active_force_n, rtol=1e-12)


def test_the_scaled_files_masses_follow_osim_subject_mass_kg(scaled_file):
    """A file scaled to 88 kg used for the same person weighed at 80 kg on the day: the masses
    are the file's times 80 / 88 (the subject's mass over model.osim_subject_mass_kg)."""
    own = merge_params({"model": {"osim_path": str(scaled_file), "osim_is_scaled": True,
                                  "osim_subject_mass_kg": 88.0}})
    lighter = Subject(sex="F", age_yr=30.0, height_m=1.90, mass_kg=80.0)
    m, _ = subject_model(lighter, own)
    m_file, _ = subject_model(SUBJECT, merge_params(None))
    np.testing.assert_allclose(m.mass_kg, m_file.mass_kg * 80.0 / 88.0, rtol=1e-12)
    with pytest.raises(ConfigError, match="osim_is_scaled' must be true or false"):
        merge_params({"model": {"osim_is_scaled": "yes"}})


def _trial_columns(nemg: dict[str, float], n: int = 4) -> dict:
    cols = {"time_s": np.arange(n) * 0.05, "t11_deg": np.linspace(30.0, 33.0, n),
            "s1_deg": np.linspace(10.0, 11.0, n), "hand_lever_m": np.full(n, 0.42),
            "hand_height_m": np.full(n, -0.15), "load_n": np.full(n, 80.0)}
    for e, v in nemg.items():
        cols[f"nemg_{e}"] = np.full(n, v)
    return cols


FOUR = {"longissimus_l1": 0.18, "iliocostalis": 0.15, "external_oblique": 0.04,
        "rectus_abdominis": 0.03}


def test_a_declared_proxy_is_the_proxied_column_written_out(ref_subject):
    proxied = merge_params({"frames": {"electrode_proxies": {"multifidus": "longissimus_l1"}}})
    trial = analyze_frames(subject=ref_subject, frames=_table(_trial_columns(FOUR)),
                           params=proxied)
    written = analyze_frames(subject=ref_subject, params=merge_params(None), frames=_table(
        _trial_columns({**FOUR, "multifidus": FOUR["longissimus_l1"]})))
    assert trial.proxied == {"multifidus": "longissimus_l1"}
    assert trial.optimised == written.optimised == ("longissimus_t11", "internal_oblique")
    for a, b in zip(trial.results, written.results, strict=True):
        np.testing.assert_array_equal(a.equilibrium.force_n, b.equilibrium.force_n)
    with pytest.raises(ConfigError, match="'lumbar' is not an electrode"):
        merge_params({"frames": {"electrode_proxies": {"multifidus": "lumbar"}}})


def test_missing_electrodes_are_recruited_without_emg(ref_subject):
    """Four electrodes: the other three's fascicles carry force chosen by the optimisation
    alone (gain NaN, activation reported), every frame balances; their documented price, the
    squared stress on cubed_stress_scale_pa, makes them carry more when the scale is larger
    (cheaper)."""
    frames = _table(_trial_columns(FOUR))
    trial = analyze_frames(subject=ref_subject, frames=frames, params=merge_params(None))
    cols = trial.columns()
    assert all(cols["solved"])
    assert max(cols["max_residual_nm"]) < 1e-3
    assert sorted(trial.optimised) == ["internal_oblique", "longissimus_t11", "multifidus"]
    electrodes = np.asarray(trial.model.anatomy.muscles.electrodes)
    eq = trial.results[0].equilibrium
    free = np.isin(electrodes, trial.optimised)
    assert np.all(np.isnan(eq.gain[free])) and not np.any(np.isnan(eq.gain[~free]))
    assert np.all(eq.emg_force_n[free] == 0.0)
    assert eq.force_n[free].sum() > 10.0  # the optimisation uses them
    assert np.all(eq.force_n[free] <= trial.model.max_active_force_n[free] * (1 + 1e-9))
    for e in trial.optimised:
        sel = electrodes == e
        assert cols[f"activation_{e}"][0] == pytest.approx(
            eq.force_n[sel].sum() / trial.model.max_active_force_n[sel].sum(), rel=1e-12)
    cheaper = merge_params({"equilibrium": {"cubed_stress_scale_pa": 1.2e6}})
    eq2 = analyze_frames(subject=ref_subject, frames=frames, params=cheaper).results[0] \
        .equilibrium
    assert eq2.force_n[free].sum() > eq.force_n[free].sum()


def test_no_missing_electrode_leaves_the_emg_assisted_qp_as_it_was(ref_subject):
    """All seven electrodes: nothing to recruit without EMG, the result is the plain
    EMG-assisted one (the same QP)."""
    seven = {e: 0.1 for e in ELECTRODES}
    trial = analyze_frames(subject=ref_subject, frames=_table(_trial_columns(seven, n=1)),
                           params=merge_params(None))
    ref = analyze_task(subject=ref_subject, hand_lever_m=0.42, hand_height_m=-0.15,
                       load_kg=80.0 / trial.model.gravity_m_s2, t11_flexion_deg=30.0,
                       s1_flexion_deg=10.0, recruitment="emg-assisted", nemg=seven,
                       stability=False).equilibrium
    assert trial.optimised == ()
    np.testing.assert_allclose(trial.results[0].equilibrium.force_n, ref.force_n, rtol=1e-12,
                               atol=1e-9)
