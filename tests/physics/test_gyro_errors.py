"""The gyro's datasheet error terms (gyro.errors, ins.errors): their units against the
standards' definitions, their effect on the platform against closed forms and an independent
integration, the filter's consistency with them, and bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from oscbudget.config.profile import load_profile, read_profile
from oscbudget.config.units import to_si
from oscbudget.ins.linear import EARTH_RATE, two_axis_model
from oscbudget.montecarlo.run import nav_plan, simulate
from oscbudget.sampling import draw

DEG = math.pi / 180.0
G0, R = 9.80665, 6_371_000.0
W = math.sqrt(G0 / R)

BASE = """\
name: error terms
gyro:
  preset: OG1
  mode: rate
  x_c: 0 um
  errors:
{errors}
motion:
  duration: {duration}
  segments:
    - {{until: {duration}, a_z: 1 g}}
ins:
  model: {model}
  latitude: 45 deg
{ins}run: {{samples: {samples}, seed: 3, output_step: {step}}}
"""


def write(tmp_path, errors, *, duration="3000 s", model="single_axis", samples=4, step="10 s", ins="", name="p"):
    body = "\n".join(f"    {line}" for line in errors.strip().splitlines())
    f = tmp_path / f"{name}.yaml"
    f.write_text(BASE.format(errors=body, duration=duration, model=model, samples=samples, step=step, ins=ins))
    return load_profile(f)


# --- units: the standards' definitions ---------------------------------------------------------

def test_noise_units_follow_the_standards_definitions():
    # IEEE Std 952: N [deg/sqrt(h)]; the rate noise density sqrt(S) [deg/h/sqrt(Hz)] of the
    # two-sided PSD S = N^2: 1 deg/sqrt(h) = 60 deg/h/sqrt(Hz). K [deg/h/sqrt(h)]. SI by hand.
    assert to_si("1 deg/sqrt(h)", "angle_random_walk") == pytest.approx(DEG / 60.0, rel=1e-12)
    assert to_si("60 deg/h/sqrt(Hz)", "angle_random_walk") == pytest.approx(DEG / 60.0, rel=1e-12)
    assert to_si("1 deg/h/sqrt(h)", "rate_random_walk") == pytest.approx(DEG / 3600.0 / 60.0, rel=1e-12)
    assert to_si("1 deg/h^1.5", "rate_random_walk") == pytest.approx(DEG / 3600.0 / 60.0, rel=1e-12)
    assert to_si("100 ppm", "dimensionless") == pytest.approx(1e-4, rel=1e-12)
    assert to_si("20 arcsec", "angle") == pytest.approx(20 * DEG / 3600.0, rel=1e-12)
    assert to_si("0.01 deg/h", "angular_rate") == pytest.approx(0.01 * DEG / 3600.0, rel=1e-12)


def test_arw_in_either_unit_gives_the_allan_variance_n2_over_tau():
    # white rate noise of two-sided PSD N^2 sampled at dt has variance N^2 / dt per sample; its
    # Allan variance at tau = m dt is N^2 / tau: simulated here, apart from the code
    N = to_si("0.3 deg/h/sqrt(Hz)", "angle_random_walk")
    dt, m, n = 0.1, 10, 400_000
    y = np.random.default_rng(1).standard_normal(n) * N / math.sqrt(dt)
    ybar = y[: n // m * m].reshape(-1, m).mean(axis=1)
    avar = 0.5 * np.mean(np.diff(ybar) ** 2)
    assert avar == pytest.approx(N**2 / (m * dt), rel=0.02)  # 40,000 differences: 1 % sigma


# --- the platform against closed forms --------------------------------------------------------

def test_a_bias_moves_the_single_axis_platform_as_r_d_t_minus_sin_wt_over_w(tmp_path):
    # S'' + W^2 S = g d t from rest: S = R d (t - sin(W t) / W); the gyro has no unbalance
    d = 0.05 * DEG / 3600.0
    prof = write(tmp_path, "bias: 0.05 deg/h")
    m = simulate(prof, draw(prof, 0, 2)).metrics
    T = 3000.0
    expect = R * d * (T - math.sin(W * T) / W)
    assert m["ins.position_error_final"] == pytest.approx(expect, rel=1e-7)
    assert m["ins.position_error_peak"] == pytest.approx(expect, rel=1e-7)  # S' = R d (1 - cos) >= 0


def test_the_noise_covariances_grow_as_their_closed_forms(tmp_path):
    # the exact step's covariance propagated over the mission, against the closed forms of a
    # single-axis platform (psi' = e, S'' + W^2 S = g psi), each noise alone:
    #   ARW:  var psi = N^2 t,  var S = N^2 R^2 (3 t / 2 - 2 sin(Wt) / W + sin(2Wt) / (4 W)),
    #         var tilt = var(psi - S/R) = N^2 (t / 2 + sin(2Wt) / (4 W))
    #   RRW:  var psi = K^2 t^3 / 3
    #   GM:   var g = sigma^2 (stationary), var psi = 2 sigma^2 T (t - T (1 - e^{-t/T}))
    N, K, sig, T = 0.01 * DEG / 60, 0.02 * DEG / 3600 / 60, 0.01 * DEG / 3600, 400.0
    cases = {"arw": ("arw: 0.01 deg/sqrt(h)", None), "rrw": ("rrw: 0.02 deg/h/sqrt(h)", None),
             "gm": ("bias_instability: {sigma: 0.01 deg/h, correlation_time: 400 s}", None)}
    t_end, L = 3000.0, 10.0
    for key, (text, _) in cases.items():
        plan = nav_plan(write(tmp_path, text, name=key))
        d = plan.model.dim
        P = np.zeros((d, d))
        e = plan.errors
        for g in e.markov:
            P[g, g] = sig**2
        st = plan.steps[0]
        for _ in range(int(t_end / L)):
            P = st.Phi @ P @ st.Phi.T + st.Qd
        psi, S = 2, 0
        t = t_end
        if key == "arw":
            assert P[psi, psi] == pytest.approx(N**2 * t, rel=1e-9)
            var_s = N**2 * R**2 * (1.5 * t - 2 * math.sin(W * t) / W + math.sin(2 * W * t) / (4 * W))
            assert P[S, S] == pytest.approx(var_s, rel=1e-7)
            c = np.array([-1 / R, 0, 1])
            tilt = c @ P[:3, :3] @ c
            assert tilt == pytest.approx(N**2 * (t / 2 + math.sin(2 * W * t) / (4 * W)), rel=1e-6)
            a = e.angle[0]
            assert P[a, a] == pytest.approx(N**2 * t, rel=1e-9)  # the reading's angle walks as psi does
        elif key == "rrw":
            assert P[psi, psi] == pytest.approx(K**2 * t**3 / 3, rel=1e-9)
        else:
            g = e.markov[0]
            assert P[g, g] == pytest.approx(sig**2, rel=1e-9)
            assert P[psi, psi] == pytest.approx(2 * sig**2 * T * (t - T * (1 - math.exp(-t / T))), rel=1e-9)


def test_the_truths_arw_realisations_have_the_closed_form_variance(tmp_path):
    # Monte Carlo of the platform's truth (its own draws, not the covariance): the final
    # position error's mean square over 2,000 samples against the closed form above; its
    # relative standard error is sqrt(2 / 2000) = 3.2 %, the tolerance 4 of them
    N, t = 0.01 * DEG / 60, 3000.0
    prof = write(tmp_path, "arw: 0.01 deg/sqrt(h)", samples=2000)
    m = simulate(prof, draw(prof, 0, 2000)).metrics
    var_s = N**2 * R**2 * (1.5 * t - 2 * math.sin(W * t) / W + math.sin(2 * W * t) / (4 * W))
    assert np.mean(m["ins.position_error_final"] ** 2) == pytest.approx(var_s, rel=4 * math.sqrt(2 / 2000))


def test_the_bias_instability_starts_stationary_in_the_truth(tmp_path):
    # the Gauss-Markov state drawn at t = 0 with its stationary sigma: over 4,000 samples the
    # platform's first-interval drift, psi(L) / L ~ g(0), has variance sigma^2 within 4 standard
    # errors (sqrt(2/4000) = 2.2 %) plus the walk over L = 1 s (1 - e^{-L/T} ~ 0.25 %)
    sig, n = 0.01 * DEG / 3600, 4000
    prof = write(tmp_path, "bias_instability: {sigma: 0.01 deg/h, correlation_time: 400 s}", samples=n,
                 duration="20 s", step="1 s")
    b = simulate(prof, draw(prof, 0, n), histories=True)
    psi = b.nav.histories["x"][:, 1, 2]
    assert np.var(psi / 1.0) == pytest.approx(sig**2, rel=4 * math.sqrt(2 / n))


def test_scale_factor_and_misalignment_on_earth_rate_against_an_independent_integration(tmp_path):
    # two_axis at 45 deg, the case X axis east: the Y (north) axis sees Omega cos L, the spin
    # axis (up) Omega sin L, X (east) nothing. A 200 ppm scale factor drifts Y by 200e-6 Omega
    # cos L; a 30 arcsec misalignment of X toward Y and toward Z drifts X by 30" (Omega cos L +
    # Omega sin L), of Y toward X and Z drifts Y by 30" (0 + Omega sin L). The 9-state platform
    # integrated by scipy from those drifts.
    sf, mis, lat = 200e-6, 30 * DEG / 3600, 45 * DEG
    prof = write(tmp_path, "scale_factor: 200 ppm\nmisalignment: 30 arcsec", model="two_axis", step="10 s")
    m = simulate(prof, draw(prof, 0, 1)).metrics
    drift_x = mis * EARTH_RATE * (math.cos(lat) + math.sin(lat))  # about east
    drift_y = sf * EARTH_RATE * math.cos(lat) + mis * EARTH_RATE * math.sin(lat)  # about north
    model = two_axis_model(G0, R, lat, True)
    u = np.array([drift_y, drift_x])  # (north, east)
    sol = solve_ivp(lambda t, x: model.F @ x + model.G @ u, (0, 3000.0), np.zeros(9), rtol=1e-11, atol=1e-12)
    rN, rE = sol.y[0, -1], sol.y[1, -1]
    assert m["ins.position_error_final_north"][0] == pytest.approx(abs(rN), rel=1e-6)
    assert m["ins.position_error_final_east"][0] == pytest.approx(abs(rE), rel=1e-6)


def test_a_single_axis_platform_does_not_turn_so_scale_factor_and_misalignment_do_nothing(tmp_path):
    prof = write(tmp_path, "scale_factor: 500 ppm\nmisalignment: {dist: normal, mean: 0 arcsec, sd: 60 arcsec}")
    m = simulate(prof, draw(prof, 0, 3)).metrics
    assert np.all(m["ins.position_error_final"] == 0.0)


def test_the_displacement_gyro_read_open_loop_offsets_the_tilt_by_its_drifting_angle(tmp_path):
    # open loop, displacement mode: a bias d makes the reading's angle d t, which offsets the
    # tilt (u_d): v' = g (psi + d t) - W^2 S with psi = 0, the same S as the rate platform's
    d = 0.05 * DEG / 3600.0
    text = BASE.replace("mode: rate", "mode: displacement")
    f = tmp_path / "disp.yaml"
    f.write_text(text.format(errors="    bias: 0.05 deg/h", duration="3000 s", model="single_axis", samples=2,
                             step="10 s", ins="  platform_loop: open\n"))
    prof = load_profile(f)
    m = simulate(prof, draw(prof, 0, 2)).metrics
    T = 3000.0
    assert m["ins.position_error_final"] == pytest.approx(R * d * (T - math.sin(W * T) / W), rel=1e-7)
    # the tilt against the vertical, phi = psi - S/R + u_d, peaks where d t - S/R does
    t = np.linspace(0, T, 30001)
    assert m["ins.tilt_peak"] == pytest.approx(np.max(np.abs(d * t - d * (t - np.sin(W * t) / W))), rel=1e-4)


# --- the filter carries the terms as its states ----------------------------------------------------

AIDED = """\
name: aided with error terms
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.2 um}
  errors:
    bias: {dist: normal, mean: 0.01 deg/h, sd: 0.02 deg/h}
    turn_on_bias: 0.01 deg/h
    arw: 0.005 deg/sqrt(h)
    bias_instability: {sigma: 0.01 deg/h, correlation_time: 600 s}
    rrw: 0.05 deg/h/sqrt(h)
    scale_factor: {dist: normal, mean: 0 ppm, sd: 100 ppm}
    misalignment: {dist: normal, mean: 0 arcsec, sd: 30 arcsec}
motion:
  duration: 40 min
  segments:
    - {until: 5 min, a_z: 1 g}
    - {until: 8 min, a_z: 1.15 g, a_x: 0.25 g, ramp: 10 s}
    - {until: 40 min, a_z: 1 g, ramp: 10 s}
ins:
  model: two_axis
  latitude: 52 deg
  initial_tilt: {dist: normal, mean: 0 rad, sd: 10 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 30 ug}
  accelerometer_noise: 10 ug/sqrt(Hz)
  accelerometer_scale_factor: {dist: normal, mean: 50 ppm, sd: 300 ppm}
  accelerometer_misalignment: {dist: normal, mean: 0 arcsec, sd: 30 arcsec}
  aiding:
    position_fix: {every: 60 s, sigma: 10 m}
    outages:
      - {start: 15 min, end: 25 min}
run: {samples: 400, seed: 5, output_step: 5 s}
"""


@pytest.mark.slow
def test_the_filter_with_the_error_terms_as_states_stays_consistent(tmp_path):
    from oscbudget.montecarlo.run import run_budget

    f = tmp_path / "aided.yaml"
    f.write_text(AIDED)
    res = run_budget(load_profile(f))
    c = res.consistency
    assert c["samples"] == 400
    assert c["consistent"], c
    plan = nav_plan(load_profile(f))
    e = plan.errors
    names = plan.model.names
    assert [names[i] for i in (e.const[0], e.markov[1], e.walk[0], e.angle[1])] == [
        "gyro_bias_x", "gyro_markov_y", "gyro_walk_x", "gyro_angle_y"]
    assert names[e.first - 1] == "b_E" and len(names) == 9 + 8
    assert c["filter"]["states"][-4:] == ["accelerometer_scale_factor_0", "accelerometer_misalignment_0",
                                          "accelerometer_scale_factor_1", "accelerometer_misalignment_1"]
    # the unaided truth against the filter's unaided covariance, per state: RMS over sigma ~ 1
    assert all(0.85 < v < 1.15 for v in c["unaided_mc_rms_over_sigma"].values()), c


@pytest.mark.slow
def test_the_consistency_test_fails_when_the_truths_gyro_noise_is_larger_than_the_filters(tmp_path, monkeypatch):
    # the same run with the truth's gyro noises doubled behind the filter's back: it must fail
    from oscbudget.montecarlo.run import run_budget
    from oscbudget.navigation import flight

    real = flight._switched

    def louder(samples, p, acc, noise):
        out = real(samples, p, acc, noise)
        r_a = p.sources[0][3] if p.sources[0][0] == "accelerometer_noise" else 0
        out[:, :, r_a:] *= 2.0
        return out

    monkeypatch.setattr(flight, "_switched", louder)
    f = tmp_path / "aided.yaml"
    f.write_text(AIDED)
    c = run_budget(load_profile(f)).consistency
    assert not c["consistent"], c


# --- bad values: the key, the line, what was expected ---------------------------------------------

@pytest.mark.parametrize("errors, key, words", [
    ("arw: -0.01 deg/sqrt(h)", "gyro.errors.arw", "must be >= 0"),
    ("arw: 0.01 deg/h", "gyro.errors.arw", "expected angle random walk"),
    ("rrw: 0.3 deg/h/sqrt(Hz)", "gyro.errors.rrw", "expected rate random walk"),
    ("bias: 3 um", "gyro.errors.bias", "expected angular rate"),
    ("bias_instability: {sigma: 0.01 deg/h, correlation_time: 0 s}", "gyro.errors.bias_instability.correlation_time",
     "must be > 0"),
    ("bias_instability: {sigma: 0.01 deg/h}", "gyro.errors.bias_instability.correlation_time", "required"),
    ("turn_on_bias: -0.01 deg/h", "gyro.errors.turn_on_bias", ">= 0"),
    ("quantisation: {dist: normal, mean: 0 arcsec, sd: 1 arcsec}", "gyro.errors.quantisation", "fixed value"),
    ("scale_factor: 100 ppm/s", "gyro.errors.scale_factor", "expected dimensionless"),
    ("arw: {dist: normal, mean: 0.01 deg/sqrt(h), sd: 0.01 deg/sqrt(h)}", "gyro.errors.arw", "lies at or below"),
    ("bias_drift: 1 deg/h", "gyro.errors.bias_drift", "unknown key"),
    ("arw: 1e30 deg/sqrt(h)", "gyro.errors.arw", "must be <= 1000 deg/sqrt(h)"),  # the covariances would overflow
    ("bias_instability: {sigma: 0.01 deg/h, correlation_time: 0.5 s}", "gyro.errors.bias_instability.correlation_time",
     "give it as gyro.errors.arw"),  # shorter than the 1 s step: white noise
])
def test_bad_values_name_the_key_the_line_and_what_was_expected(tmp_path, errors, key, words):
    body = "\n".join(f"    {line}" for line in errors.splitlines())
    f = tmp_path / "bad.yaml"
    f.write_text(BASE.format(errors=body, duration="600 s", model="single_axis", samples=2, step="1 s", ins=""))
    _, problems = read_profile(f)
    hit = [p for p in problems if p.path == key]
    assert hit, problems
    assert hit[0].line == 7 and words in hit[0].message, hit


def test_blocks_do_not_change_a_samples_numbers(tmp_path):
    # each sample's gyro noises come from its own stream: 6 samples in one block or in two
    # give the same bits, and a sample's noises do not depend on the others'
    text = "bias: {dist: normal, mean: 0 deg/h, sd: 0.01 deg/h}\narw: 0.01 deg/sqrt(h)\nrrw: 0.01 deg/h/sqrt(h)\n" \
           "bias_instability: {sigma: 0.01 deg/h, correlation_time: 100 s}\nquantisation: 1 arcsec"
    prof = write(tmp_path, text, model="two_axis", samples=6)
    plan = nav_plan(prof)
    whole = simulate(prof, draw(prof, 0, 6), plan=plan, reading=True)
    parts = [simulate(prof, draw(prof, a, b), plan=plan, reading=True) for a, b in ((0, 2), (2, 6))]
    for k, v in whole.metrics.items():
        assert np.array_equal(v, np.concatenate([p.metrics[k] for p in parts])), k
    assert np.array_equal(whole.nav.reading, np.concatenate([p.nav.reading for p in parts]))


# --- the accelerometers' scale factor and misalignment ---------------------------------------------

ACCEL = """\
name: accelerometer terms
gyro: {{preset: OG1, mode: rate, x_c: 0 um}}
motion:
  duration: 3000 s
  segments:
    - {{until: 600 s, a_z: 1 g}}
    - {{until: 1500 s, a_z: 1.2 g, a_x: 0.5 g, a_y: -0.3 g}}
    - {{until: 3000 s, a_z: 1 g}}
ins:
  model: {model}
  latitude: 40 deg
  gyro_x_axis: {mount}
  accelerometer_scale_factor: 200 ppm
  accelerometer_misalignment: 30 arcsec
run: {{samples: 2, output_step: 10 s}}
"""


def test_the_accelerometer_terms_move_the_single_axis_platform_as_the_closed_form(tmp_path):
    # the accelerometer along the case's X axis: dv' = k a_x + m a_z, piecewise constant; each
    # piece [t1, t2] of level d moves S(T) by d / W^2 (cos W(T - t2) - cos W(T - t1))
    f = tmp_path / "a.yaml"
    f.write_text(ACCEL.format(model="single_axis", mount="east").replace("  latitude: 40 deg\n  gyro_x_axis: east\n", ""))
    prof = load_profile(f)
    m = simulate(prof, draw(prof, 0, 2)).metrics
    k, mis, T = 200e-6, 30 * DEG / 3600, 3000.0
    S = 0.0
    for t1, t2, ax, az in ((0, 600, 0, 1), (600, 1500, 0.5, 1.2), (1500, 3000, 0, 1)):
        d = (k * ax + mis * az) * G0
        S += d / W**2 * (math.cos(W * (T - t2)) - math.cos(W * (T - t1)))
    assert m["ins.position_error_final"] == pytest.approx(abs(S), rel=1e-8)


def test_the_accelerometer_terms_on_two_axes_against_an_independent_integration(tmp_path):
    # two_axis with the case's X axis north (Y west): the north accelerometer reads a_x, the
    # east one -a_y; each tilted toward the vertical. The 9-state platform integrated by scipy
    f = tmp_path / "a.yaml"
    f.write_text(ACCEL.format(model="two_axis", mount="north"))
    prof = load_profile(f)
    m = simulate(prof, draw(prof, 0, 1)).metrics
    k, mis = 200e-6, 30 * DEG / 3600
    model = two_axis_model(G0, R, 40 * DEG, True)

    def force(t):
        return (0.5 * G0, -0.3 * G0, 1.2 * G0) if 600 <= t < 1500 else (0.0, 0.0, G0)

    def rhs(t, x):
        ax, ay, az = force(t)
        dx = model.F @ x
        dx[2] += k * ax + mis * az  # north: a_x
        dx[3] += k * -ay + mis * az  # east: -a_y
        return dx

    x = np.zeros(9)
    for a, b in ((0, 600), (600, 1500), (1500, 3000)):
        x = solve_ivp(rhs, (a, b), x, rtol=1e-11, atol=1e-10, max_step=20.0).y[:, -1]
    assert m["ins.position_error_final_north"][0] == pytest.approx(abs(x[0]), rel=1e-6)
    assert m["ins.position_error_final_east"][0] == pytest.approx(abs(x[1]), rel=1e-6)


@pytest.mark.parametrize("line, key, words", [
    ("  accelerometer_scale_factor: 100 ppm/s", "ins.accelerometer_scale_factor", "expected dimensionless"),
    ("  accelerometer_misalignment: 3 um", "ins.accelerometer_misalignment", "expected angle"),
])
def test_bad_accelerometer_values_name_the_key_and_line(tmp_path, line, key, words):
    text = ACCEL.format(model="single_axis", mount="east").replace("  accelerometer_scale_factor: 200 ppm\n", "")
    text = text.replace("  accelerometer_misalignment: 30 arcsec\n", "")
    text = text.replace("  model: single_axis\n", "  model: single_axis\n" + line + "\n")
    text = text.replace("  latitude: 40 deg\n  gyro_x_axis: east\n", "")
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    _, problems = read_profile(f)
    hit = [p for p in problems if p.path == key]
    assert hit and hit[0].line == 11 and words in hit[0].message, problems


def test_a_rate_table_profile_refuses_the_scale_factor_it_could_not_apply(tmp_path):
    # the scale factor acts on the platform's steady rate; a table turning the case would need
    # it on the table's rate, which is not modelled: refused with the key and line, not ignored
    import shutil
    from pathlib import Path

    data = Path(__file__).resolve().parents[1] / "data"
    shutil.copy(data / "turn_rates.csv", tmp_path / "turn_rates.csv")
    text = (data / "rate_table.yaml").read_text()
    f = tmp_path / "table.yaml"
    f.write_text(text.replace("  damping_ratio:", "  errors:\n    arw: 0.01 deg/sqrt(h)\n    scale_factor: 100 ppm\n"
                                                  "  damping_ratio:"))
    _, problems = read_profile(f)
    assert [p.path for p in problems] == ["gyro.errors.scale_factor"] and problems[0].line == 10, problems
    f.write_text(text.replace("  damping_ratio:", "  errors:\n    arw: 0.01 deg/sqrt(h)\n  damping_ratio:"))
    assert read_profile(f)[1] == []  # the noise alone is fine on a table


def test_the_force_moments_are_exact_against_quadrature():
    # mission.force_moments against scipy's quad of (L - tau)^n / n! f, with the piece boundaries
    # (ramps and segment ends inside output intervals) given to quad; 1e-9 relative
    from math import factorial
    from pathlib import Path

    from scipy.integrate import quad

    from oscbudget.sampling.mission import force_moments, mission_arrays

    root = Path(__file__).resolve().parents[2] / "profiles"
    # the navigator's mission is the same for every sample (one row); fighter-climb's levels
    # and times are dispersed (a row per sample)
    cases = (("og3-navigator.yaml", 7.0, (0, 42, 43, 68, 69, 430, 454)),
             ("fighter-climb.yaml", 0.7, (1, 85, 86, 142, 143, 600)))
    for name, step, ks in cases:
        prof = load_profile(root / name)
        m = mission_arrays(prof.motion, draw(prof, 0, 2), prof.source)
        T = prof.motion.duration
        t = np.arange(0, T + 1e-9, step)
        t = np.append(t, T) if t[-1] < T else t
        fm = force_moments(m, t, 5)
        assert fm.shape[0] == (1 if name.startswith("og3") else 2)
        tp, lev = m.tp[1], m.lev[1]

        def f(x, c, tp=tp, lev=lev):
            i = int(np.clip(np.searchsorted(tp, x, side="right") - 1, 0, lev.shape[0] - 1))
            a, b = {0: (2, 3), 1: (4, 5), 2: (0, 1)}[c]
            return lev[i, a] + lev[i, b] * (x - tp[i])

        for k in (*ks, t.size - 2):
            L = t[k + 1] - t[k]
            inner = [x - t[k] for x in tp if t[k] < x < t[k + 1]] or None
            for n in (0, 1, 4):
                for c in (0, 1, 2):
                    def kernel(u, L=L, n=n, t0=t[k], c=c):
                        return (L - u) ** n / factorial(n) * f(t0 + u, c)

                    want = quad(kernel, 0, L, points=inner, limit=200)[0]
                    assert fm[-1, k, n, c] == pytest.approx(want, rel=1e-9, abs=1e-12), (name, k, n, c)
