"""The reading's scale factor moving with the temperature, carried into a run: on a platform
that turns (two_axis: the Earth's rate w about the case axes) a reading 1 + q(dT(t)) times
the true rate is an indicated drift q(dT(t)) w_j on axis j (docs/equations.md,
"Temperature"). Two sources of q:

* the direct coefficient, q = k_sf dT (gyro.temperature_coefficients.scale_factor), in every
  mode and loop, where gyro.errors.scale_factor acts;
* open loop in rate mode, the rotor's own G_r(T) / G_r(0) - 1 = D(0) / D(T) - 1,
  D = p^2 - omega^2 + 2 i zeta p omega, a scale and a turn of the reading, which the gyro
  tiers never apply to the Earth's rate (it is no input of theirs).

The oracle: the drift written here from the closed form, through the platform's equations
integrated by scipy (solve_ivp, rtol 1e-11), against the run's own histories. The platform's
exact step is good to (W_s L)^5 / 120 = 2e-8 at L = 60 s, so 1e-6 of the largest error is
the tolerance: a drift off by one part in 10^5, or a ramp's moments taken at the interval's
start, fails it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from oscbudget.api import load_profile
from oscbudget.ins.linear import two_axis_model
from oscbudget.montecarlo.run import nav_plan, simulate
from oscbudget.sampling import draw

G0, R = 9.80665, 6_371_000.0
OMEGA = 7.292115e-5  # the Earth's rate (WGS 84) [rad/s]
DEG_H = 180.0 / math.pi * 3600.0
LAT = 45.0
KSF = 50e-6  # 50 ppm/K
KD, KS = 0.0024, -2.5e-4

TEXT = """name: sf
gyro:
  preset: OG3
  mode: {mode}
  x_c: 0 um
  z_c: 0 um
  spin_phase: 0
  temperature_coefficients: {{{coefficients}}}
motion:
  duration: 3000 s
  segments: [{{until: 3000 s, a_z: 1 g}}]
{temperature}
ins: {{model: {model}, latitude: {lat} deg, platform_loop: {loop}{ins}}}
run: {{samples: {samples}, seed: 1, output_step: {step}}}
"""

STEP = "  temperature: [{until: 3000 s, dT: 5 K}]"
# 0 K to 500 s, a ramp to 4 K by 1450 s, held: both breaks inside a 60 s output interval
RAMP = "  temperature: [{until: 500 s, dT: 0 K}, {until: 3000 s, dT: 4 K, ramp: 950 s}]"


def _profile(mode="rate", loop="open", coefficients="scale_factor: 50 ppm/K", temperature=STEP, model="two_axis",
             step="60 s", samples=1, ins=""):
    return load_profile(TEXT.format(mode=mode, loop=loop, coefficients=coefficients, temperature=temperature,
                                    model=model, lat=LAT, step=step, samples=samples, ins=ins))


def _dT_step(t):
    return 5.0 + 0.0 * t


def _dT_ramp(t):
    return np.clip((t - 500.0) / 950.0, 0.0, 1.0) * 4.0


def _oracle(e_of_t, t_out, drift, breaks=()):
    """r_N, r_E, psi_N, psi_E at t_out of the two_axis platform whose gyro indicates the
    error e(t) = (e_x, e_y) about the case axes, X east and Y north: the platform turns at
    minus a drift; a displacement gyro read open loop offsets the tilt by minus its angle
    (e integrated from 0, carried as a state here)."""
    lat = math.radians(LAT)
    model = two_axis_model(G0, R, lat, drift)

    def rhs(t, x):
        ex, ey = e_of_t(t) if drift else x[9:]
        u = -np.array([ey, ex])  # (north, east): Y north, X east
        dx = model.F @ x[:9] + model.G @ u
        return np.concatenate([dx, [] if drift else e_of_t(t)])

    x0 = np.zeros(9 if drift else 11)
    edges = [0.0, *breaks, float(t_out[-1])]
    at = {}
    for a, b in zip(edges[:-1], edges[1:], strict=True):  # each smooth stretch alone
        sol = solve_ivp(rhs, (a, b), x0, rtol=1e-11, atol=1e-14, method="DOP853", dense_output=True)
        for s in t_out[(t_out >= a) & (t_out <= b)]:
            at[float(s)] = sol.sol(s)
        x0 = sol.y[:, -1]
    return np.array([at[float(s)] for s in t_out])[:, [0, 1, 4, 5]]


def _close(got, want, rtol=1e-6):
    """Each state's history within rtol of its largest oracle value (1.5e-9 seen), a state
    the drift leaves at zero (psi, with a displacement gyro read open loop) within 1e-15
    (the steps' rounding)."""
    scale = np.max(np.abs(want), axis=0)
    err = np.max(np.abs(got - want), axis=0)
    assert np.all(err <= rtol * scale + 1e-15), (err, scale)


def _run(prof, n=1):
    b = simulate(prof, draw(prof, 0, n), histories=True)
    return b.nav.histories["t"], b.nav.histories["x"][:, :, [0, 1, 4, 5]], b


def _k_sf_error(dT):
    """The direct coefficient's indicated error about (X, Y): k_sf dT (w_x, w_y), w = (0,
    Omega cos L) with X east."""
    w_y = OMEGA * math.cos(math.radians(LAT))
    return lambda t: np.array([0.0, KSF * dT(t) * w_y])


@pytest.mark.parametrize("mode, loop", [("rate", "open"), ("rate", "closed"), ("displacement", "closed"),
                                        ("displacement", "open")])
def test_a_temperature_step_drifts_the_platform_by_k_sf_dT_w(mode, loop):
    # 5 K from t = 0, 50 ppm/K: the north axis drifts by 2.5e-4 Omega cos 45 deg =
    # 0.002659 deg/h; a drift in rate mode or with the loop closed, an angle growing at it
    # for a displacement gyro read open loop
    drift = mode == "rate" or loop == "closed"
    e = _k_sf_error(_dT_step)
    assert e(0.0)[1] * DEG_H == pytest.approx(0.002659, abs=1e-6)
    t, x, _ = _run(_profile(mode, loop))
    want = _oracle(e, t, drift)
    _close(x[0], want)
    assert np.max(np.abs(want[:, 1])) > 100.0  # metres east, from the north axis's drift


@pytest.mark.parametrize("mode, loop", [("rate", "open"), ("displacement", "open")])
def test_a_ramp_between_output_times_is_taken_exactly(mode, loop):
    # the ramp's breaks at 500 s and 1450 s fall inside 60 s output intervals: the moments
    # are exact (Gauss-Legendre on each part), so the run meets the integration to 1e-6
    drift = mode == "rate"
    t, x, _ = _run(_profile(mode, loop, temperature=RAMP))
    want = _oracle(_k_sf_error(_dT_ramp), t, drift, breaks=(500.0, 1450.0))
    _close(x[0], want)


def _ratio(prof, dT, kd, ks):
    """D(0) / D(T) from the gyro's parameters, written out here: p^2 = k/B + (C - A) omega^2
    / B, zeta the profile's damping ratio, k -> k (1 + k_s dT), zeta p -> zeta p (1 + k_d dT)."""
    g = prof.gyro
    p2 = g.stiffness / g.B + (g.C - g.A) * g.spin_rate**2 / g.B
    zp = g.damping_ratio * math.sqrt(p2)
    w = g.spin_rate
    d0 = p2 - w**2 + 2j * zp * w
    d1 = p2 + g.stiffness * ks * dT / g.B - w**2 + 2j * zp * (1 + kd * dT) * w
    return d0 / d1


@pytest.mark.parametrize("kd, ks, scale, turn, equator", [(KD, 0.0, -0.01183, -0.031, 0.1782),
                                                          (KD, KS, -0.02183, -11.21, 2.924)])
def test_the_rotors_own_scale_factor_reads_the_earth_rate_open_loop(kd, ks, scale, turn, equator):
    # OG3 rate, open loop, 5 K: the reading of w is D(0) / D(T) times w (W = X - i Y: w = -i
    # Omega cos L), the error (r - 1) w a scale along north and a turn about east. The damping
    # alone (0.24 %/K) scales by -1.18 %: 0.178 deg/h at the equator; the stiffness's
    # -2.5e-4 /K turns the reading by -11.2 deg: 2.92 deg/h, nearly all across the axis. The
    # difference of the run with and without the temperature, against the platform
    # integrated from that drift, to 1e-6
    coeff = f"damping: {kd}, stiffness: {ks} /K"
    hot = _profile(coefficients=coeff)
    cold = _profile(coefficients=coeff, temperature="")
    r = _ratio(hot, 5.0, kd, ks)
    assert abs(r) - 1 == pytest.approx(scale, abs=1e-5)
    assert math.degrees(np.angle(r)) == pytest.approx(turn, abs=1e-3)
    assert abs(r - 1) * OMEGA * DEG_H == pytest.approx(equator, abs=1e-3)
    eW = (r - 1.0) * (-1j * OMEGA * math.cos(math.radians(LAT)))
    e = np.array([eW.real, -eW.imag])
    t, xh, _ = _run(hot)
    _, xc, _ = _run(cold)
    _close(xh[0] - xc[0], _oracle(lambda s: e, t, True))


@pytest.mark.parametrize("change", [
    dict(temperature=""),  # no temperature: the coefficient has nothing to act on
    dict(coefficients="z_c: 0 nm/K"),  # no coefficient
    dict(model="single_axis"),  # a platform that does not turn: no w, no term
])
def test_no_temperature_no_coefficient_or_no_turning_leaves_the_numbers(change):
    base = dict(coefficients="z_c: 0 nm/K", temperature="")
    got = simulate(p := _profile(**{**dict(coefficients="scale_factor: 50 ppm/K"), **change}), draw(p, 0, 1)).metrics
    ref = simulate(q := _profile(**{**base, "model": change.get("model", "two_axis")}), draw(q, 0, 1)).metrics
    assert got.keys() == ref.keys()
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)


def test_with_the_loop_closed_the_rotors_own_scale_factor_does_not_reach_w():
    # the type-2 servo nulls the pick-off; the platform's commanded rate goes through the
    # torquer, so the damping's and stiffness's coefficients leave w's reading as it was
    coeff = f"damping: {KD}, stiffness: {KS} /K"
    hot, cold = (_profile(loop="closed", coefficients=coeff, temperature=tx) for tx in (STEP, ""))
    for a, b in zip(_run(hot)[1][0].T, _run(cold)[1][0].T, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_dispersed_coefficient_is_a_budget_row_a_factor_and_each_sample_drifts_its_own():
    from oscbudget.sampling import saltelli_factors
    from oscbudget.studies.breakdown import contributors

    prof = _profile(coefficients="scale_factor: {dist: normal, mean: 50 ppm/K, sd: 20 ppm/K}", samples=4)
    key = "gyro.temperature_coefficients.scale_factor"
    assert key in saltelli_factors(prof)
    assert {c.key: c.label for c in contributors(prof)}[key] == "scale-factor temperature coefficient"
    t, x, b = _run(prof, 4)
    k = b.samples.get(prof.gyro.temperature_coefficients.scale_factor)
    assert np.ptp(k) > 0
    want = _oracle(_k_sf_error(_dT_step), t, True)[:, 1]  # r_E at 50 ppm/K
    np.testing.assert_allclose(x[:, :, 1], (k / KSF)[:, None] * want[None, :], rtol=1e-6, atol=1e-6 * np.max(abs(want)))


def test_the_aided_filter_models_the_drift():
    # the filter's model of the gyro (its pilot) carries the term: with k_sf known its mean
    # input is the drift itself, m_0 = -(e_N, e_E) L per interval; dispersed, a component
    aid = ", aiding: {position_fix: {every: 600 s, sigma: 10 m}}"
    plan = nav_plan(_profile(ins=aid))
    u_mean = plan.gyro_model[0]
    e = _k_sf_error(_dT_step)(0.0)
    np.testing.assert_allclose(u_mean[:, 0, 0], -e[1] * 60.0, rtol=1e-12)
    np.testing.assert_allclose(u_mean[:, 0, 1], 0.0, atol=1e-30)
    spread = nav_plan(_profile(ins=aid, coefficients="scale_factor: {dist: normal, mean: 50 ppm/K, sd: 20 ppm/K}"))
    assert "gyro.temperature_coefficients.scale_factor" in spread.pilot["inputs"]
    assert spread.components >= 1


def test_a_rate_table_refuses_the_coefficient_it_could_not_apply(tmp_path):
    # as gyro.errors.scale_factor: it acts on the platform's steady rate, not a table's
    import shutil
    from pathlib import Path

    from oscbudget.config.profile import run_problems

    data = Path(__file__).resolve().parents[1] / "data"
    shutil.copy(data / "turn_rates.csv", tmp_path / "turn_rates.csv")
    text = (data / "rate_table.yaml").read_text()
    text = text.replace("  damping_ratio:", "  temperature_coefficients: {scale_factor: 50 ppm/K}\n  damping_ratio:")
    f = tmp_path / "table.yaml"
    f.write_text(text.replace("  file: turn_rates.csv", "  file: turn_rates.csv\n  temperature: [{until: 40 s, dT: 1 K}]"))
    problems = run_problems(load_profile(f))
    assert [p.path for p in problems] == ["gyro.temperature_coefficients.scale_factor"]
    assert "rate table" in problems[0].message
