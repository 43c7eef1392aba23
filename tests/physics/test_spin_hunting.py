"""The spin motor's hunting (gyro.spin_hunting): psi' = omega (1 + h sin(nu t)) multiplies the
reading by R(t) = R_0 + R_+ e^{i nu t} + R_- e^{-i nu t} (docs/equations.md, "Spin hunting").

The oracles: the numbers of an independent direct integration of eq. (2) with the hunting spin
(scipy DOP853, shooting to the periodic state over the hunt period, demodulated by exact
averaging; derive36 section 4.4), which never called oscbudget; the closed forms of
gyro.hunting, derived by perturbation of the envelope equation (module docstring), against
them; and the ODE tier, which integrates eq. (2) with psi(t) and psi'(t) in the kernel and
never sees the closed forms, against those.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile, run_one

from oscbudget.config.profile import load_profile
from oscbudget.config.schema import Dist, RunSpec, ServoSpec, SpinHunting
from oscbudget.errors import ProfileError
from oscbudget.gyro import hunting, loop
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import SampleSet, draw, saltelli_factors
from oscbudget.studies import datasheet
from oscbudget.studies.breakdown import contributors

H = 5e-4                 # 0.05 % of the spin rate
NU = 220.9 / 35          # 6.311 rad/s (1.004 Hz), the derivation's omega0 / 35


def _r(g, h=H, nu=NU, reference="shaft", forcing="rate", read=False):
    c = constants(g)
    f = hunting.read_ratios if read else hunting.ratios
    return f(g.A, g.B, g.C, c.p, c.zeta, c.omega, h, nu, reference, forcing)


def test_dp_domega_and_the_detuning_swing():
    # dp/domega = (C - A) omega / (B p) = 0.58694 for OG3 (the 0.59), and the
    # detuning p - omega moves by (dp/domega - 1) omega h = -0.04562 rad/s = -0.1589 zeta p
    # for a 0.05 % hunt (not the 0.065 rad/s of p alone): the derivation's numbers, 1e-4
    g = gyro_spec("OG3", "rate")
    c = constants(g)
    assert hunting.dp_domega(g.A, g.B, g.C, c.p, c.omega) == pytest.approx(0.58694, rel=1e-4)
    swing = hunting.detuning_swing(g.A, g.B, g.C, c.p, c.omega, H)
    assert swing == pytest.approx(-0.04562, rel=1e-3)
    assert swing / (c.zeta * c.p) == pytest.approx(-0.1589, rel=1e-3)
    assert hunting.dp_domega(g.A, g.B, g.C, c.p, c.omega) * c.omega * H == pytest.approx(0.06483, rel=1e-3)


@pytest.mark.parametrize("reference, mean_ppm, r_plus", [
    ("shaft", -26.600 + 11.606j, -1.7051e-4 + 3.6865e-3j),
    ("drive", -40.056 + 11.717j, -1.7040e-4 - 5.0632e-3j),
])
def test_the_closed_forms_meet_the_direct_integration(reference, mean_ppm, r_plus):
    # OG3 rate mode, h = 0.05 %, nu = omega0 / 35, a steady rate: the shooting's components
    # (derive36 4.4, 5 digits) against R_0 (second order in h) and R_+ (first order): the
    # closed forms' own error there is 1.2e-5 .. 3e-5 of each term, the tolerance 3e-4 of
    # R_0 - 1 and 1e-4 of R_+
    r0, rp, _ = _r(gyro_spec("OG3", "rate"), reference=reference)
    assert abs((r0 - 1.0) * 1e6 - mean_ppm) < 3e-4 * abs(mean_ppm)
    assert abs(rp - r_plus) < 1e-4 * abs(r_plus)


def test_the_envelope_form_meets_the_perturbative_where_both_hold():
    # h = 0.05 %, nu = omega0 / 221 (1.0 rad/s): the shooting gives R_0 - 1 = -962.5 ppm
    # (shaft) and -1684.6 ppm (drive); the perturbative form is within 4e-4 and 8e-4 of them,
    # the envelope (Bessel) form within its O(nu / 2 omega), 2e-3 (derive36 4.4): tolerances
    # 1e-3 and 2e-3 of R_0 - 1
    g = gyro_spec("OG3", "rate")
    c = constants(g)
    nu = 220.9 / 221
    for ref, want in (("shaft", -962.5e-6), ("drive", -1684.6e-6)):
        r0 = _r(g, nu=nu, reference=ref)[0]
        env = hunting.envelope_ratios(g.A, g.B, g.C, c.p, c.zeta, c.omega, H, nu, ref)[2]
        assert (r0 - 1.0).real == pytest.approx(want, rel=1e-3)
        assert (env - 1.0).real == pytest.approx(want, rel=2e-3)
    # where eps / nu is large the perturbative form fails and the envelope form holds:
    # h = 0.5 %, nu = 0.316 rad/s, the shooting's -41.54 % (shaft), within 2e-3 of it
    nu = 220.9 / 700
    env = hunting.envelope_ratios(g.A, g.B, g.C, c.p, c.zeta, c.omega, 5e-3, nu, "shaft")[2]
    assert (env - 1.0).real == pytest.approx(-0.41536, rel=3e-3)


def test_the_wobble_is_the_output_axis_rotation():
    # shaft: +-0.0072 rad (0.41 deg) at 1 Hz before the low-pass, which passes 0.990 of it
    # (|H(i nu)|, gyro.demod); drive: +-0.0103 rad (derive36 4.4)
    g = gyro_spec("OG3", "rate")
    _, rp, rm = _r(g)
    assert hunting.wobble(rp, rm) == pytest.approx(0.00722, rel=2e-3)
    _, rp2, rm2 = _r(g, read=True)
    assert hunting.wobble(rp2, rm2) / hunting.wobble(rp, rm) == pytest.approx(0.990, abs=1e-3)
    _, rp, rm = _r(g, reference="drive")
    assert hunting.wobble(rp, rm) == pytest.approx(0.01029, rel=2e-3)


def _fit(t, x, nu):
    """Least-squares R_0, R_+, R_- of x(t) = R_0 + R_+ e^{i nu t} + R_- e^{-i nu t}."""
    m = np.stack([np.ones_like(t), np.exp(1j * nu * t), np.exp(-1j * nu * t)], axis=1)
    return np.linalg.lstsq(m, x, rcond=None)[0]


def _history(g, model, hunt, segments, step=0.01, **ins):
    g = dataclasses.replace(g, spin_hunting=hunt)
    prof = profile(g, segments, start="steady", step=step, **ins)
    prof = dataclasses.replace(prof, run=RunSpec(samples=1, seed=0, model=model, output_step=step, design="random",
                                                 budget_samples=1000))
    out = run_one(prof)
    return out.histories.t, out.histories.w[0], out


@pytest.mark.slow
@pytest.mark.parametrize("reference", ["shaft", "drive"])
def test_the_ode_tier_meets_the_closed_forms_and_the_analytic_tier(reference):
    # OG3 rate mode, z_c = 0.3 um, f = (0, 1, 1) g: the g-drift about Y read under a 0.05 %
    # hunt at 1 Hz. The reading over the unhunted one's, fitted after 50 s (14 time constants
    # 1 / (zeta p) of the ODE's unhunted steady start), against read_ratios with the
    # unbalance's forcing (which does not follow psi'); the analytic tier applies those same
    # ratios, so it meets them to rounding. Tolerances: R_0 - 1 to 2e-2 of itself (a residual
    # of 3e-5 of the reading, the ODE's 2 omega ripple in it), R_+- to 2e-3; and the judge
    # passes the ODE tier (tiers.judge, with its allowance for the hunting's start)
    g = gyro_spec("OG3", "rate", z_c=0.3e-6)
    hunt = SpinHunting(H, NU, reference)
    seg = [{"until": 80.0, "a_y": G0, "a_z": G0}]
    want = np.array(_r(g, reference=reference, forcing="unbalance", read=True))
    for model in ("ode", "analytic"):
        t, w0, _ = _history(g, model, None, seg)
        _, w1, out = _history(g, model, hunt, seg)
        late = t > 50.0
        got = _fit(t[late], w1[late] / w0[late], NU)
        assert abs(got[0] - want[0]) < 2e-2 * abs(want[0] - 1.0), (model, got[0] - 1.0, want[0] - 1.0)
        for k in (1, 2):
            assert abs(got[k] - want[k]) < 2e-3 * abs(want[k]), (model, k, got[k], want[k])
        if model == "ode":
            assert out.agreement is not None
            assert max(float(np.max(v)) for v in out.agreement.values()) <= 1.0, out.agreement


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["type-2", "proportional"])
def test_the_servoed_drift_meets_the_closed_loop_forms(kind):
    # OG3 rate mode, x_c = 1 um, z_c = 0.3 um, f = (0, 1, 1) g, the platform loop closed, a
    # 0.05 % hunt at 1 Hz (2 pi rad/s, not the omega0 / 35 above: a hunt commensurate with the
    # spin lets the ODE tier's 2 omega ripple into the fit, 3e-3 of R_0 - 1 here, while at
    # 1 Hz it averages out): the servo's drift over the unhunted run's, fitted after 50 s (34
    # time constants of the type-2 loop's slowest pole, 0.68 /s), against
    # hunting.closed_ratios. The loop's forcing-to-drift response T_f is taken here from the
    # loop's modes directly, not from hunting.loop_response. type-2: T_f(0) = -1 / (K omega)
    # (F = 1: no standing pick-off, nothing for the hunting to pump), so the closed form is
    # R_+- = +-(h / 2i) K omega T_f(+-i nu), the gyroscopic forcing's own hunt, and R_0 - 1 is
    # second order: at 10 h the ODE tier's is 100 times (to 1e-2). proportional: the small standing
    # pick-off, pumped by the hunting, gives an open-loop-sized wobble and mean (-22.4 ppm, not
    # the (R_0 - 1)(1 - F) F = -1.2 ppm of the reading's steady factor alone). The ODE tier
    # integrates eq. (2) with the servo in the loop. Tolerances: R_0 - 1 to 2e-3 of itself
    # (1e-4 seen, the 2 omega ripple's share), R_+- to 3e-4 (3e-5 seen); the analytic tier
    # applies closed_ratios (1e-6); the judge passes the ODE tier
    nu = 2 * math.pi
    g = gyro_spec("OG3", "rate", x_c=1e-6, z_c=0.3e-6)
    c = constants(g, 1)
    modes = loop.loop_modes(c, loop.make_servo(kind, float(c.omega[0])))
    w0, K = float(c.omega[0]), float(c.K[0])
    tf = [np.array([0.5 * np.sum(modes.resid[0] / (1j * (w0 + q * nu) - modes.poles[0]))]) for q in (0, 1, -1)]
    want = np.array([x[0] for x in hunting.closed_ratios(g.A, g.B, g.C, c.p, c.zeta, c.omega, H, nu, tf)])
    if kind == "type-2":
        assert tf[0][0] * K * w0 == pytest.approx(-1.0, abs=1e-9)
        assert want[1] == pytest.approx(H / 2j * K * w0 * tf[1][0], rel=1e-12)
        assert want[2] == pytest.approx(-H / 2j * K * w0 * tf[2][0], rel=1e-12)
    else:
        open_r0 = hunting.harmonics(g.A, g.B, g.C, c.p, c.zeta, c.omega, H, nu, "shaft", "unbalance")[0, 2]
        share = -tf[0][0] * K * w0
        assert abs(want[0] - 1.0) > 10 * abs((open_r0 - 1.0) * (1.0 - share) * share)
    servo = ServoSpec(kind=kind, inertia=0.02)
    seg = [{"until": 80.0, "a_y": G0, "a_z": G0}]
    for model, rtol in (("ode", (2e-3, 3e-4)), ("analytic", (1e-6, 1e-6))):
        t, u0, _ = _history(g, model, None, seg, platform_loop="closed", servo=servo)
        _, u1, out = _history(g, model, SpinHunting(H, nu, "shaft"), seg, platform_loop="closed", servo=servo)
        late = t > 50.0
        got = _fit(t[late], u1[late] / u0[late], nu)
        assert abs(got[0] - want[0]) < rtol[0] * abs(want[0] - 1.0), (model, got[0] - 1.0, want[0] - 1.0)
        for k in (1, 2):
            assert abs(got[k] - want[k]) < rtol[1] * abs(want[k]), (model, k, got[k], want[k])
        if model == "ode":
            assert max(float(np.max(v)) for v in out.agreement.values()) <= 1.0, out.agreement
        if model == "ode" and kind == "type-2":
            _, u10, _ = _history(g, model, SpinHunting(10 * H, nu, "shaft"), seg, platform_loop="closed", servo=servo)
            got10 = _fit(t[late], u10[late] / u0[late], nu)
            assert (got10[0] - 1.0) / (got[0] - 1.0) == pytest.approx(100.0, rel=1e-2)
            assert got10[1] / got[1] == pytest.approx(10.0, rel=1e-2)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["ode", "analytic"])
def test_the_hunt_s_phase_turns_the_wobble(model):
    # psi' = omega (1 + h sin(nu t + phi_h)) is the phase-0 hunt shifted by phi_h / nu, so the
    # reading's factor is R_0 + R_+ e^{i (nu t + phi_h)} + R_- e^{-i (nu t + phi_h)}: the
    # wobble's phase moves by phi_h, R_0 and |R_+-| do not. Two samples, phi_h drawn per sample
    # (uniform over the turn), the spin phase 0 for both; open loop, OG3 rate mode, the g-drift
    # of z_c = 0.3 um read under a 0.05 % hunt at 1 Hz. Each sample's reading over the
    # unhunted one's, fitted after 50 s, against the phase-0 closed forms (read_ratios, the
    # unbalance's forcing) turned by e^{+-i phi_h}: tolerances as in the test above (2e-2 of
    # R_0 - 1, 2e-3 of R_+-); and the two samples' R_+ differ by e^{i (phi_1 - phi_0)} to 2e-3
    g = dataclasses.replace(gyro_spec("OG3", "rate", z_c=0.3e-6), spin_phase=0.0)
    ph = Dist("uniform", {"low": 0.0, "high": 2 * math.pi}, "gyro.spin_hunting.phase", None)
    seg = [{"until": 80.0, "a_y": G0, "a_z": G0}]
    runs = []
    for hunt in (None, SpinHunting(H, NU, "shaft", ph)):
        prof = profile(dataclasses.replace(g, spin_hunting=hunt), seg, start="steady", samples=2)
        prof = dataclasses.replace(prof, run=RunSpec(samples=2, seed=3, model=model, output_step=0.01,
                                                     design="random", budget_samples=1000))
        samples = draw(prof, 0, 2)
        runs.append((simulate(prof, samples, histories=True).histories, samples))
    (h0, _), (h1, samples) = runs
    phi = samples.values["gyro.spin_hunting.phase"]
    assert abs(math.remainder(phi[1] - phi[0], 2 * math.pi)) > 0.3  # the draws differ (seed 3)
    want = np.array(_r(g, reference="shaft", forcing="unbalance", read=True))
    late = h0.t > 50.0
    got = [_fit(h0.t[late], h1.w[i][late] / h0.w[i][late], NU) for i in range(2)]
    for i in range(2):
        turned = want * np.exp(1j * np.array([0.0, 1.0, -1.0]) * phi[i])
        assert abs(got[i][0] - turned[0]) < 2e-2 * abs(want[0] - 1.0), (i, got[i], turned)
        for k in (1, 2):
            assert abs(got[i][k] - turned[k]) < 2e-3 * abs(want[k]), (i, k, got[i], turned)
    assert got[1][1] / got[0][1] == pytest.approx(np.exp(1j * (phi[1] - phi[0])), abs=2e-3)
    assert got[1][2] / got[0][2] == pytest.approx(np.exp(-1j * (phi[1] - phi[0])), abs=2e-3)


def _fit5(t, x, nu):
    """Least-squares R_q, q = -2 .. 2, of x(t) = sum_q R_q e^{i q nu t}."""
    m = np.stack([np.exp(1j * q * nu * t) for q in range(-2, 3)], axis=1)
    return np.linalg.lstsq(m, x, rcond=None)[0]


@pytest.mark.slow
def test_a_large_detuning_swing_takes_the_envelope_form():
    # h = 0.5 % at nu = omega0 / 221 (1.0 rad/s): eps / nu = 0.46, where the perturbative form
    # is off by 4 - 9 % (derive36 4.4) and the analytic tier takes the envelope (Bessel) form
    # (gyro.hunting.harmonics), R_0 - 1 = -9.26 %. The ODE tier's reading over the unhunted
    # one's, fitted at q = -2 .. 2 after 50 s, meets it to the envelope form's O(nu / 2 omega):
    # Re(R_0 - 1) to 1e-2 of itself (3e-4 seen), Im R_0 to 2e-2 of |R_0 - 1| (the envelope
    # form leaves out the small cross-coupling: 1.3e-2 seen), R_+-1 to 1e-2 and R_+-2 (2.3e-2 of
    # the reading) to 0.1 of each; the analytic tier applies it to rounding, and the judge
    # passes the ODE tier
    g = gyro_spec("OG3", "rate", z_c=0.3e-6)
    nu = 220.9 / 221
    hunt = SpinHunting(5e-3, nu, "shaft")
    seg = [{"until": 80.0, "a_y": G0, "a_z": G0}]
    c = constants(g)
    want = hunting.harmonics(g.A, g.B, g.C, c.p, c.zeta, c.omega, 5e-3, nu, "shaft", "unbalance")[0]
    assert (want[2] - 1.0).real == pytest.approx(-0.0926, rel=1e-2)
    for model in ("ode", "analytic"):
        t, w0, _ = _history(g, model, None, seg)
        _, w1, out = _history(g, model, hunt, seg)
        late = t > 50.0
        got = _fit5(t[late], w1[late] / w0[late], nu)
        assert abs((got[2] - want[2]).real) < 1e-2 * abs(want[2] - 1.0), (model, got, want)
        assert abs((got[2] - want[2]).imag) < 2e-2 * abs(want[2] - 1.0), (model, got, want)
        for k, rtol in ((1, 1e-2), (3, 1e-2), (0, 0.1), (4, 0.1)):
            assert abs(got[k] - want[k]) < rtol * abs(want[k]), (model, k, got[k], want[k])
        if model == "ode":
            assert max(float(np.max(v)) for v in out.agreement.values()) <= 1.0, out.agreement


@pytest.mark.slow
def test_the_ode_tier_reads_a_rate_with_the_rate_closed_forms(tmp_path):
    # a steady case rate (the rate table of a motion file, 0.01 deg/s about Y: a bar swing of
    # 5e-4 rad): the reading less the unhunted one's, over the true rate, is R - 1 with the
    # rate's forcing (gyroscopic, proportional to psi'); shaft reference, the hunting's
    # effect on the scale factor's mean and its wobble. Tolerance as above.
    csv = tmp_path / "rate.csv"
    csv.write_text("t [s],a_z [g],rate_y [deg/s]\n0,0,0.01\n80,0,0.01\n")
    text = ("name: rate table\ngyro:\n  preset: OG3\n  mode: rate\n  x_c: 0\n  spin_phase: 0\n{hunt}motion:\n  duration: 80 s\n"
            "  start: steady\n  file: rate.csv\nins:\n  platform_loop: open\n"
            "run: {{samples: 1, seed: 0, model: ode, output_step: 0.01 s}}\n")
    runs = []
    for hunt in ("", f"  spin_hunting: {{amplitude: 0.05 %, frequency: {NU} rad/s, phase: 0}}\n"):
        path = tmp_path / "p.yaml"
        path.write_text(text.format(hunt=hunt))
        prof = load_profile(path)
        runs.append(run_one(prof).histories)
    t = runs[0].t
    w_true = -1j * math.radians(0.01)  # W = Omega_X - i Omega_Y
    late = t > 50.0
    got = _fit(t[late], (runs[1].w[0][late] - runs[0].w[0][late]) / w_true, NU)
    want = np.array(_r(gyro_spec("OG3", "rate"), read=True))
    want[0] -= 1.0
    for k, rtol in ((0, 2e-2), (1, 2e-3), (2, 2e-3)):
        assert abs(got[k] - want[k]) < rtol * abs(want[k]), (k, got[k], want[k])


@pytest.mark.slow
@pytest.mark.parametrize("model", ["analytic", "ode"])
def test_no_rate_no_drift_no_reading(model):
    # x_c = 3 um alone under f_Z = 1 g, h = 0.5 %: the static deflection stays in the rotor's
    # frame and is demodulated away, hunting or not (derive36: 1e-19 rad of components
    # against 2.8e-5 for 1e-5 rad/s). The analytic tier reads nothing (1e-20 rad/s). The ODE
    # tier's reading holds only the pick-off's 2 omega ripple the low-pass leaves (5e-11
    # rad/s, 7e-6 of a 0.3 um z_c's drift, hunted or not). Hunting moves its components at
    # 0 and +-nu, where a rectified reading would be, by less than 5e-12 rad/s (1e-6 deg/h,
    # 7e-7 of that drift; 1.7e-12 seen): a demodulator that let the static deflection
    # through under the hunt's phase swing would read ~1e-8 rad/s
    g = gyro_spec("OG3", "rate", x_c=3e-6)
    seg = [{"until": 20.0, "a_z": G0}]
    t, w, _ = _history(g, model, SpinHunting(5e-3, NU, "shaft"), seg)
    _, w0, _ = _history(g, model, None, seg)
    late = t > 5.0
    assert np.max(np.abs(w[late])) < (1e-10 if model == "ode" else 1e-20)
    moved = _fit(t[late], w[late], NU) - _fit(t[late], w0[late], NU)
    assert np.max(np.abs(moved)) < 5e-12, moved


def test_the_datasheet_states_the_servoed_platforms_hunting_rows():
    # the loop closed (type-2, the default servo), OG3 rate, 0.05 % at 1 Hz: the platform's
    # drift wobbles by |R_+| + |R_-| = (h / 2) K omega (|T_f(i nu)| + |T_f(-i nu)|), T_f the
    # loop's forcing-to-drift response summed here from its modes (the closed form of
    # test_the_servoed_drift_meets_the_closed_loop_forms, which the ODE tier meets to 3e-4);
    # its mean moves at second order only: |R_0 - 1| = 2.0 ppm, the ODE tier's measured
    # 0.06552 + 1.99219i ppm (test_the_servoed_drift_meets_the_closed_loop_forms' run, 1e-3).
    # Open loop, no platform rows.
    nu = 2 * math.pi
    g = dataclasses.replace(gyro_spec("OG3", "rate"), spin_hunting=SpinHunting(H, nu, "shaft"))
    prof = profile(g, [{"until": 1.0}], platform_loop="closed")
    d = {c.key: c for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}), False)}
    c = constants(g, 1)
    modes = loop.loop_modes(c, loop.make_servo(prof.ins.servo.kind, float(c.omega[0])))
    w0, K = float(c.omega[0]), float(c.K[0])
    tf = [abs(0.5 * np.sum(modes.resid[0] / (1j * (w0 + q * nu) - modes.poles[0]))) for q in (1, -1)]
    wobble = 0.5 * H * K * w0 * (tf[0] + tf[1])
    assert d["platform_hunting_wobble"].values[0] == pytest.approx(wobble, rel=1e-6)
    assert d["platform_hunting_wobble"].values[0] * 1e6 == pytest.approx(580, rel=0.02)  # the ODE tier's 5.8e-4
    r0 = complex(d["platform_hunting_scale"].values[0], d["platform_hunting_turn"].values[0])
    assert r0 == pytest.approx(0.06552e-6 + 1.99219e-6j, rel=1e-3)
    opened = profile(g, [{"until": 1.0}])
    keys = {c.key for c in datasheet.coefficients(opened, SampleSet(index=np.arange(1), values={}), False)}
    assert "hunting_wobble" in keys and not any(k.startswith("platform_hunting") for k in keys)


def test_the_datasheet_states_the_hunting_rows():
    # the rows equal the closed forms for the profile's hunting (1e-12), and read the
    # derivation's numbers through the low-pass: -26.60 ppm, +11.61 ppm, 0.41 deg
    g = dataclasses.replace(gyro_spec("OG3", "rate"), spin_hunting=SpinHunting(H, NU, "shaft"))
    prof = profile(g, [{"until": 1.0}])
    d = {c.key: c for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}), False)}
    r0, rp, rm = _r(g, read=True)
    assert d["hunting_scale_factor"].values[0] == pytest.approx((r0 - 1.0).real, rel=1e-12)
    assert d["hunting_cross_coupling"].values[0] == pytest.approx((r0 - 1.0).imag, rel=1e-12)
    assert d["hunting_scale_factor"].values[0] * d["hunting_scale_factor"].scale == pytest.approx(-26.60, abs=0.01)
    assert d["hunting_cross_coupling"].values[0] * 1e6 == pytest.approx(11.61, abs=0.01)
    assert d["hunting_wobble"].values[0] * d["hunting_wobble"].scale == pytest.approx(0.4096, rel=2e-3)
    assert d["hunting_detuning"].values[0] == pytest.approx(-0.04562, rel=1e-3)
    plain = profile(gyro_spec("OG3", "rate"), [{"until": 1.0}])
    keys = {c.key for c in datasheet.coefficients(plain, SampleSet(index=np.arange(1), values={}), False)}
    assert not any(k.startswith("hunting") for k in keys)


PROFILE = """name: hunting
gyro:
  preset: OG3
  mode: rate
  spin_hunting:
    amplitude: {amplitude}
    frequency: {frequency}
    reference: {reference}
{phase}motion:
  duration: 10 s
  segments:
    - {{until: 10 s, a_x: 1 g, a_z: 1 g}}
ins:
  platform_loop: {loop}
run:
  samples: 8
"""


def _write(tmp_path, amplitude="0.05 %", frequency="1 Hz", reference="shaft", loop="open", phase=None):
    path = tmp_path / "h.yaml"
    path.write_text(PROFILE.format(amplitude=amplitude, frequency=frequency, reference=reference, loop=loop,
                                   phase="" if phase is None else f"    phase: {phase}\n"))
    return path


def test_a_dispersed_amplitude_is_a_budget_row_and_a_sobol_factor(tmp_path):
    p = load_profile(_write(tmp_path, amplitude="{dist: uniform, low: 0.02 %, high: 0.08 %}"))
    assert "gyro.spin_hunting.amplitude" in saltelli_factors(p)
    rows = {c.key: c.label for c in contributors(p)}
    assert rows["gyro.spin_hunting.amplitude"] == "spin hunting amplitude"
    assert p.gyro.spin_hunting.frequency == pytest.approx(2 * math.pi)
    assert p.gyro.spin_hunting.reference == "shaft"


def test_the_datasheet_s_nominal_takes_the_nominal_hunting(tmp_path):
    # a dispersed amplitude: the nominal column is the closed form at its nominal value (the
    # uniform's midpoint, 0.05 %), the percentiles spread about it (closed forms, 1e-9)
    p = load_profile(_write(tmp_path, amplitude="{dist: uniform, low: 0.02 %, high: 0.08 %}", reference="drive"))
    rows = datasheet.datasheet(p, n=16, rate_table=False)["coefficients"]
    g = gyro_spec("OG3", "rate")
    r0 = _r(g, nu=2 * math.pi, reference="drive", read=True)[0]
    assert rows["hunting_scale_factor"]["nominal"] == pytest.approx((r0 - 1.0).real * 1e6, rel=1e-9)
    row = rows["hunting_scale_factor"]
    assert row["p05"] < row["nominal"] < row["p95"]


@pytest.mark.parametrize("over, key, line, words", [
    ({"amplitude": "-0.05 %"}, "gyro.spin_hunting.amplitude", 6, ">= 0"),
    ({"amplitude": "0.05 deg"}, "gyro.spin_hunting.amplitude", 6, "dimensionless"),
    ({"frequency": "1 m"}, "gyro.spin_hunting.frequency", 7, "rad/s"),
    ({"frequency": "30 Hz"}, "gyro.spin_hunting.frequency", 7, "half the spin rate"),
    ({"reference": "clock"}, "gyro.spin_hunting.reference", 8, "shaft, drive"),
    ({"phase": "1 m"}, "gyro.spin_hunting.phase", 9, "angle"),
    ({"phase": "big"}, "gyro.spin_hunting.phase", 9, "unknown unit"),
    ({"phase": "{dist: uniform, low: 0 deg}"}, "gyro.spin_hunting.phase.high", 9, "required"),
])
def test_the_reader_refuses_a_bad_hunting(tmp_path, over, key, line, words):
    with pytest.raises(ProfileError) as err:
        load_profile(_write(tmp_path, **over))
    probs = [pr for pr in err.value.problems if pr.path == key]
    assert probs, err.value.problems
    assert probs[0].line == line, probs[0]
    assert words in probs[0].message, probs[0].message


def test_the_hunt_s_phase_is_drawn_per_sample_unless_given(tmp_path):
    # absent, the phase is uniform over the turn, a factor of its own drawn per sample (as
    # gyro.spin_phase); given, it is that angle for every sample; a closed platform loop is
    # taken (no refusal), and a profile without the hunting draws nothing for it
    p = load_profile(_write(tmp_path, loop="closed"))
    ph = p.gyro.spin_hunting.phase
    assert ph.kind == "uniform" and ph.params == {"low": 0.0, "high": pytest.approx(2 * math.pi)}
    assert "gyro.spin_hunting.phase" in saltelli_factors(p)
    drawn = draw(p, 0, 64).values["gyro.spin_hunting.phase"]
    assert np.all((drawn > 0) & (drawn < 2 * math.pi)) and np.ptp(drawn) > math.pi
    assert draw(p, 3, 5).values["gyro.spin_hunting.phase"] == pytest.approx(drawn[3:5], rel=0, abs=0)
    given = load_profile(_write(tmp_path, phase="30 deg"))
    assert given.gyro.spin_hunting.phase == pytest.approx(math.radians(30))
    assert "gyro.spin_hunting.phase" not in saltelli_factors(given)
    rows = {c.key: c.label for c in contributors(p)}
    assert rows["gyro.spin_hunting.phase"] == "spin hunting phase"
