"""The hinge's translational compliance (gyro.compliance): the anisoelastic g^2 drift and the
rectification of correlated axial and lateral vibration, through both tiers and the
datasheet, against closed forms derived apart from the code (docs/equations.md, "Hinge
compliance"; the numbers were also checked by a direct scipy integration of eq. 2).

The closed forms: under its load -m f the mass centre moves to (x_c - c_r m f_x, .,
z_c - c_z m f_z), so the lateral unbalance -m z_c becomes -m z_c + m^2 (c_z - c_r) f_Z. The
steady drift is [-m z_c + m^2 dc f_Z] f_perp / H_eff, H_eff = (B + C - A) omega: the
anisoelastic part is the z_c part times -m dc f_Z / z_c. A history's W carries the drift with
the sign the z_c drift has in it, so each check is made against that part of the same run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile, run_one

from oscbudget.config.profile import load_profile
from oscbudget.config.schema import Compliance, RunSpec
from oscbudget.engine.compliance import CHORD_RTOL, split_ramps
from oscbudget.errors import ProfileError
from oscbudget.sampling import SampleSet, saltelli_factors
from oscbudget.studies import datasheet
from oscbudget.studies.breakdown import contributors

DEG_H = 180.0 / math.pi * 3600.0
ZC = 0.3e-6


def _h(g):
    return (g.B + g.C - g.A) * g.spin_rate


def _reading(g, segments, model, vibration=(), duration=2.0, step=0.1):
    prof = profile(g, segments, start="steady", step=step, vibration=vibration)
    prof = dataclasses.replace(prof, run=RunSpec(samples=1, seed=0, model=model, output_step=step, design="random",
                                                 budget_samples=1000))
    out = run_one(prof)
    return out.histories.t, out.histories.w[0]


@pytest.mark.slow
@pytest.mark.parametrize("model", ["analytic", "ode"])
@pytest.mark.parametrize("preset, axial, radial, force", [
    ("OG3", 1.0e-6, 0.5e-6, (G0, 0.0, G0)),       # 0.80118 deg/h per g^2
    ("OG3", 1.0e-6, 0.5e-6, (2 * G0, 0.0, G0)),   # the 2 g case: 1.60235
    ("OG3", 0.5e-6, 1.0e-6, (G0, 0.0, G0)),       # c_z < c_r: the sign follows dc
    ("OG3", 0.1e-6, 0.05e-6, (0.0, 2 * G0, -G0)),  # about Y, f_Z negative
    ("OG1", 1.0e-6, 0.5e-6, (G0, 0.0, G0)),       # 0.1918 deg/h per g^2
])
def test_a_steady_force_reads_the_anisoelastic_drift(model, preset, axial, radial, force):
    # OG rate gyro with z_c = 0.3 um: the reading at the end of 2 s in steady state, less the
    # same run's without the compliance, is m^2 dc f_Z f_perp / H_eff, with the z_c part's
    # sign. Tolerance 1e-5 of the anisoelastic part (analytic: exact in a constant segment)
    # and 1e-4 (ODE: eq. 2 in full, whose parametric stiffness m z_c f_Z sin(theta) turns the
    # reading of a nearly tuned rate gyro by 2e-5)
    fx, fy, fz = force
    seg = [{"until": 2.0, "a_x": fx, "a_y": fy, "a_z": fz}]
    g0 = gyro_spec(preset, "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, compliance=Compliance(axial, radial))
    w0 = _reading(g0, seg, model)[1][-1]
    w1 = _reading(g1, seg, model)[1][-1]
    zc_part = -g0.mass * ZC * (fx - 1j * fy) / _h(g0)  # the closed form's z_c drift
    sign = np.sign((w0 / zc_part).real)  # the history's sign of a drift
    assert abs(w0 - sign * zc_part) < 1e-3 * abs(zc_part)  # the rigid rotor's own part, to its settling
    want = sign * g0.mass**2 * (axial - radial) * fz * (fx - 1j * fy) / _h(g0)
    tol = 1e-5 if model == "analytic" else 1e-4
    assert abs((w1 - w0) - want) < tol * abs(want), ((w1 - w0) * DEG_H, want * DEG_H)


def test_the_closed_forms_printed_numbers():
    # the derivation's numbers (derive36 section 2, from its own integration of eq. 2):
    # OG3 0.80118 deg/h/g^2 at dc = 0.5e-6 m/N, OG1 0.1918; the z_c drift 1.48091 deg/h/g
    for preset, want in (("OG3", 0.80118), ("OG1", 0.1918)):
        g = gyro_spec(preset, "rate")
        assert g.mass**2 * 0.5e-6 * G0**2 / _h(g) * DEG_H == pytest.approx(want, rel=3e-4)
    g = gyro_spec("OG3", "rate")
    assert g.mass * ZC * G0 / _h(g) * DEG_H == pytest.approx(1.48091, rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["analytic", "ode"])
def test_equal_compliances_read_exactly_the_z_c_drift(model):
    # c_z = c_r: the mass centre moves along f and r x f gains nothing: bit for bit the
    # rigid rotor's reading, 1.48091 deg/h for OG3 at 1 g (to 1e-4: the ODE's parametric
    # stiffness, see above)
    seg = [{"until": 2.0, "a_x": G0, "a_z": G0}]
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, compliance=Compliance(0.7e-6, 0.7e-6))
    w0, w1 = _reading(g0, seg, model)[1], _reading(g1, seg, model)[1]
    np.testing.assert_array_equal(w1, w0)
    assert abs(w0[-1]) * DEG_H == pytest.approx(1.48091, rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["analytic", "ode"])
def test_correlated_sines_rectify(model):
    # 5 g along z and 5 g along x at nu = omega / 3, OG3, dc = 0.5e-6, no unbalance: the mean
    # reading over whole periods is (m^2 dc / H)(a_z a_x / 2) cos(phi_z - phi_x) about X,
    # 10.0147 deg/h for cos = 1 (the derivation's integration: 10.01470), the reading of a
    # steady f_Z f_X of a_z a_x / 2 in sign and size. Tolerance 1e-5 of the cos = 1 value for
    # the analytic tier (the mean over six periods of nu of a sampled history: the
    # trapezoid's error on the 2 nu ripple is below it), 1e-4 for the ODE tier (eq. 2's own
    # parametric stiffness of the compliance, m^2 dc (f_perp^2 - f_Z^2) theta, which the
    # derivation's integration found at 1e-4 too)
    g = gyro_spec("OG3", "rate", x_c=0.0, spin_phase=0.0, compliance=Compliance(1.0e-6, 0.5e-6))
    nu = g.spin_rate / 3.0
    full = g.mass**2 * 0.5e-6 * (5 * G0) ** 2 / 2.0 / _h(g)
    assert full * DEG_H == pytest.approx(10.0147, rel=1e-5)
    a = 5 * G0 / math.sqrt(2.0)
    static = _reading(g, [{"until": 2.0, "a_x": a, "a_z": a}], model)[1][-1]
    assert abs(abs(static) - full) < 1e-5 * full
    for dphi in (0.0, math.pi / 3, math.pi / 2):
        vib = ({"axis": "z", "amplitude": 5 * G0, "frequency": nu, "phase": 0.0},
               {"axis": "x", "amplitude": 5 * G0, "frequency": nu, "phase": -dphi})
        t, w = _reading(g, [{"until": 3.0}], model, vibration=vib, duration=3.0, step=0.005)
        per = 2 * math.pi / nu
        sel = t >= t[-1] - 6 * per
        mean = np.trapezoid(w[sel], t[sel]) / (t[sel][-1] - t[sel][0])
        tol = 1e-5 if model == "analytic" else 1e-4
        assert abs(mean - static * math.cos(dphi)) < tol * full, (dphi, mean * DEG_H)


@pytest.mark.slow
def test_the_tiers_agree_on_ramps_and_lines():
    # ramps in f_Z and f_X together (the product quadratic within the piece: the analytic
    # tier's chord, cut by split_ramps), a lateral step, a sine along z and one along y near
    # the reading's band, with x_c and z_c: the analytic tier's history against the ODE
    # tier's, which integrates eq. 2 with m^2 dc f_x f_z point by point. Tolerance 2e-3 of
    # the peak reading (the tiers' judge's TIER_RTOL); the judge passes every metric but the
    # Schuler loop's (velocity and position, judged apart)
    g = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.4, compliance=Compliance(2.0e-6, 0.4e-6))
    segs = [{"until": 0.5, "a_z": G0}, {"until": 1.5, "a_z": -2 * G0, "a_x": 3 * G0, "ramp": 0.8},
            {"until": 2.5, "a_z": -2 * G0, "a_x": 3 * G0, "a_y": -G0}]
    vib = ({"axis": "z", "amplitude": 2 * G0, "frequency": 1.1 * g.spin_rate, "phase": 0.3},
           {"axis": "y", "amplitude": 1.5 * G0, "frequency": 0.2 * g.spin_rate, "phase": 1.0})
    _, wa = _reading(g, segs, "analytic", vibration=vib, step=0.01)
    _, wo = _reading(g, segs, "ode", vibration=vib, step=0.01)
    g_rigid = dataclasses.replace(g, compliance=Compliance(0.0, 0.0))
    _, wr = _reading(g_rigid, segs, "analytic", vibration=vib, step=0.01)
    peak = np.max(np.abs(wo))
    assert np.max(np.abs(wa - wr)) > 0.1 * peak  # the compliance is a large part of the reading
    assert np.max(np.abs(wa - wo)) < 2e-3 * peak, np.max(np.abs(wa - wo)) / peak


def test_the_chord_of_two_ramps_is_within_its_bound():
    # split_ramps: on every part, the product of the two linear forces leaves the chord
    # between its ends by at most CHORD_RTOL times twice the product's largest magnitude
    # (the module's bound), checked on a fine grid for ramps of both signs
    rng = np.random.default_rng(1)
    for _ in range(20):
        z0, z1, x0, x1, y1 = rng.normal(size=5) * G0
        L = rng.uniform(0.1, 3.0)
        tp = np.array([[0.0, L]])
        lev = np.array([[[z0, z1, x0, x1, 0.0, y1]]])
        tps, levs = split_ramps(tp, lev)
        assert tps.shape[1] > 2
        s = np.linspace(0.0, L, 20001)
        prod = (z0 + z1 * s) * ((x0 + x1 * s) - 1j * y1 * s)
        edges = tps[0]
        ends = (z0 + z1 * edges) * ((x0 + x1 * edges) - 1j * y1 * edges)
        chord = np.interp(s, edges, ends.real) + 1j * np.interp(s, edges, ends.imag)
        assert np.max(np.abs(prod - chord)) <= 2 * CHORD_RTOL * np.max(np.abs(prod)) * (1 + 1e-9)
        # each part starts at the force the ramp has there
        np.testing.assert_allclose(levs[0, :, 0], z0 + z1 * edges[:-1], rtol=1e-12, atol=1e-9)


def test_the_datasheet_states_the_g2_drift():
    # anisoelastic_drift = +m^2 (c_z - c_r) / H_eff per f_Z f_perp: OG3 0.80118 deg/h/g^2 at
    # dc = 0.5e-6 m/N, OG1 0.1918; zero for equal compliances; the correlated-vibration row
    # the same per a_z a_x cos(dphi) / 2 = 1 g^2 (closed forms, 1e-12)
    for preset, want in (("OG3", 0.80118), ("OG1", 0.1918)):
        for axial, radial, scale in ((1.0e-6, 0.5e-6, 1.0), (0.5e-6, 1.0e-6, -1.0), (0.6e-6, 0.6e-6, 0.0)):
            g = gyro_spec(preset, "rate", compliance=Compliance(axial, radial))
            prof = profile(g, [{"until": 1.0}])
            d = {c.key: c for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}), False)}
            closed = g.mass**2 * (axial - radial) / _h(g)
            for key in ("anisoelastic_drift", "rectification_correlated"):
                assert d[key].values[0] == pytest.approx(closed, rel=1e-12, abs=0.0)
                assert d[key].values[0] * d[key].scale == pytest.approx(scale * want, rel=3e-4, abs=1e-15)


PROFILE = """name: compliance
gyro:
  preset: OG3
  mode: rate
  compliance:
    axial: {axial}
    radial: {radial}
motion:
  duration: 10 s
  segments:
    - {{until: 10 s, a_x: 1 g, a_z: 1 g}}
run:
  samples: 8
"""


def test_a_dispersed_compliance_is_a_budget_row_and_a_sobol_factor(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(PROFILE.format(axial="{dist: normal, mean: 1 um/N, sd: 0.1 um/N}", radial="0.5e-6 m/N"))
    p = load_profile(path)
    assert "gyro.compliance.axial" in saltelli_factors(p)
    rows = {c.key: c.label for c in contributors(p)}
    assert rows["gyro.compliance.axial"] == "hinge compliance, axial (along the spin axis)"
    assert p.gyro.compliance.radial == pytest.approx(0.5e-6)


@pytest.mark.parametrize("axial, radial, key, words", [
    ("-1e-7 m/N", "0", "gyro.compliance.axial", ">= 0"),
    ("1e-7 m", "0", "gyro.compliance.axial", "m/N"),
    ("0", "3 N/m", "gyro.compliance.radial", "m/N"),
])
def test_the_reader_refuses_a_bad_compliance(tmp_path, axial, radial, key, words):
    path = tmp_path / "c.yaml"
    path.write_text(PROFILE.format(axial=axial, radial=radial))
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    probs = [pr for pr in err.value.problems if pr.path == key]
    assert probs, err.value.problems
    assert probs[0].line == (6 if key.endswith("axial") else 7)
    assert words in probs[0].message, probs[0].message


def test_the_reader_refuses_an_unknown_key_under_compliance(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(PROFILE.format(axial="0", radial="0").replace("    radial: 0\n", "    radial: 0\n    tangential: 0\n"))
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    probs = [pr for pr in err.value.problems if "tangential" in pr.path or "tangential" in pr.message]
    assert probs and probs[0].line == 8, err.value.problems
