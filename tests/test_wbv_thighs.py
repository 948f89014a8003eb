"""The thighs on the seat (pipeline/wbv/thighs.py, seated_model.yaml ``thighs``): their
supported mass by hand from the sourced fractions, the apparent mass of a rigid mass beside the
buttocks oscillator in closed form, and that they load nothing else.

Closed form (derived here, not taken from the code). Seat displacement z(t) = Z e^{iwt},
acceleration a_s = -w^2 z. The thighs move with the seat: the seat pushes them with
m_t (g + a_s), i.e. m_t per unit seat acceleration at every frequency. The body on the buttocks
(mass m, spring k, damper c, the spine made rigid): m y'' = -k (y - z) - c (y' - z'), so
Y / Z = (k + i w c) / (k - w^2 m + i w c), and the force under the buttocks, m (g + y''), is per
unit seat acceleration m Y / Z. Together

    AM(w) = m_t + m (k + i w c) / (k - w^2 m + i w c),     AM(0) = m_t + m,

and the normalised apparent mass |AM(w)| / (m_t + m). Where the body's part lags (near and above
its resonance) the real m_t adds to its in-phase part only, so the peak falls more than by the
ratio of the masses.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.cli.wbv import main as wbv_main
from pipeline.wbv.build import build_seated_model
from pipeline.wbv.errors import SeatedError
from pipeline.wbv.excitation import band_limited_white_noise
from pipeline.wbv.linear import linear_response, natural_frequencies
from pipeline.wbv.seated import seated_model_data
from pipeline.wbv.simulate import frequency_response, simulate
from pipeline.wbv.spectra import apparent_mass
from pipeline.wbv.thighs import ThighError, supported_thigh_mass_kg

# seed 000 Table 2: tangent stiffness of the 2-20 mm segment (the static deflection, ~8 mm, is
# on it), and its buttocks damping
K_BUTTOCKS = (1232.5 - 62.5) / 0.018
C_BUTTOCKS = 1200.0
REF_MASS_KG = 75.1  # the reference subject (trunk_model.yaml)


def test_supported_thigh_mass_by_hand():
    data = seated_model_data()["thighs"]
    assert data["mode"] == "rigid"  # the default, with its sources in seated_model.yaml
    # de Leva 1996 (male): thigh 14.16 %, shank 4.33 %, foot 1.37 %; feet 19 % (Collins 2001):
    # the knees pass 19 - 2 (4.33 + 1.37) = 7.60 % of body weight to the feet, so the seat
    # carries 2 x 14.16 - 7.60 = 20.72 % of it through the thighs
    male = supported_thigh_mass_kg(body_mass_kg=REF_MASS_KG, sex="M", mode="rigid", data=data)
    assert male == pytest.approx(0.2072 * REF_MASS_KG, rel=1e-12)
    # female (de Leva: 14.78, 4.81, 1.29): 29.56 - (19 - 12.20) = 22.76 %
    female = supported_thigh_mass_kg(body_mass_kg=60.0, sex="F", mode="rigid", data=data)
    assert female == pytest.approx(0.2276 * 60.0, rel=1e-12)
    assert supported_thigh_mass_kg(body_mass_kg=REF_MASS_KG, sex="M", mode="none",
                                   data=data) == 0.0
    # the share is clipped to the two thighs: no more than all of them, never negative
    heavy_feet = {**data, "feet_pct_body_weight": 60.0}
    light_feet = {**data, "feet_pct_body_weight": 0.0}
    assert supported_thigh_mass_kg(body_mass_kg=100.0, sex="M", mode="rigid",
                                   data=heavy_feet) == 0.0
    assert supported_thigh_mass_kg(body_mass_kg=100.0, sex="M", mode="rigid",
                                   data=light_feet) == pytest.approx(28.32, rel=1e-12)
    with pytest.raises(ThighError, match="thighs"):
        supported_thigh_mass_kg(body_mass_kg=REF_MASS_KG, sex="M", mode="soft", data=data)
    with pytest.raises(SeatedError, match="thighs"):
        build_seated_model(muscles="passive", thighs="soft")


def test_thighs_enter_the_apparent_mass_as_a_rigid_mass():
    """Spine made rigid (discs 1e5 x stiffer): the model's apparent mass against the closed form
    of the module docstring; 1e-3 as in test_wbv_model's buttocks-oscillator test (the discs'
    series compliance is 1e-4 of the buttocks')."""
    sm = build_seated_model(muscles="passive", disc_stiffness_factor=1e5)
    m, m_t = sm.seated_mass_kg, sm.thigh_mass_kg
    assert m_t == pytest.approx(0.2072 * REF_MASS_KG, rel=1e-12)
    assert sm.static_seat_mass_kg == pytest.approx(m + m_t, rel=1e-15)
    f = np.linspace(0.0, 15.0, 1501)
    lin = linear_response(sm, f)
    w = 2.0 * np.pi * f
    k, c = K_BUTTOCKS, C_BUTTOCKS
    by_hand = m_t + m * (k + 1j * w * c) / (k - w**2 * m + 1j * w * c)
    np.testing.assert_allclose(np.abs(lin.apparent_mass_kg), np.abs(by_hand), rtol=1e-3)
    np.testing.assert_allclose(np.angle(lin.apparent_mass_kg), np.angle(by_hand), atol=1e-3)
    # normalised by the static seat mass, the thighs included
    assert lin.apparent_mass_normalised[0] == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(lin.apparent_mass_normalised, np.abs(by_hand) / (m + m_t),
                               rtol=1e-3)
    # the peak falls below the body's own normalised peak, and below what diluting it by the
    # masses' ratio alone would give (the body's part lags at its peak)
    body = np.abs(m * (k + 1j * w * c) / (k - w**2 * m + 1j * w * c)) / m
    peak = np.max(lin.apparent_mass_normalised)
    assert peak < (m * np.max(body) + m_t) / (m + m_t) < np.max(body)


@pytest.mark.parametrize("muscles", ["passive", "active"])
def test_thighs_load_nothing_but_the_seat(muscles):
    """Rigid thighs against none: the same trunk (masses on the buttocks, static disc forces,
    buttocks deflection, modes, transmissibility) and an apparent mass larger by exactly m_t."""
    rigid = build_seated_model(muscles=muscles, thighs="rigid")
    none = build_seated_model(muscles=muscles, thighs="none")
    assert none.thigh_mass_kg == 0.0 and rigid.thigh_mass_kg > 0.0
    assert rigid.seated_mass_kg == none.seated_mass_kg
    assert rigid.buttocks_w0_m == none.buttocks_w0_m
    zero = np.zeros(rigid.n_dof)
    for a, b in zip(rigid.disc_forces(zero), none.disc_forces(zero), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(rigid.static_force_n, none.static_force_n)
    np.testing.assert_array_equal(natural_frequencies(rigid).frequencies_hz,
                                  natural_frequencies(none).frequencies_hz)
    f = np.linspace(0.0, 15.0, 151)
    lr, ln = linear_response(rigid, f), linear_response(none, f)
    np.testing.assert_array_equal(lr.transmissibility, ln.transmissibility)
    # round-off of one addition on ~60 kg
    np.testing.assert_allclose(lr.apparent_mass_kg - ln.apparent_mass_kg, rigid.thigh_mass_kg,
                               atol=1e-12)


def test_simulated_seat_force_carries_the_thighs():
    """The simulated H1 apparent mass is that of the force under the buttocks plus m_t: H1 is
    linear in its output and the constant m_t g is removed with the segments' mean."""
    sm = build_seated_model(muscles="passive")
    exc = band_limited_white_noise(duration_s=6.0, rate_hz=500.0, seed=4)
    run = simulate(sm, exc, duration_s=6.0, stability_every_s=0.0)
    resp = frequency_response(run, segment_s=2.0)
    keep = run.time_s >= run.time_s[0] + 1.0
    base = apparent_mass(accel_ms2=run.seat_accel_ms2[keep], force_n=run.base_reaction_n[keep],
                         rate_hz=run.rate_hz, segment_s=2.0, overlap=resp.overlap)
    sel = (resp.apms.freq_hz >= 0.5) & (resp.apms.freq_hz <= 15.0)
    np.testing.assert_allclose(resp.apms.h1[sel], base.h1[sel] + sm.thigh_mass_kg, rtol=1e-9)
    # normalised by the 0.5 Hz modulus, close to the static seat mass (one-mass rise
    # 1 / (1 - (0.5 / 5.6)^2) < 1 %, plus the estimate's scatter over 5 s)
    assert resp.apms.ref_modulus == pytest.approx(sm.static_seat_mass_kg, rel=0.03)


def test_wbv_command_thighs_option(capsys):
    args = ["wbv", "--excitation", "sine", "--freq-hz", "5", "--duration-s", "2", "--muscles",
            "passive", "--json"]
    assert wbv_main(args) == 0
    rigid = json.loads(capsys.readouterr().out)
    assert wbv_main(args + ["--thighs", "none"]) == 0
    none = json.loads(capsys.readouterr().out)
    assert rigid["thighs"] == "rigid" and none["thighs"] == "none"
    assert none["static_seat_mass_kg"] == none["seated_mass_kg"]
    assert rigid["static_seat_mass_kg"] == pytest.approx(
        rigid["seated_mass_kg"] + rigid["thigh_mass_kg"], rel=1e-12)
    # a sine's apparent mass at its frequency: the thighs add m_t to the complex value, so the
    # moduli differ by at most m_t (triangle inequality) and the spine's loads not at all
    diff = rigid["apms_at_excitation_kg"] - none["apms_at_excitation_kg"]
    assert 0.0 < diff <= rigid["thigh_mass_kg"] * (1 + 1e-9)
    assert rigid["l5s1_compression_max_n"] == none["l5s1_compression_max_n"]
    assert math.isclose(rigid["stht_at_excitation"], none["stht_at_excitation"], rel_tol=1e-12)
