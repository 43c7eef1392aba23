"""Random vibration from a PSD: its realisations, and their statistics against the closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile

from oscbudget.config.schema import RandomVibration
from oscbudget.engine.vibration import line_mean_square, psd_at, reading_windows
from oscbudget.gyro.demod import DROP, filter_modes
from oscbudget.gyro.loop import loop_modes
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import servo, servo_bandwidth
from oscbudget.sampling import SampleSet
from oscbudget.sampling.mission import random_lines

PSD = RandomVibration(axis="z", nu=(2 * np.pi * 20, 2 * np.pi * 80), psd=(0.001 * G0**2, 0.004 * G0**2),
                      path="motion.vibration[0]")


def vib_profile(g, rv=PSD, samples=1, model="analytic", duration=10.0, step=0.05, loop="open"):
    prof = profile(g, [{"until": duration, "a_z": G0}], start="steady", step=step, platform_loop=loop)
    return dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, random=(rv,)),
                               run=dataclasses.replace(prof.run, samples=samples, model=model, seed=11))


def test_psd_is_straight_on_log_log_axes_and_zero_outside():
    nu = np.array([2 * np.pi * 10, 2 * np.pi * 20, 2 * np.pi * 40, 2 * np.pi * 80, 2 * np.pi * 100])
    s = psd_at(PSD, nu)
    # a line from 0.001 g^2/Hz at 20 Hz to 0.004 at 80 Hz: slope 1 on log-log, so 0.002 at 40 Hz
    assert s == pytest.approx([0.0, 0.001 * G0**2, 0.002 * G0**2, 0.004 * G0**2, 0.0], rel=1e-12)


@pytest.mark.parametrize("axis", ["z", "x"])
def test_a_realisation_carries_the_psd_where_the_instrument_reads_it(axis):
    # the mean square of the lines, sum A^2 / 2, averages over samples to the PSD's integral over
    # the reading windows (4 standard errors of the mean, 2000 samples)
    g = gyro_spec("OG3", "rate", tuned=True)
    rv = dataclasses.replace(PSD, axis=axis)
    prof = vib_profile(g, rv, samples=2000)
    omega = np.full(2000, g.spin_rate)
    _, amp, _, _ = random_lines(prof.motion.random, prof.run.seed, SampleSet(index=np.arange(2000), values={}), omega)
    ms = 0.5 * np.sum(np.square(amp), axis=0)
    expected = 0.0
    for lo, hi in reading_windows(rv, omega[:1]):
        f = np.linspace(lo[0], hi[0], 200001)
        expected += np.trapezoid(psd_at(rv, f), f) / (2 * np.pi)
    assert expected > 0
    assert ms.mean() == pytest.approx(expected, abs=4 * ms.std() / np.sqrt(ms.size))
    # the realisation is the sample's own: drawn again alone, sample 1234 has the same lines
    _, amp1, nu1, ph1 = random_lines(prof.motion.random, prof.run.seed, SampleSet(index=np.array([1234]), values={}), omega[:1])
    assert np.array_equal(np.ravel(amp1), np.asarray(amp)[:, 1234])
    _, _, nu_all, ph_all = random_lines(prof.motion.random, prof.run.seed, SampleSet(index=np.arange(2000), values={}), omega)
    assert np.array_equal(np.ravel(nu1), np.asarray(nu_all)[:, 1234])
    assert np.array_equal(np.ravel(ph1), np.asarray(ph_all)[:, 1234])


@pytest.mark.slow
@pytest.mark.parametrize("preset,mode,tuned,loop", [("OG3", "rate", True, "open"), ("OG1", "displacement", False, "open"),
                                                     ("OG3", "displacement", True, "closed"),
                                                     ("OG1", "rate", False, "closed")])
def test_ode_ensemble_matches_the_closed_form_noise(preset, mode, tuned, loop):
    # the ODE tier's realisations (96 samples): the time-mean |W|^2 of each steady reading
    # (with the loop closed, of the platform's drift), averaged over samples, against the
    # closed form E|W|^2 = int 2 S(f) M(f) df (vibration.vibration_noise_rms). Tolerance 4
    # standard errors of the ensemble mean: the spread is wide, since a line that falls near
    # the resonance dominates its sample.
    g = gyro_spec(preset, mode, tuned=tuned)
    n = 96
    prof = vib_profile(g, samples=n, model="ode", duration=10.0, loop=loop)
    res = simulate(prof, SampleSet(index=np.arange(n), values={}), histories=True)
    name = "gyro.rate_noise_rms" if mode == "rate" or loop == "closed" else "gyro.angle_noise_rms"
    expected = np.mean(res.metrics[name] ** 2)
    ms = np.mean(np.abs(res.histories.w) ** 2, axis=1)
    assert ms.mean() == pytest.approx(expected, abs=4 * ms.std() / np.sqrt(n))
    assert expected > 0
    for ratio in res.agreement.values():  # and the two tiers agree sample by sample
        assert np.max(ratio) <= 1.0


@pytest.mark.parametrize("preset,mode,tuned,axis,loop", [("OG3", "rate", True, "z", "open"),
                                                          ("OG1", "displacement", False, "z", "open"),
                                                          ("OG3", "rate", True, "x", "open"),
                                                          ("OG3", "displacement", True, "z", "closed"),
                                                          ("OG2", "rate", False, "x", "closed")])
def test_each_realisation_is_read_as_the_sum_of_its_lines(preset, mode, tuned, axis, loop):
    # per sample, the ODE tier's time-mean |W|^2 over 10 s against sum_k A_k^2 M(nu_k), the
    # closed-form mean square of each line's steady reading. The beats between lines average
    # out as 1 / (d nu T) over the 10 s, except between two lines drawn close together, so the
    # ratio is judged over the samples: its mean within 4 standard errors of 1 (seen: within
    # 0.6 %), its median deviation below 3 % (seen: 0.8 % to 1.3 %; the worst single sample 12 %).
    # The readings' histories match the analytic tier's to 1e-3 of their peak (seen: 9e-5).
    g = gyro_spec(preset, mode, tuned=tuned, z_c=1e-6 if axis == "x" else 0.0)
    rv = dataclasses.replace(PSD, axis=axis)
    n = 16
    prof = vib_profile(g, rv, samples=n, model="ode", loop=loop)
    samples = SampleSet(index=np.arange(n), values={})
    res = simulate(prof, samples, histories=True)
    omega = np.full(n, g.spin_rate)
    _, amp, nu, _ = random_lines(prof.motion.random, prof.run.seed, samples, omega)
    c = constants(g, n)
    fp, fr = filter_modes(omega)
    modes = loop_modes(c, servo(prof)) if loop == "closed" else None
    m = line_mean_square(c, fp, fr, axis, np.asarray(nu).T, modes)
    predicted = np.sum(np.square(np.asarray(amp)).T * m, axis=1)
    got = np.mean(np.abs(res.histories.w) ** 2, axis=1)
    ratio = got / predicted
    assert abs(ratio.mean() - 1) <= 4 * ratio.std() / np.sqrt(n)
    assert np.median(np.abs(ratio - 1)) <= 0.03
    w_a = simulate(dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="analytic")), samples,
                   histories=True).histories.w
    # with the loop closed the servo turns the reading's ripple at -omega, which the analytic
    # tier leaves out (the static deflection m x_c a_z / (B p^2), twice over, at the
    # low-pass's |H| < DROP), into a drift ripple beta times it over |G_d|
    ripple = 0.0
    if loop == "closed":
        ripple = servo_bandwidth(prof) * 2 * DROP * g.mass * g.x_c * G0 / (g.B * c.p[0] ** 2) / abs(c.gain_d[0])
    assert np.max(np.abs(w_a - res.histories.w)) <= 1e-3 * np.max(np.abs(w_a)) + ripple
