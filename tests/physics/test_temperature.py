"""The instrument's temperature (motion.temperature, gyro.temperature_coefficients) through
both tiers and the datasheet, against closed forms derived apart from the code
(docs/equations.md, "Temperature"; the numbers were also checked by a direct scipy
integration of eq. 2, derive36 section 3).

The closed forms: c -> c (1 + k_d dT), k -> k (1 + k_s dT), z_c -> z_c + k_z dT, the
calibration kept at dT = 0. A rate gyro reads through G_r = K omega / D(omega),
D = p^2 - omega^2 + 2 i zeta p omega, so a steady g-drift read at dT is the drift at
calibration times D(0) / D(T) exactly (quasi-static). To first order the scale factor's TC is
-[k_d (zeta p)^2 + Delta dDelta/dT] / ((zeta p)^2 + Delta^2), Delta = p_d - omega,
dDelta/dT = k k_s / (2 B p): -k_d for a tuned rotor only, -k_d / (1 + (Delta / zeta p)^2) in
general.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import G0, bessel_modes, constants, gyro_spec, profile, run_one

from oscbudget.config.profile import load_profile
from oscbudget.config.schema import RunSpec, ServoSpec, TemperatureCoefficients, TemperatureSegment
from oscbudget.engine.temperature import DT_PIECE, split_temperature
from oscbudget.errors import ProfileError
from oscbudget.sampling import SampleSet
from oscbudget.studies import datasheet

DEG_H = 180.0 / math.pi * 3600.0
ZC = 0.3e-6
KD, KS = 0.0024, -2.5e-4


def _reading(g, model, temp, duration=30.0, step=0.5):
    prof = profile(g, [{"until": duration, "a_x": G0}], start="steady", step=step)
    prof = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, temperature=temp),
                               run=RunSpec(samples=1, seed=0, model=model, output_step=step, design="random",
                                           budget_samples=1000))
    out = run_one(prof)
    return out.histories.t, out.histories.w[0]


def _ratio_closed(g, kd, ks, dT):
    """D(0) / D(T): the rate gyro's reading at dT over its reading at calibration."""
    c = constants(g)
    zp = c.zeta * c.p
    d0 = c.p**2 - g.spin_rate**2 + 2j * zp * g.spin_rate
    d1 = c.p**2 + g.stiffness * ks * dT / g.B - g.spin_rate**2 + 2j * zp * (1 + kd * dT) * g.spin_rate
    return d0 / d1


def _first_order_sf(g, kd, ks):
    """The scale factor's TC, first order, in the derivation's form (Delta = p_d - omega)."""
    c = constants(g)
    zp = c.zeta * c.p
    delta = c.p * math.sqrt(1 - c.zeta**2) - g.spin_rate
    dd = g.stiffness * ks / (2 * g.B * c.p)
    return -(kd * zp**2 + delta * dd) / (zp**2 + delta**2)


def test_the_closed_forms_printed_numbers():
    # derive36 section 3: OG3 -2395 ppm/K (damping), -2.274 deg/K (stiffness, 1 K step), OG1
    # -1.0 ppm/K; the tuned limit -k_d; OG3's detuning -0.01141 rad/s/K
    og3, og1 = gyro_spec("OG3", "rate"), gyro_spec("OG1", "rate")
    assert _first_order_sf(og3, KD, 0.0) * 1e6 == pytest.approx(-2395, abs=1)
    assert _first_order_sf(og1, KD, 0.0) * 1e6 == pytest.approx(-1.0, abs=0.1)
    c = constants(og3)
    assert og3.stiffness * KS / (2 * og3.B * c.p) == pytest.approx(-0.01141, rel=1e-3)
    assert math.degrees(np.angle(_ratio_closed(og3, 0.0, KS, 1.0))) == pytest.approx(-2.2741, abs=1e-4)
    tuned = gyro_spec("OG3", "rate", tuned=True)
    assert _first_order_sf(tuned, KD, 0.0) == pytest.approx(-KD, rel=1e-3)  # p = omega: p_d - omega = O(zeta^2)


@pytest.mark.parametrize("preset, mode, tuned", [("OG3", "rate", False), ("OG1", "rate", False),
                                                 ("OG3", "rate", True), ("OG3", "displacement", False)])
def test_datasheet_rows_follow_the_closed_forms(preset, mode, tuned):
    # first order, to 1e-3 of each: the rate SF TC in the derivation's form (general, and the
    # tuned limit -k_d), the output rotation's d arg G_r / dT = zeta p dDelta/dT / ((zeta p)^2
    # + Delta^2), displacement -k k_s / (2 B p^2) (+51.6 ppm/K OG3), bias -m k_z / H
    g = gyro_spec(preset, mode, tuned=tuned, z_c=ZC,
                  temperature_coefficients=TemperatureCoefficients(damping=KD, stiffness=KS, z_c=10e-9))
    rows = {r.key: float(r.values[0]) for r in datasheet.coefficients(
        profile(g, [{"until": 1.0}]), SampleSet(index=np.arange(1), values={}), rate_table=False)}
    c = constants(g)
    H = (g.B + g.C - g.A) * g.spin_rate
    assert rows["temperature_g_drift"] * G0 * DEG_H == pytest.approx(-g.mass * 10e-9 / H * G0 * DEG_H, rel=1e-12)
    if preset == "OG3":
        assert rows["temperature_g_drift"] * G0 * DEG_H == pytest.approx(-0.04936, abs=1e-5)
    if mode == "rate":
        # the exact D's first order, by a difference of the exact ratio at 1e-5 K (to 1e-4 of
        # it); the derivation's (zeta p - i Delta) form to 5 % (its O(Delta / omega, zeta^2))
        r = _ratio_closed(g, KD, KS, 1e-5)
        assert rows["temperature_scale_factor"] == pytest.approx((abs(r) - 1) / 1e-5, rel=1e-4)
        assert rows["temperature_output_rotation"] == pytest.approx(np.angle(r) / 1e-5, rel=1e-4, abs=1e-9)
        assert rows["temperature_scale_factor"] == pytest.approx(_first_order_sf(g, KD, KS), rel=5e-2)
        if tuned:
            assert rows["temperature_scale_factor"] == pytest.approx(-KD, rel=1e-3)  # the tuned limit
    else:
        want = -g.stiffness * KS / (2 * g.B * c.p**2)
        assert rows["temperature_scale_factor"] == pytest.approx(want, rel=1e-3)
        assert want * 1e6 == pytest.approx(51.6, abs=0.1)


def test_the_open_loop_g_drift_turn():
    # derive36: OG3, z_c 0.3 um, k_s -2.5e-4/K: -0.05871 deg/h/g per K across the force
    g = gyro_spec("OG3", "rate", z_c=ZC, temperature_coefficients=TemperatureCoefficients(stiffness=KS))
    rows = {r.key: float(r.values[0]) for r in datasheet.coefficients(
        profile(g, [{"until": 1.0}]), SampleSet(index=np.arange(1), values={}), rate_table=False)}
    assert rows["temperature_g_drift_turn_cross"] * G0 * DEG_H == pytest.approx(-0.0587, abs=2e-4)


@pytest.mark.slow
@pytest.mark.parametrize("model, tol", [("analytic", 1e-9), ("ode", 1e-6)])
@pytest.mark.parametrize("kd, ks", [(KD, 0.0), (0.0, KS), (KD, KS)])
def test_a_constant_temperature_reads_the_drift_through_g_r(model, tol, kd, ks):
    # OG3 rate, z_c 0.3 um, 1 g along X, dT = 1 K from t = 0 (steady start at it): the
    # reading over the calibration's is D(0) / D(T) exactly. Tolerance of the ratio: 1e-9
    # (analytic: exact in a constant piece) and 1e-6 (ODE: eq. 2 in full, its parametric
    # terms and integration error; 2e-8 seen)
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, temperature_coefficients=TemperatureCoefficients(damping=kd, stiffness=ks))
    w0 = _reading(g0, model, None)[1][-1]
    w1 = _reading(g1, model, (TemperatureSegment(30.0, 1.0),))[1][-1]
    assert abs(w1 / w0 - _ratio_closed(g0, kd, ks, 1.0)) < tol


@pytest.mark.slow
@pytest.mark.parametrize("model", ["analytic", "ode"])
def test_the_offset_coefficient_moves_the_drift(model):
    # k_z 10 nm/K at dT = 2 K: z_c 0.3 um -> 0.32 um, the drift by 20/300 (to 1e-6 analytic,
    # 1e-4 ODE: the parametric stiffness m z_c f_Z sin(theta) of the full eq. 2)
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, temperature_coefficients=TemperatureCoefficients(z_c=10e-9))
    w0 = _reading(g0, model, None, duration=10.0)[1][-1]
    w1 = _reading(g1, model, (TemperatureSegment(10.0, 2.0),), duration=10.0)[1][-1]
    assert abs(w1 / w0 - (ZC + 20e-9) / ZC) < (1e-6 if model == "analytic" else 1e-4)


@pytest.mark.slow
def test_a_ramp_through_both_tiers():
    # a 2 K ramp over 20 s, held to 60 s: the analytic tier holds each piece at its
    # midpoint's temperature (at most DT_PIECE = 0.01 K a piece), the ODE tier integrates the
    # ramp itself. They agree along the ramp to the quasi-static bound |d ln G_r / dT|
    # DT_PIECE / 2 of the reading (OG3: |dD/dT / D| = 0.040 /K, mostly the output axis's
    # turn, so 2.0e-4; the first piece's steady start, at 0.005 K, meets it) plus the ODE's
    # 1e-6; after the ramp both settle on D(0) / D(2 K) (to 1e-6 and 2e-6: the ramp's lag,
    # 0.1 K/s over 1 / (zeta p) = 4 s at 0.04 /K, has decayed for 40 s, e^-10 of it)
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, temperature_coefficients=TemperatureCoefficients(damping=KD, stiffness=KS))
    temp = (TemperatureSegment(60.0, 2.0, ramp=20.0),)
    c = constants(g0)
    zp = c.zeta * c.p
    D = c.p**2 - g0.spin_rate**2 + 2j * zp * g0.spin_rate
    dD = g0.stiffness * KS / g0.B + 2j * g0.spin_rate * zp * KD
    bound = abs(dD / D) * DT_PIECE / 2
    assert bound == pytest.approx(2.0e-4, rel=0.02)
    w0 = _reading(g0, "analytic", None, duration=60.0)[1][-1]
    _, wa = _reading(g1, "analytic", temp, duration=60.0)
    _, wo = _reading(g1, "ode", temp, duration=60.0)
    assert np.max(np.abs(wa - wo)) < (1.01 * bound + 1e-6) * abs(w0)
    assert abs(wa[-1] / w0 - _ratio_closed(g0, KD, KS, 2.0)) < 1e-6
    assert abs(wo[-1] / w0 - _ratio_closed(g0, KD, KS, 2.0)) < 2e-6


def test_split_temperature_bounds_each_piece():
    tp = np.array([[0.0, 10.0, 30.0]])
    lev = np.zeros((1, 2, 8))
    lev[0, 0, 1] = 0.5  # an a_z ramp, kept exact
    lev[0, 1, 6], lev[0, 1, 7] = 0.0, 0.1  # 2 K over 20 s
    t2, l2 = split_temperature(tp, lev)
    assert t2.shape[1] - 1 == 1 + int(round(2.0 / DT_PIECE))
    L = np.diff(t2[0])
    assert np.all(L[1:] * 0.1 <= DT_PIECE * (1 + 1e-9))
    mids = t2[0, 1:-1] + 0.5 * L[1:] - 10.0
    np.testing.assert_allclose(l2[0, 1:, 6], 0.1 * mids, rtol=1e-12)
    np.testing.assert_allclose(l2[0, 0, 0] + l2[0, 0, 1] * 10.0, 5.0)


_BASE = """
name: t
gyro: {preset: OG3, mode: rate, z_c: 0.3 um%s}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_x: 1 g}]
%s
run: {samples: 4, output_step: 0.5 s}
ins: {platform_loop: open}
"""


def _load(tmp_path, gyro_extra="", motion_extra=""):
    p = tmp_path / "p.yaml"
    p.write_text(_BASE % (gyro_extra, motion_extra))
    return load_profile(p)


@pytest.mark.parametrize("text, key", [
    ("  temperature: [{until: 10 s, dT: 5 degC}]", "motion.temperature[0].dT"),
    ("  temperature: [{until: 10 s, dT: 5 m}]", "motion.temperature[0].dT"),
    ("  temperature: [{until: 5 s, dT: 1 K}, {until: 4 s, dT: 2 K}]", "motion.temperature[1].until"),
    ("  temperature: [{until: 5 s, dT: 1 K, ramp: 6 s}]", "motion.temperature[0].ramp"),
])
def test_the_reader_refuses_with_key_and_line(tmp_path, text, key):
    with pytest.raises(ProfileError) as e:
        _load(tmp_path, motion_extra=text)
    assert key in str(e.value)
    assert any(p.line is not None for p in e.value.problems)


def test_the_reader_refuses_a_coefficient_in_the_wrong_unit(tmp_path):
    with pytest.raises(ProfileError) as e:
        _load(tmp_path, gyro_extra=", temperature_coefficients: {z_c: 10 nm}")
    assert "gyro.temperature_coefficients.z_c" in str(e.value)


def test_the_reader_takes_the_documented_units(tmp_path):
    prof = _load(tmp_path, ", temperature_coefficients: {damping: 0.24 %/K, stiffness: -2.5e-4 /K, z_c: 10 nm/K}",
                 "  temperature: [{until: 10 s, dT: 500 mK, ramp: 2 s}]")
    tc = prof.gyro.temperature_coefficients
    assert (tc.damping, tc.stiffness, tc.z_c) == pytest.approx((0.0024, -2.5e-4, 1e-8))
    assert prof.motion.temperature == (TemperatureSegment(10.0, 0.5, 2.0),)


def test_a_dispersed_coefficient_is_a_factor(tmp_path):
    prof = _load(tmp_path, ", temperature_coefficients: {z_c: {dist: normal, mean: 10 nm/K, sd: 2 nm/K}}",
                 "  temperature: [{until: 10 s, dT: 5 K}]")
    names = [d.path for d in prof.dispersed()]
    assert "gyro.temperature_coefficients.z_c" in names


def test_a_dispersed_coefficient_is_a_budget_row_and_each_sample_reads_its_own(tmp_path):
    # k_z normal(10, 2) nm/K at dT = 2 K, OG3 rate open loop, 1 g along X, analytic tier:
    # each sample's drift is -m (z_c + k_z dT) f / H_eff (W's sign that of the z_c drift), to
    # 1e-6 of it (the steady reading at the end of 10 s: exact in a constant piece)
    from oscbudget.montecarlo.run import simulate
    from oscbudget.sampling import draw, saltelli_factors
    from oscbudget.studies.breakdown import contributors

    prof = _load(tmp_path, ", spin_phase: 0, temperature_coefficients: {z_c: {dist: normal, mean: 10 nm/K, "
                 "sd: 2 nm/K}}", "  temperature: [{until: 10 s, dT: 2 K}]")
    assert "gyro.temperature_coefficients.z_c" in saltelli_factors(prof)
    rows = {c.key: c.label for c in contributors(prof)}
    assert rows["gyro.temperature_coefficients.z_c"] == "z_c temperature coefficient"
    s = draw(prof, 0, 4)
    kz = s.get(prof.gyro.temperature_coefficients.z_c)
    assert np.ptp(kz) > 0
    w = simulate(prof, s, histories=True, navigate=False).histories.w[:, -1]
    g = prof.gyro
    H = (g.B + g.C - g.A) * g.spin_rate
    want = -g.mass * (ZC + kz * 2.0) * G0 / H
    sign = np.sign((w / want).real)
    np.testing.assert_allclose(w, sign * want, rtol=1e-6)


def test_absent_keys_leave_the_mission_as_it_was():
    # no motion.temperature: six columns, the pieces of the force alone (so every kernel takes
    # the path it took before; tests/pipeline/test_stored_numbers.py checks the numbers)
    from oscbudget.sampling.mission import mission_arrays

    g = gyro_spec("OG3", "rate", temperature_coefficients=TemperatureCoefficients(damping=KD))
    prof = profile(g, [{"until": 5.0, "a_x": G0}, {"until": 10.0, "a_z": G0, "ramp": 1.0}])
    m = mission_arrays(prof.motion, SampleSet(index=np.arange(2), values={}), "t")
    assert m.lev.shape[2] == 6 and m.tp.shape[1] == 4


def test_a_csv_column_gives_the_temperature(tmp_path):
    from oscbudget.sampling.mission import mission_arrays

    (tmp_path / "m.csv").write_text("t [s],a_x [g],dT [mK]\n0,1,0\n10,1,2000\n20,1,2000\n")
    p = tmp_path / "p.yaml"
    p.write_text("name: t\ngyro: {preset: OG3, mode: rate}\nmotion: {duration: 20 s, file: m.csv}\n"
                 "run: {samples: 1, output_step: 1 s}\n")
    prof = load_profile(p)
    m = mission_arrays(prof.motion, SampleSet(index=np.arange(1), values={}), "t")
    np.testing.assert_allclose(m.lev[0, :, 6:], [[0.0, 0.2], [2.0, 0.0]])
    p.write_text(p.read_text().replace("file: m.csv", "file: m.csv, temperature: [{until: 20 s, dT: 1 K}]"))
    with pytest.raises(ProfileError) as e:
        load_profile(p)
    assert "motion.temperature" in str(e.value) and "dT column" in str(e.value)


def _closed(g, kind, model, temp, segs, duration, start="rest", step=0.05):
    """The servoed platform's drift history W (kind: the servo's law)."""
    prof = profile(g, segs, start=start, step=step, platform_loop="closed", servo=ServoSpec(kind=kind))
    prof = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, temperature=temp),
                               run=RunSpec(samples=1, seed=0, model=model, output_step=step, design="random",
                                           budget_samples=1000))
    return run_one(prof).histories.w[0]


def _share(g, dT, kd, ks):
    """The proportional servo's steady share of the drift at dT, from the final-value theorem
    (docs/equations.md, the platform loop; written out here from the constants and the
    filter's specification, nothing of gyro.loop): F = beta_c G_r(T) / (G_d(0) + beta_c G_r(T)),
    G_r(T) = K omega / D(T) the gyro at T, and the servo's beta_c = beta e^{i Delta(0) tau_d},
    G_d(0) = -i K omega / (2 p_d(0)) as calibrated; tau_d = sum r_k / s_k^2, beta the default
    (pi / 6) / tau_d."""
    c = constants(g)
    poles, res = bessel_modes(g.spin_rate)
    tau = float(np.sum(res / poles**2).real)
    w, K = g.spin_rate, (g.B + g.C - g.A) / g.B
    pd0 = c.p * math.sqrt(1 - c.zeta**2)
    beta_c = math.pi / 6 / tau * np.exp(1j * (pd0 - w) * tau)
    gr = K * w / (c.p**2 + g.stiffness * ks * dT / g.B - w**2 + 2j * c.zeta * c.p * (1 + kd * dT) * w)
    return beta_c * gr / (-1j * K * w / (2 * pd0) + beta_c * gr)


def test_both_servos_take_damping_and_stiffness_on_the_analytic_tier():
    # the analytic tier's closed loop follows the temperature (engine.analytic._loop_at), so
    # neither law refuses the coefficients. The type-2 servo's steady drift after the force is
    # the calibration's whatever they do (F = 1: to 1e-9, a steady piece); this part cannot see
    # the loop's modes, which test_the_closed_loop_follows_the_temperature checks
    from oscbudget.api import load_profile
    from oscbudget.config.profile import run_problems
    from oscbudget.montecarlo.run import simulate
    from oscbudget.sampling import draw

    text = """name: t
gyro: {preset: OG3, mode: rate, damping_ratio: 1.3e-3, x_c: 0 um, z_c: 0.3 um, spin_phase: 0,
       temperature_coefficients: {stiffness: -2.5e-4 /K, damping: 0.24 %/K}}
motion:
  duration: 20 s
  segments: [{until: 20 s, a_x: 1 g}]
  temperature: [{until: 20 s, dT: 5 K}]
ins: {servo: {type: SERVO}}
run: {samples: 1, seed: 1, output_step: 1 s}
"""
    assert run_problems(load_profile(text.replace("SERVO", "proportional"))) == []
    hot = load_profile(text.replace("SERVO", "type-2"))
    assert run_problems(hot) == []
    cold = load_profile(text.replace("SERVO", "type-2").replace("dT: 5 K", "dT: 0 K"))
    w = [simulate(p, draw(p, 0, 1), histories=True, navigate=False).histories.w[0, -1] for p in (hot, cold)]
    assert w[0] == pytest.approx(w[1], rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("model, start, tol", [("analytic", "rest", 1e-8), ("analytic", "steady", 1e-8),
                                               ("ode", "steady", 2e-6)])
def test_the_proportional_servo_keeps_its_share_at_the_temperature(model, start, tol):
    # OG3 rate, proportional servo, z_c 0.3 um, k_d 0.24 %/K, k_s -2.5e-4/K, k_z 10 nm/K, at
    # dT = 5 K from t = 0, 1 g along X: the steady drift over the calibration's is
    # z_c(T) F(T) / (z_c F(0)) (_share; F(T) / F(0) = 0.99939 - 0.00897i here, so the loop
    # left at calibration misses it by 9.0e-3). Analytic tier to 1e-8 (1.0e-9 seen: the
    # components the demodulator passes at less than DROP, which the closed form keeps), after
    # a step from rest (settled by 10 s to 1e-16) or from a steady start at dT(0); the ODE
    # tier's eq. 2 in full from the steady start to 2e-6 (1e-8 seen)
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, temperature_coefficients=TemperatureCoefficients(damping=KD, stiffness=KS, z_c=10e-9))
    duration = 20.0 if start == "rest" else 2.0
    segs = [{"until": duration, "a_x": G0}]
    # a steady start is steady throughout: every output; from rest the last
    k = slice(None) if start == "steady" else slice(-1, None)
    w0 = _closed(g0, "proportional", model, None, segs, duration, start=start, step=0.5)[k]
    w1 = _closed(g1, "proportional", model, (TemperatureSegment(duration, 5.0),), segs, duration, start=start,
                 step=0.5)[k]
    want = (ZC + 50e-9) / ZC * _share(g0, 5.0, KD, KS) / _share(g0, 0.0, 0.0, 0.0)
    ratio = _share(g0, 5.0, KD, KS) / _share(g0, 0.0, 0.0, 0.0)
    assert ratio == pytest.approx(0.99939 - 0.00897j, abs=1e-5)  # mostly the output axis's turn, -0.51 deg
    assert np.max(np.abs(w1 / w0 / want - 1)) < tol


@pytest.mark.slow
@pytest.mark.parametrize("preset, mode, kind, ramp", [
    ("OG3", "rate", "type-2", 0.0), ("OG3", "rate", "proportional", 0.0), ("OG3", "rate", "type-2", 10.0),
    ("OG3", "rate", "proportional", 10.0), ("OG1", "displacement", "type-2", 0.0),
    ("OG1", "displacement", "proportional", 0.0)])
def test_the_closed_loop_follows_the_temperature(preset, mode, kind, ramp):
    # the platform's drift after a 1 g step across the spin axis at 5 s, the temperature
    # stepped to 5 K at 2 s or ramped to it over 0 .. 10 s (the step lands mid-ramp), k_d
    # 0.24 %/K, k_s -2.5e-4/K, k_z 10 nm/K, z_c 0.3 um: the analytic tier's loop at each
    # piece's dT against the ODE tier's eq. 2 with the loop, to 2e-5 of the drift's peak over
    # the history (seen: at most 9e-7 stepped, 3.8e-6 ramped, the midpoint rule over pieces
    # of 0.02 s against the loop's slowest pole at 0.6 /s; 4.2e-6 OG1). The loop left at
    # calibration misses by 5e-3 .. 9e-3 (OG3) and 4.5e-4 .. 6.6e-4 (OG1) of it
    g = gyro_spec(preset, mode, z_c=ZC, spin_phase=0.0,
                  temperature_coefficients=TemperatureCoefficients(damping=KD, stiffness=KS, z_c=10e-9))
    temp = (TemperatureSegment(20.0, 5.0, ramp=ramp),) if ramp else (TemperatureSegment(2.0, 0.0),
                                                                     TemperatureSegment(20.0, 5.0))
    segs = [{"until": 5.0}, {"until": 20.0, "a_x": G0}]
    wa = _closed(g, kind, "analytic", temp, segs, 20.0)
    wo = _closed(g, kind, "ode", temp, segs, 20.0)
    assert np.max(np.abs(wa - wo)) < 2e-5 * np.max(np.abs(wo))
    if kind == "type-2":  # F = 1: the steady drift is the offset's at 5 K, as at calibration, to 1e-6
        # (1e-5 ramped: 1.8e-6 seen, the ramp's lag still decaying on the integral corner 0.6 /s)
        w0 = _closed(dataclasses.replace(g, temperature_coefficients=TemperatureCoefficients()), kind, "analytic",
                     None, segs, 20.0)
        assert abs(wa[-1] / w0[-1] - (ZC + 50e-9) / ZC) < (1e-5 if ramp else 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("model, tol", [("analytic", 1e-6), ("ode", 1e-4)])
def test_the_closed_loop_platform_drift_follows_the_offset(model, tol):
    # the servoed platform's drift (type-2: the whole g-drift, whatever the gyro's gain) at
    # dT = 2 K, k_z 10 nm/K: (z_c + 20 nm) / z_c times its drift at calibration (analytic
    # 1e-6: a steady piece; ODE 1e-4, eq. 2's parametric terms, as the compliance's tests)
    g0 = gyro_spec("OG3", "rate", z_c=ZC, spin_phase=0.0)
    g1 = dataclasses.replace(g0, temperature_coefficients=TemperatureCoefficients(z_c=10e-9))

    def drift(g, temp):
        prof = profile(g, [{"until": 10.0, "a_x": G0}], start="steady", step=0.5, platform_loop="closed")
        prof = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, temperature=temp),
                                   run=RunSpec(samples=1, seed=0, model=model, output_step=0.5, design="random",
                                               budget_samples=1000))
        return run_one(prof).histories.w[0][-1]

    assert abs(drift(g1, (TemperatureSegment(10.0, 2.0),)) / drift(g0, None) - (ZC + 20e-9) / ZC) < tol


def test_the_datasheet_of_a_dispersed_coefficient(tmp_path):
    # the sheet's nominal is the closed form at the nominal k_z; its percentiles spread
    prof = _load(tmp_path, ", temperature_coefficients: {z_c: {dist: normal, mean: 10 nm/K, sd: 2 nm/K}}")
    row = datasheet.datasheet(prof, n=64, rate_table=False)["coefficients"]["temperature_g_drift"]
    assert row["unit"] == "deg/h/g/K"
    assert row["nominal"] == pytest.approx(-0.04936, abs=1e-5)
    assert row["p05"] > row["p50"] > row["p95"] or row["p05"] < row["p50"] < row["p95"]
