"""Kalman aiding (ins.kalman, navigation): consistency on a case built to be consistent,
detection of a mis-tuned filter, the vectorised estimate against filterpy run per sample,
the aided error against the fix accuracy, and reproducibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from oscbudget import navigation
from oscbudget.budget import nav_plan, run_budget, simulate
from oscbudget.config.profile import load_profile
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


def write(tmp_path, name="p.yaml", *, mode="rate", duration="30 min", model="two_axis", tilt="20 urad",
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
    sums = navigation.check_sums(b.nav.nees, b.nav.nse, b.nav.nse_free)
    c = navigation.consistency(plan, {k: v.sum(axis=0) for k, v in sums.items()}, len(s))
    assert c["nees_mean"] > 1.5 * c["nees_bounds"][1]
    assert not c["consistent"]
    assert c["mc_rms_over_sigma"]["psi_E"] > 1.5


def test_vectorised_estimate_equals_filterpy_per_sample(tmp_path):
    # the compiled pass with the shared gain against filterpy's KalmanFilter run per sample
    # on the same measurements (position and velocity fixes, an outage)
    prof = write(tmp_path, samples=3, extra="    velocity_fix: {every: 120 s, sigma: 0.05 m/s}\n"
                                            "    outages: [{start: 600 s, end: 900 s}]\n")
    plan = nav_plan(prof)
    s = draw(prof, 0, 3)
    b = simulate(prof, s, plan=plan, histories=True)
    d, fa = plan.design, plan.filter_arrays
    x_truth = b.nav.histories["x"]
    _, fz = navigation._draws(prof, s, plan)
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
            np.testing.assert_allclose(kf.P, plan.cov.P[k + 1], rtol=1e-9, atol=1e-12 * np.abs(kf.P).max())
    # 30 position fixes less the 6 in the outage (600 to 900 s, both ends included), at 12 of
    # them a velocity fix too (15 less 600, 720 and 840 s)
    assert updates == 3 * 24
    assert np.sum(fa.ngain == 4) == 12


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
