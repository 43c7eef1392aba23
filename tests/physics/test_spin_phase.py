"""The spin phase: the rotor's angle at t = 0, drawn per sample (gyro.spin_phase).

Oracles: DOP853 on the hinge equation with the rotor at omega t + psi0, demodulated against
the same reference by scipy's lsim (apart from the analytic tier); the ODE tier; and two laws
of the physics: a steady reading does not depend on where the rotor was at t = 0 (the
forcing's e^{i psi0} and the reference's e^{-i psi0} cancel), and moving an event by a time
d is moving the rotor's angle at it by omega d."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile, run_one
from scipy import stats
from scipy.integrate import solve_ivp
from test_analytic import _demodulate

from oscbudget.config import load_profile
from oscbudget.gyro.demod import DROP
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import draw


def _ode(prof):
    return dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))


def _with_phase(g, psi0):
    return dataclasses.replace(g, spin_phase=psi0)


@pytest.mark.parametrize("psi0", [1.1, 4.0])
def test_the_analytic_tier_turns_the_rotor_and_its_reference_by_the_spin_phase(psi0):
    # from rest: an a_z step, a lateral force and a lateral and an axial vibration. Oracle:
    # DOP853 on theta'' + 2 zeta p theta' + p^2 theta = f / B with the lateral force at the
    # rotor's angle psi = w t + psi0, demodulated as 2 theta e^{-i psi} by lsim. Tolerance
    # DROP (2e-4) of the peak, as the test at psi0 = 0 (test_analytic); a phase applied to the
    # forcing but not the reference, or the wrong sign of it, is an error of order 1.
    g = _with_phase(gyro_spec("OG3", "displacement", tuned=True, z_c=0.5e-6, damping_ratio=0.01), psi0)
    c = constants(g)
    w = g.spin_rate
    vib = [{"axis": "x", "amplitude": 0.5 * G0, "frequency": 0.9 * w, "phase": 0.3},
           {"axis": "z", "amplitude": 0.3 * G0, "frequency": 1.01 * w, "phase": 0.4}]
    segs = [{"until": 0.3, "a_z": G0, "a_x": 0.5 * G0}, {"until": 0.8, "a_z": 3 * G0, "a_y": -G0}]
    T = 2 * np.pi / w
    dt = T / 64
    res = run_one(profile(g, segs, vibration=vib, step=dt))
    grid = np.abs(np.diff(res.histories.t) - dt) < 1e-12 * dt
    t = res.histories.t[:grid.size + 1][np.r_[True, grid]]
    model = res.histories.w[0, :t.size] * c.gain

    def rhs(tt, y):
        az = np.where(tt < 0.3, G0, 3 * G0) + 0.3 * G0 * np.sin(1.01 * w * tt + 0.4)
        ax = np.where(tt < 0.3, 0.5 * G0, 0.0) + 0.5 * G0 * np.sin(0.9 * w * tt + 0.3)
        ay = np.where(tt < 0.3, 0.0, -G0)
        psi = w * tt + psi0
        f = (g.mass * g.x_c * az - g.mass * g.z_c * (ax * np.cos(psi) + ay * np.sin(psi))) / g.B
        return [y[1], f - 2 * g.damping_ratio * c.p * y[1] - c.p**2 * y[0]]

    sol = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-18, t_eval=t, max_step=T / 20)
    num = _demodulate(t, sol.y[0], w) * np.exp(-1j * psi0)  # the reference at psi, not w t
    assert np.max(np.abs(num - model)) <= DROP * np.max(np.abs(model))
    # and the phase matters here: the same run at psi0 = 0 is far from it
    zero = run_one(profile(_with_phase(g, 0.0), segs, vibration=vib, step=dt)).histories.w[0, :t.size] * c.gain
    assert np.max(np.abs(zero - model)) > 0.1 * np.max(np.abs(model))


CASES = {
    "displacement open loop, steady start": ("displacement", "open", "steady"),
    "rate open loop, steady start": ("rate", "open", "steady"),
    "displacement closed loop, steady start": ("displacement", "closed", "steady"),
    "displacement closed loop, rest": ("displacement", "closed", "rest"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_the_ode_tier_agrees_at_a_spin_phase(case):
    # the judge: the full equation integrated with the rotor at w t + psi0 (its reference
    # likewise), against the analytic tier, by the run's own rule (tiers.TIER_RTOL: 2e-3 of
    # each metric); a lateral force from t = 0 puts the phase into the steady start, an axial
    # step into the transient.
    mode, loop, start = CASES[case]
    g = _with_phase(gyro_spec("OG3", mode, tuned=True, z_c=0.3e-6), 2.3)
    segs = [{"until": 2.0, "a_z": G0, "a_x": G0}, {"until": 8.0, "a_z": 2 * G0, "a_y": G0}]
    prof = profile(g, segs, start=start, step=0.05, platform_loop=loop)
    o = run_one(_ode(prof))
    assert o.agreement is not None
    for name, ratio in o.agreement.items():
        assert ratio[0] <= 1.0, (name, ratio)


@pytest.mark.parametrize("mode,loop", [("displacement", "open"), ("rate", "open"), ("displacement", "closed")])
def test_a_steady_reading_does_not_depend_on_the_spin_phase(mode, loop):
    # time invariance: under a steady lateral force the forcing carries e^{i psi0} and the
    # reference e^{-i psi0}; the reading (and the platform's drift, loop closed) is the same
    # at every phase, to 1e-9 of it (rounding)
    g = gyro_spec("OG3", mode, tuned=True, z_c=0.3e-6)
    segs = [{"until": 60.0, "a_z": G0, "a_x": 0.7 * G0, "a_y": -0.4 * G0}]
    runs = [run_one(profile(_with_phase(g, ph), segs, start="steady", step=1.0, platform_loop=loop))
            for ph in (0.0, 1.0, 5.5)]
    w0 = runs[0].histories.w[0]
    assert np.max(np.abs(w0)) > 0
    for r in runs[1:]:
        assert np.max(np.abs(r.histories.w[0] - w0)) <= 1e-9 * np.max(np.abs(w0))


def test_an_axial_steps_reading_turns_with_the_spin_phase():
    # the transient of an a_z step is a deflection of the rotor, read in the case frame
    # where the rotor stands at the step: open loop, W(psi0) = W(0) e^{-i psi0} exactly
    # (1e-9 of the peak); its direction, so the single-axis channel's share, is the phase's
    g = gyro_spec("OG1", "displacement")
    segs = [{"until": 0.5, "a_z": G0}, {"until": 3.0, "a_z": 3 * G0}]
    w0 = run_one(profile(g, segs, start="steady", step=0.01)).histories.w[0]
    for ph in (0.7, 3.0):
        w = run_one(profile(_with_phase(g, ph), segs, start="steady", step=0.01)).histories.w[0]
        assert np.max(np.abs(w - w0 * np.exp(-1j * ph))) <= 1e-9 * np.max(np.abs(w0))


def test_moving_an_event_is_moving_the_rotors_angle_at_it():
    # the case: OG3 displacement, x_c = 3 um, platform loop closed, a 1 g -> 2 g step
    # along the spin axis over 1 h. A step at t1 + d with the rotor at psi0 - w d at t = 0
    # meets the rotor where the step at t1 with psi0 does: the same peak, to 1e-4 (the
    # mission's end moves by d = 7.1 ms of an hour)
    g = gyro_spec("OG3", "displacement", x_c=3e-6)
    w = g.spin_rate
    d = 0.5 * math.pi / w

    def peak(t1, ph):
        prof = profile(_with_phase(g, ph), [{"until": t1, "a_z": G0}, {"until": 3600.0, "a_z": 2 * G0}],
                       start="steady", step=1.0, platform_loop="closed")
        return run_one(prof, histories=False).metrics["ins.position_error_peak"][0]

    a, b = peak(10.0, 0.4), peak(10.0 + d, 0.4 - w * d)
    assert b == pytest.approx(a, rel=1e-4)
    assert abs(peak(10.0 + d, 0.4) - a) > 0.05 * a  # the phase at the step matters


STEP = """name: step at {t1}
gyro: {{preset: OG3, mode: displacement, x_c: 3 um}}
motion:
  duration: 1 h
  segments:
    - {{until: {t1} s, a_z: 1 g}}
    - {{until: 1 h, a_z: 2 g}}
ins: {{model: single_axis}}
run: {{samples: 400, seed: 3, model: analytic, output_step: 1 s}}
"""


@pytest.mark.slow
def test_a_step_moved_by_a_fraction_of_a_spin_period_gives_the_same_distribution(tmp_path):
    # the spin phase drawn per sample (the default): moving the step by a quarter and a half
    # of a spin period leaves the distribution of the peak position error unchanged within
    # Monte-Carlo error (two-sample KS, p > 1e-3 for 400 samples each), where a fixed phase
    # gave 7.40 m against 3.65 m. The spread over the phase shows: from near 0 (the rotor's
    # response across the channel) to the largest over the phase (a sweep of 64 phases)
    w = gyro_spec("OG3").spin_rate  # a spin period of 14.22 ms
    peaks = []
    for frac in (0.0, 0.25, 0.5):
        path = tmp_path / f"p{frac}.yaml"
        path.write_text(STEP.format(t1=10.0 + frac * 2 * math.pi / w))
        prof = load_profile(path)
        assert prof.dispersed()[-1].path == "gyro.spin_phase"
        peaks.append(simulate(prof, draw(prof, 0, 400)).metrics["ins.position_error_peak"])
    for other in peaks[1:]:
        assert stats.ks_2samp(peaks[0], other, method="asymp").pvalue > 1e-3
    g = gyro_spec("OG3", "displacement", x_c=3e-6)
    sweep = [run_one(profile(_with_phase(g, ph), [{"until": 10.0, "a_z": G0}, {"until": 3600.0, "a_z": 2 * G0}],
                             start="steady", step=1.0, platform_loop="closed"), histories=False)
             .metrics["ins.position_error_peak"][0] for ph in np.linspace(0, 2 * np.pi, 64, endpoint=False)]
    top = max(sweep)
    for x in peaks:
        assert x.max() <= top * (1 + 1e-3)
        assert np.percentile(x, 5) < 0.2 * top
        assert np.percentile(x, 95) > 0.9 * top
