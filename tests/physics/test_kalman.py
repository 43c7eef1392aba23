"""Kalman aiding (ins.kalman, navigation): consistency on a case built to be consistent,
detection of a mis-tuned filter, the vectorised estimate against filterpy run per sample,
the aided error against the fix accuracy, and reproducibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from oscbudget.config.profile import load_profile
from oscbudget.ins.linear import gyro_inputs
from oscbudget.montecarlo.run import nav_plan, run_budget, simulate
from oscbudget.navigation.consistency import block_totals, check_sums, consistency, epoch_band
from oscbudget.navigation.flight import _draws
from oscbudget.sampling import draw

BASE = """\
name: aided consistency case
gyro:
  preset: OG3
  mode: {mode}
  x_c: {{dist: normal, mean: 3 um, sd: 1 um}}
  z_c: {{dist: normal, mean: 0 um, sd: 0.3 um}}
motion:
  duration: {duration}
  segments:
    - {{until: 60 s, a_z: 1 g}}
    - {{until: 120 s, a_z: 3 g, a_x: 0.5 g, ramp: 2 s}}
    - {{until: {duration}, a_z: 1 g, a_y: 0.2 g, ramp: 2 s}}
ins:
  model: {model}
  latitude: 45 deg
  initial_tilt: {{dist: normal, mean: 0 rad, sd: {tilt}}}
  accelerometer_bias: {{dist: normal, mean: 10 ug, sd: 50 ug}}
  accelerometer_noise: 20 ug/sqrt(Hz)
  aiding:
    position_fix: {{every: 60 s, sigma: 10 m}}
{extra}run: {{samples: {samples}, seed: 11, output_step: {step}}}
"""


def write(tmp_path, name="p.yaml", *, mode="rate", duration="30 min", model="two_axis", tilt="20 urad",  # noqa: PLR0913  (one per YAML key the template fills)
          samples=400, step="2 s", extra="    outages: [{start: 600 s, end: 900 s}]\n"):
    path = tmp_path / name
    path.write_text(BASE.format(mode=mode, duration=duration, model=model, tilt=tilt, samples=samples, step=step,
                                extra=extra))
    return load_profile(path)


@pytest.mark.parametrize("mode,model", [("rate", "two_axis"), ("displacement", "two_axis"), ("rate", "single_axis")])
def test_filter_is_consistent_where_its_model_is_exact(tmp_path, mode, model):
    # every dispersed input enters linearly (x_c, z_c, tilt, bias; white accelerometer noise,
    # white fix noise), so the filter is exact: mean NEES inside its 95 % bounds over 400
    # samples and the Monte-Carlo RMS within 10 % (4 standard errors) of the filter's sigma
    prof = write(tmp_path, mode=mode, model=model)
    res = run_budget(prof)
    c = res.consistency
    assert c["assessed"] and c["samples"] == 400
    assert c["dof"] == (6 if model == "two_axis" else 3)
    lo, hi = c["nees_bounds"]
    assert lo <= c["nees_mean"] <= hi, c
    assert c["consistent"]
    for ratios in (c["mc_rms_over_sigma"], c["unaided_mc_rms_over_sigma"]):
        assert all(abs(v - 1) < 0.1 for v in ratios.values()), ratios


def test_a_mistuned_filter_is_reported_inconsistent(tmp_path):
    # the filter is told the initial tilt has sd 20 urad; the truth has 60 urad
    told = write(tmp_path, "told.yaml")
    truth = write(tmp_path, "truth.yaml", tilt="60 urad")
    plan = nav_plan(told)
    s = draw(truth, 0, 400)
    b = simulate(truth, s, plan=plan)
    sums = check_sums(b.nav.nees, b.nav.nse, b.nav.nse_free)
    c = consistency(plan, block_totals(sums), len(s))
    assert c["nees_mean"] > 1.5 * c["nees_bounds"][1]
    assert not c["consistent"]
    assert c["mc_rms_over_sigma"]["psi_E"] > 1.5


def test_vectorised_estimate_equals_filterpy_per_sample(tmp_path):
    # the compiled pass with the shared gain against filterpy's KalmanFilter run per sample
    # on the same measurements (position and velocity fixes, an outage): the estimates (the
    # covariance is filterpy's own in both, and is checked apart, by batch conditioning)
    prof = write(tmp_path, samples=3, extra="    velocity_fix: {every: 120 s, sigma: 0.05 m/s}\n"
                                            "    outages: [{start: 600 s, end: 900 s}]\n")
    plan = nav_plan(prof)
    s = draw(prof, 0, 3)
    b = simulate(prof, s, plan=plan, histories=True)
    d, fa = plan.design, plan.filter_arrays
    x_truth = b.nav.histories["x"]
    _, fz, _, _ = _draws(s, plan)
    updates = 0
    for i in range(3):
        kf = KalmanFilter(dim_x=d.dim, dim_z=2)
        kf.x = d.x0[:, None].copy()
        kf.P = d.P0.copy()
        for k in range(d.Phi.shape[0]):
            kf.predict(u=d.c[k][:, None], B=np.eye(d.dim), F=d.Phi[k], Q=d.Q[k])
            m = fa.ngain[k + 1]
            if m:
                rows = fa.grow[k + 1, :m]
                z = x_truth[i, k + 1, rows] + fa.gsig[k + 1, :m] * fz[i, fa.gdraw[k + 1, :m]]
                H = np.eye(d.dim)[rows]
                kf.dim_z = m
                kf.update(z[:, None], R=np.diag(fa.gsig[k + 1, :m] ** 2), H=H)
                updates += 1
            np.testing.assert_allclose(kf.x[:, 0], b.nav.histories["xhat"][i, k + 1], rtol=1e-9,
                                       atol=1e-9 * np.abs(kf.x).max())
    # 30 position fixes less the 6 in the outage (600 to 900 s, both ends included), at 12 of
    # them a velocity fix too (15 less 600, 720 and 840 s)
    assert updates == 3 * 24
    assert np.sum(fa.ngain == 4) == 12



def _batch_posterior(d, epochs):
    """The filter's covariance by another route than its recursion (and filterpy's): the
    unconditional covariance of the state, propagated alone, conditioned at once on every
    fix taken so far, P_k = Sigma_k - C_k S^-1 C_k^T, with C_k = Cov(x_k, z) and S = Cov(z)
    built as the fixes come (Cov(z_new, z_old) = H Cov(x_k, z_old))."""
    D = d.dim
    Sigma, C, S = d.P0.copy(), np.zeros((D, 0)), np.zeros((0, 0))
    out = {}
    for k in range(d.Phi.shape[0]):
        Sigma = d.Phi[k] @ Sigma @ d.Phi[k].T + d.Q[k]
        C = d.Phi[k] @ C
        rows = [(r, f.sigma) for f in d.fixes if f.taken[k + 1] for r in f.rows]
        if rows:
            H = np.eye(D)[[r for r, _ in rows]]
            cross = H @ C
            S = np.block([[S, cross.T], [cross, H @ Sigma @ H.T + np.diag([sg * sg for _, sg in rows])]])
            C = np.hstack([C, Sigma @ H.T])
        if k + 1 in epochs:
            out[k + 1] = Sigma - C @ np.linalg.solve(S, C.T)
    return out


def test_the_filter_covariance_is_the_batch_posterior(tmp_path):
    # at a fix before the outage, inside it, at the first fix after it and at the end: the
    # recursion's P against the batch conditioning (1e-7 of the largest element: S holds up to
    # 48 fixes, condition number ~1e6)
    prof = write(tmp_path, samples=3, extra="    velocity_fix: {every: 120 s, sigma: 0.05 m/s}\n"
                                            "    outages: [{start: 600 s, end: 900 s}]\n")
    plan = nav_plan(prof)
    t = plan.t
    epochs = {int(np.searchsorted(t, x)) for x in (300.0, 750.0, 960.0)} | {t.size - 1}
    batch = _batch_posterior(plan.design, epochs)
    for k in sorted(epochs):
        P = plan.cov.P[k]
        np.testing.assert_allclose(P, batch[k], rtol=0, atol=1e-7 * np.abs(P).max(), err_msg=f"t = {t[k]} s")


def test_aided_error_settles_within_the_fix_accuracy(tmp_path):
    prof = write(tmp_path, duration="40 min", samples=300)
    plan = nav_plan(prof)
    b = simulate(prof, draw(prof, 0, 300), plan=plan, histories=True)
    t = plan.t
    P = plan.cov.P
    pos = list(plan.model.pos)
    sigma_fix = 10.0
    # after the outage (600 - 900 s) the filter settles again: the covariance below the
    # fix's variance at the fix epochs of the last 10 minutes, and the Monte-Carlo RMS of the
    # aided error there within 10 % of it
    late = np.flatnonzero(plan.design.fixes[0].taken & (t >= t[-1] - 600))
    sd = np.sqrt(np.stack([np.diag(P[k])[pos] for k in late]))
    assert np.all(sd < sigma_fix)
    err = b.nav.histories["x"][:, late][:, :, pos] - b.nav.histories["xhat"][:, late][:, :, pos]
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < 1.1 * sigma_fix)
    assert np.all(np.abs(rms / sd - 1) < 0.15)
    # inside the outage the error grows, and the unaided error is far larger
    before, end = np.searchsorted(t, 600.0), np.searchsorted(t, 900.0)
    assert np.all(np.diag(P[end])[pos] > 2 * np.diag(P[before])[pos])
    assert np.median(b.metrics["ins.position_error_final"]) > 10 * np.median(b.metrics["nav.aided_position_error_final"])


def test_navigated_runs_do_not_depend_on_chunking(tmp_path):
    prof = write(tmp_path, samples=40, duration="10 min")
    a = run_budget(prof, chunk=7)
    b = run_budget(prof, chunk=64)
    assert a.metrics.keys() == b.metrics.keys()
    for k in a.metrics:
        assert np.array_equal(a.metrics[k], b.metrics[k]), k
    assert a.consistency == b.consistency


def test_outage_does_not_change_the_other_fixes_noise(tmp_path):
    # every scheduled fix draws its noise, taken or not: an outage changes nothing before it
    with_out = write(tmp_path, "a.yaml", samples=5, duration="20 min")
    without = write(tmp_path, "b.yaml", samples=5, duration="20 min", extra="")
    h = [simulate(p, draw(p, 0, 5), histories=True).nav.histories for p in (with_out, without)]
    k = np.searchsorted(h[0]["t"], 599.0)
    assert np.array_equal(h[0]["xhat"][:, :k], h[1]["xhat"][:, :k])
    assert not np.allclose(h[0]["xhat"][:, -1], h[1]["xhat"][:, -1])


@pytest.mark.slow
def test_ode_tier_flies_the_same_navigation(tmp_path):
    # the two-axis and aided metrics of the ODE tier against the analytic tier's on the same
    # samples: the gyro tiers agree to 2e-3 of a metric, so must the platform they drive
    prof = write(tmp_path, samples=16, duration="5 min", step="1 s", extra="")
    ode = dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))
    plan = nav_plan(prof)
    s = draw(prof, 0, 16)
    a = simulate(prof, s, plan=plan).metrics
    o = simulate(ode, s, plan=plan).metrics
    for k in ("ins.position_error_final", "ins.velocity_error_peak", "nav.aided_position_error_final",
              "nav.aided_position_error_peak"):
        np.testing.assert_allclose(o[k], a[k], rtol=2e-3, err_msg=k)


def test_epoch_band_holds_its_false_alarm_rate_for_correlated_epochs():
    """The band's oracle is a simulation of a consistent filter's per-epoch NEES: a Gaussian
    AR(1) series of the ensemble mean's deviation (lag correlation rho), inside its bounds
    when |z| < 1.96 (95 %). Over 2000 runs the verdict fails a consistent filter at most
    5 % of the time (nominal 2.5 %; the effective-size correction is an approximation), for
    independent and for strongly correlated epochs; and the band for independent epochs is
    the binomial's."""
    rng = np.random.default_rng(4)
    E = 120
    for rho in (0.0, 0.9):
        fails = 0
        for _ in range(2000):
            z = np.empty(E)
            z[0] = rng.standard_normal()
            for k in range(1, E):
                z[k] = rho * z[k - 1] + np.sqrt(1 - rho**2) * rng.standard_normal()
            band, e_eff = epoch_band(6.0 + 0.1 * z, 0.95)
            fails += np.mean(np.abs(z) < 1.96) < band[0]
        assert fails / 2000 <= 0.05, (rho, fails)
    from scipy import stats
    band, e_eff = epoch_band(rng.standard_normal(2000), 0.95)
    assert e_eff > 1800
    assert band[0] == pytest.approx(stats.binom.ppf(0.025, 2000, 0.95) / 2000, abs=2e-3)


PRODUCT = """\
name: an input that multiplies x_c, with E[x_c] = 0
gyro:
  preset: OG3
  mode: displacement
  x_c: {{dist: normal, mean: 0 um, sd: 3 um}}
  z_c: 0 um
  spin_phase: 0 deg
motion:
  duration: 30 min
  start: steady
  segments:
    - {{until: 10 min, a_z: 1 g}}
    - {{until: 30 min, a_z: {level}}}
ins:
  model: two_axis
  latitude: 45 deg
  initial_tilt: {{dist: normal, mean: 0 rad, sd: 1 urad}}
  accelerometer_bias: {{dist: normal, mean: 0 ug, sd: 1 ug}}
  accelerometer_noise: 2 ug/sqrt(Hz)
  aiding:
    position_fix: {{every: 60 s, sigma: 2 m}}
run: {{samples: 600, seed: 3, output_step: 2 s}}
"""


def test_the_pilot_model_carries_an_input_that_multiplies_x_c(tmp_path):
    """The servoed platform keeps phi_0 x_c (a_z - 1 g) after the step at 10 min: linear in
    x_c, whose mean is 0, times the dispersed level. A slope per input at the others' means
    (the old secant model) gives the level none and sees only var(x_c) E[a_z - 1 g]^2: a
    filter told that (the level fixed at its mean) carries 9 / (9 + 4) of the gyro's error
    variance. The oracle is the Monte-Carlo truth itself: the variance of the gyro's input
    over 2000 samples against the filter's model of it (the pilot's components), to 10 %
    (a variance's relative sd over 2000 samples is sqrt(2 / 2000) = 3 %, the product's
    kurtosis about doubling it; the told model's 9/13 is 31 % off). The filter with the
    pilot model is consistent (per epoch) over 600 samples."""
    p = tmp_path / "truth.yaml"
    p.write_text(PRODUCT.format(level="{dist: normal, mean: 4 g, sd: 2 g}"))
    truth = load_profile(p)
    q = tmp_path / "told.yaml"
    q.write_text(PRODUCT.format(level="4 g"))
    told = load_profile(q)
    s = draw(truth, 0, 600)
    plan = nav_plan(truth)
    # the error is x_c (a_z - 1 g) times one history: one component, whose coefficient has the
    # product's variance
    assert plan.pilot["inputs"] == ["gyro.x_c", "motion.segments[1].a_z"] and plan.components == 1
    # the truth's gyro input over 2000 samples (the gyro tier alone)
    g = simulate(truth, draw(truth, 0, 2000), moments=True, navigate=False).histories.w_moments
    u = gyro_inputs(g, 2)[:, :, 0]  # m_0 per interval, (n, K, n_u)
    mc = np.sum(np.var(u, axis=0))  # the servo's drift is a pulse at the step: its integral, phi_0 x_c da
    for pl, share in ((plan, 1.0), (nav_plan(told), 9 / 13)):
        model = np.sum(np.square(pl.gyro_model[1][:, :, 0]))
        assert model / mc == pytest.approx(share, rel=0.1), (share, model / mc)
    b = simulate(truth, s, plan=plan)
    sums = check_sums(b.nav.nees, b.nav.nse, b.nav.nse_free)
    c = consistency(plan, block_totals(sums), len(s))
    assert c["consistent"], c


def test_the_aided_example_profile_passes_the_consistency_test():
    """profiles/transport-aided.yaml (a servoed OG3 rate gyro, two hours, a 20-minute outage)
    over 400 samples: consistent by the test over samples, its pilot carrying both offsets and
    the spin phase."""
    from pathlib import Path

    from oscbudget.montecarlo.run import with_overrides

    prof = with_overrides(load_profile(Path(__file__).resolve().parents[2] / "profiles" / "transport-aided.yaml"),
                          samples=400)
    c = run_budget(prof).consistency
    assert c["consistent"], c
    # x_c's step response turns with the spin phase (x_c cos and x_c sin of it: two
    # components), z_c's drift does not (one)
    assert c["filter"]["pilot"]["inputs"] == ["gyro.x_c", "gyro.z_c", "gyro.spin_phase"]
    assert c["filter"]["pilot"]["components"] == 3
    assert all(abs(v - 1) < 0.1 for v in c["mc_rms_over_sigma"].values()), c["mc_rms_over_sigma"]
