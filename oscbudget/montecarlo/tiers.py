"""The gyro stage: from a block's drawn inputs to the gyro's output (its indicated error W
and W's moments over each output interval) and the single-axis loop's metrics, by either
tier, with the analytic tier as the ODE tier's judge.

`gyro_inputs` is the one function here that reads the profile: it turns it and the drawn
samples into plain arrays (GyroInputs); everything after takes those.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from oscbudget.config.fields import GYRO_PARAMETERS
from oscbudget.config.metrics import ENGINE_COLUMNS, engine_metric_names
from oscbudget.config.profile import run_problems, temperature_problems
from oscbudget.config.schema import Dist, MissionProfile, nominal
from oscbudget.engine import analytic, ode
from oscbudget.engine.analytic import MODEL_CONVENTIONAL, MODEL_OSCILLOGYRO, N_LIN_MOMENTS, propagate
from oscbudget.engine.bundles import LINE_AXES, Mission, Outputs, Platform
from oscbudget.engine.compliance import ComplianceTerms, compliance_terms, split_ramps, steady_forcing
from oscbudget.engine.gyro_analytic import conventional_vibration_terms, linear_steady_state, vibration_terms
from oscbudget.engine.ode import LANES, MAX_STEP_PHASE, N_STATE_FIXED, STEP_PHASE, integrate, step_for
from oscbudget.engine.schuler import MAX_STEP
from oscbudget.engine.temperature import TemperatureTerms, modal_at, split_temperature
from oscbudget.engine.vibration import ripple_bound
from oscbudget.errors import Problem, ProfileError
from oscbudget.gyro import hunting, loop
from oscbudget.gyro.checks import check_gyro_physics, temperature_limits, unstable_key
from oscbudget.gyro.demod import filter_modes
from oscbudget.gyro.params import GyroConstants, gyro_constants
from oscbudget.sampling import SampleSet, draw, streams
from oscbudget.sampling.mission import MissionArrays, mission_arrays, random_lines, sine_lines

#: the tiers agree to this fraction of each metric (plus, for the reading and the tilt, the
#: bound of vibration.ripple_bound): both peak searches are good to PEAK_RTOL = 1e-3, the ODE tier's
#: integration to 1e-6; the analytic tier leaves out of its reading what the low-pass
#: passes at less than DROP = 2e-4 of its size
TIER_RTOL = 2e-3


#: the final position error is judged to this fraction of the position error's peak as well
FINAL_RTOL = 1e-5




@dataclass(frozen=True)
class Histories:
    """Per-sample histories at the output times t (n_out,): W (n, n_out) complex indicated
    error X - i Y [rad or rad/s]; tilt, velocity, position (n, n_out) [rad, m/s, m]."""

    t: np.ndarray
    w: np.ndarray
    tilt: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    w_moments: np.ndarray | None = None  # (n, n_out - 1, N_LIN_MOMENTS) moments of W per interval


def output_times(duration: float, step: float) -> np.ndarray:
    """The output grid: 0, step, 2 step, ... and the mission's end.

    Parameters
    ----------
    duration : float
        The mission's length [s].
    step : float
        The output step [s].

    Returns
    -------
    numpy.ndarray
        The times [s].
    """
    n = int(np.floor(duration / step + 1e-9))
    t = np.arange(n + 1) * step
    return t if abs(t[-1] - duration) <= 1e-9 * duration else np.append(t, duration)


def gyro_values(profile: MissionProfile, s: SampleSet) -> dict[str, np.ndarray]:
    """The gyro's parameters of each drawn sample, refused (ProfileError, the sample
    named) where a sample is not a physical gyro.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    s : SampleSet
        The block's drawn inputs.

    Returns
    -------
    dict
        GYRO_PARAMETERS -> (n,) [SI].
    """
    values = {k: s.get(getattr(profile.gyro, k)) for k in GYRO_PARAMETERS}
    problems = []
    for key, message, i in check_gyro_physics(values):
        par = getattr(profile.gyro, key)
        line = par.line if isinstance(par, Dist) else None
        problems.append(Problem(f"gyro.{key}", line, f"{streams.sample_name(s.index[i])} violates: {message}"))
    for key in ("spin_rate", "mass", "stiffness"):  # A, B, C > 0 are among the physics checks
        bad = np.nonzero(values[key] <= 0)[0]
        if bad.size:
            par = getattr(profile.gyro, key)
            problems.append(Problem(f"gyro.{key}", par.line if isinstance(par, Dist) else None,
                                    f"{streams.sample_name(s.index[bad[0]])} drew {values[key][bad[0]]:g}, must be > 0; bound the distribution"))
    z = values["damping_ratio"]
    bad = np.nonzero((z <= 0) | (z >= 1))[0]
    if bad.size:
        par = profile.gyro.damping_ratio
        problems.append(Problem("gyro.damping_ratio", par.line if isinstance(par, Dist) else None,
                                f"{streams.sample_name(s.index[bad[0]])} drew {z[bad[0]]:g}, must be in (0, 1)"))
    if problems:
        raise ProfileError(problems, profile.source)
    return values


def servo(profile: MissionProfile) -> loop.Servo:
    """The platform servo: the profile's ins.servo, its defaults for the nominal spin rate
    (gyro.loop.make_servo).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    Servo
    """
    sv = profile.ins.servo
    return loop.make_servo(sv.kind, nominal(profile.gyro.spin_rate), profile.ins.servo_bandwidth, sv.integral_corner,
                           sv.inertia)


def servo_bandwidth(profile: MissionProfile) -> float:
    """The platform servo's bandwidth (its crossover): the profile's, or the default for its
    law and nominal spin rate (gyro.loop.default_servo_bandwidth).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    float
        [rad/s].
    """
    return servo(profile).bandwidth


def loop_modes_of(profile: MissionProfile, const: GyroConstants, samples: SampleSet) -> loop.LoopModes:
    """The closed loop of every sample, refused (ProfileError) where a sample's loop is
    unstable; with its eigenvectors where the ODE tier starts in steady state
    (loop.steady_state needs them).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    const : GyroConstants
        The block's gyros.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    LoopModes
    """
    vectors = profile.run.model == "ode" and profile.motion.start == "steady"
    sv = servo(profile)
    modes = loop.loop_modes(const, sv, vectors=vectors)
    bad = loop.unstable(modes)
    if bad.size:
        key = unstable_key(const, sv)
        name = streams.sample_name(samples.index[bad[0]])
        why = (f"the type-2 platform loop of {name} is unstable with its integral corner at "
               f"{sv.integral_corner:.4g} rad/s; at the default, a tenth of the bandwidth, every sample's is stable"
               if key == "ins.servo.integral_corner" else
               f"the {sv.kind} platform loop of {name} is unstable at {sv.bandwidth:.4g} rad/s: the demodulator's delay "
               f"allows about {loop.default_servo_bandwidth(float(const.omega[bad[0]])):.3g} rad/s")
        raise ProfileError([Problem(key, None, why)], profile.source)
    return modes


def first_metric(profile: MissionProfile) -> str:
    """The gyro's own metric: the angle error peak (displacement) or rate error peak
    (rate); with the loop closed, of the platform's angle or drift that the gyro gives.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    str
        The metric's name.
    """
    return "gyro.angle_error_peak" if profile.gyro.mode == "displacement" else "gyro.rate_error_peak"


def noise_metric(profile: MissionProfile) -> str:
    """The random vibration's RMS metric: of the reading (open loop), of the platform's
    drift (closed loop, where the platform angle a random drift gives is a random walk, with
    no RMS).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    str
        The metric's name.
    """
    return "gyro.rate_noise_rms" if profile.drift_output else "gyro.angle_noise_rms"


def headline_metrics(profile: MissionProfile) -> list[str]:
    """The metrics the budget table and the report lead with.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    list of str
        In the order the report shows them.
    """
    names = list(engine_metric_names(first_metric(profile)))
    if profile.ins.aiding is not None:
        names += ["nav.aided_position_error_peak", "nav.aided_position_error_final"]
    return names


@dataclass(frozen=True)
class GyroInputs:
    """One block's inputs to the gyro tiers, arrays over its n samples [SI].

    index : (n,) sample indices;  g : the gyro's parameters (GYRO_PARAMETERS);  psi0 : (n,)
    the spin phase, the rotor's angle at t = 0 [rad];  const : its modal constants;  mode :
    displacement | rate;  start : steady | rest;  duration [s];
    mission : the piecewise mission (mission.MissionArrays);  modes : the closed platform
    loop (gyro.loop.LoopModes), None open loop;  beta : the servo's bandwidth [rad/s];
    torque : (n,) the gimbal torque's (T / J) e^{i psi0}, T = T_X - i T_Y [rad/s^2] (zeros
    but for a type-2 servo);
    lines : (axes, amp, nu, ph) every sine line, a random vibration's realisation included;
    terms : (ra, rw) their forcing of the oscillogyro;  conventional : (cvc, cvk, mzH) of the
    conventional gyro;  filt : (fp, fr) the demodulator's modes;  t_out : (n_out,) output
    times, h [s] and n_sub the analytic tier's internal step;  tilt0, bias : (n,) the
    platform's initial tilt [rad] and accelerometer bias [m/s^2];  gravity, radius : the
    Schuler loop's [m/s^2, m];  tier : analytic | ode;  step_phase : the ODE tier's step in
    radians of the fastest frequency;  compliance : the hinge compliance's terms
    (engine.compliance.ComplianceTerms; their line products are in terms already);
    temperature : the temperature coefficients drawn (engine.temperature.TemperatureTerms);  hunting :
    the spin's hunting (h (n,) [-], nu (n,) [rad/s], reference, phi_h (n,) [rad]), None without."""

    index: np.ndarray
    g: dict[str, np.ndarray]
    psi0: np.ndarray
    const: GyroConstants
    mode: str
    start: str
    duration: float
    mission: MissionArrays
    modes: loop.LoopModes | None
    beta: float
    torque: np.ndarray
    lines: tuple[list, list, list, list]
    terms: tuple[np.ndarray, np.ndarray]
    conventional: tuple[np.ndarray, np.ndarray, np.ndarray]
    filt: tuple[np.ndarray, np.ndarray]
    t_out: np.ndarray
    h: float
    n_sub: int
    tilt0: np.ndarray
    bias: np.ndarray
    gravity: float
    radius: float
    tier: str
    step_phase: float
    compliance: ComplianceTerms
    temperature: TemperatureTerms
    hunting: tuple[np.ndarray, np.ndarray, str, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return int(self.index.size)

    @property
    def turning(self) -> bool:
        return bool(np.any(self.mission.rates))


def gyro_inputs(profile: MissionProfile, samples: SampleSet) -> GyroInputs:
    """The block's inputs to the gyro tiers from the profile and the drawn samples;
    refused (ProfileError) where a drawn sample is not a physical gyro or its loop is
    unstable, and where the tier cannot take the mission's case turn rates.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    GyroInputs
        Plain arrays (see the class) [SI].
    """
    g = gyro_values(profile, samples)
    const = gyro_constants(mode=profile.gyro.mode, **g)
    mis = mission_arrays(profile.motion, samples, profile.source)
    if profile.run.model == "analytic" and np.any(mis.rates):
        raise ProfileError(run_problems(profile), profile.source)
    if profile.ins.closed and np.any(mis.rates):
        raise ProfileError([Problem("ins.platform_loop", None, "the motion's case turn rates need ins.platform_loop: "
                                    "open (a servoed platform is isolated from the vehicle's turns)")], profile.source)
    modes = loop_modes_of(profile, const, samples) if profile.ins.closed else None
    axes, amp, nu, ph = sine_lines(profile.motion.vibration, samples)
    if profile.motion.random:  # one realisation per sample, as sine lines for both tiers
        r_axes, r_amp, r_nu, r_ph = random_lines(profile.motion.random, profile.run.seed, samples, const.omega)
        axes += r_axes
        amp += r_amp
        nu += r_nu
        ph += r_ph
    psi0 = samples.get(profile.gyro.spin_phase)
    terms = vibration_terms(axes, amp, nu, ph, const.omega, const.mxB, const.mzB, const.K, psi0)
    hinge = profile.gyro.compliance
    comp = compliance_terms(g["mass"], g["B"], samples.get(hinge.axial), samples.get(hinge.radial), const.omega, psi0,
                            (axes, amp, nu, ph), len(profile.motion.vibration))
    if comp.active:  # the sine lines' products, constant terms beside the lines' own
        terms = (np.concatenate([terms[0], comp.ra], axis=1), np.concatenate([terms[1], comp.rw], axis=1))
    hunting = None
    if profile.gyro.spin_hunting is not None:
        sh = profile.gyro.spin_hunting
        nu_h = samples.get(sh.frequency)
        bad = np.nonzero(nu_h <= 0)[0]
        if bad.size:
            par = sh.frequency
            raise ProfileError([Problem("gyro.spin_hunting.frequency", par.line if isinstance(par, Dist) else None,
                                        f"{streams.sample_name(samples.index[bad[0]])} drew {nu_h[bad[0]]:g} rad/s, "
                                        "must be > 0; bound the distribution")], profile.source)
        hunting = (samples.get(sh.amplitude), nu_h, sh.reference, samples.get(sh.phase))
    mzH = g["mass"] * g["z_c"] / const.H
    cvc, cvk = conventional_vibration_terms(axes, amp, nu, ph, mzH)
    step = profile.run.output_step
    n_sub = int(np.ceil(step / MAX_STEP - 1e-12))
    ins = profile.ins
    sv = ins.servo
    torque = ((samples.get(sv.torque_x) - 1j * samples.get(sv.torque_y)) / sv.inertia * np.exp(1j * psi0)
              if ins.closed and sv.kind != "proportional" else np.zeros(samples.index.size, np.complex128))
    return GyroInputs(
        index=samples.index, g=g, psi0=psi0, const=const, mode=profile.gyro.mode, start=profile.motion.start,
        duration=profile.motion.duration, mission=mis, modes=modes,
        beta=servo_bandwidth(profile) if ins.closed else 0.0, torque=np.ascontiguousarray(torque, np.complex128),
        lines=(axes, amp, nu, ph), terms=terms,
        conventional=(cvc, cvk, mzH), filt=filter_modes(const.omega), t_out=output_times(profile.motion.duration, step),
        h=step / n_sub, n_sub=n_sub, tilt0=samples.get(ins.initial_tilt), bias=samples.get(ins.accelerometer_bias),
        gravity=ins.gravity, radius=ins.earth_radius, tier=profile.run.model, step_phase=step_phase(profile),
        compliance=comp, temperature=temperature_terms(profile, samples, mis, g, const), hunting=hunting)


def temperature_terms(profile: MissionProfile, samples: SampleSet, mis: MissionArrays, g: dict[str, np.ndarray],
                      const: GyroConstants) -> TemperatureTerms:
    """The block's temperature coefficients drawn; refused (ProfileError) as
    config.profile.run_problems refuses them, or where a drawn sample's gyro (g, const)
    leaves physics somewhere in the mission's temperature range (gyro.checks.temperature_limits)."""
    tc = profile.gyro.temperature_coefficients
    n = samples.index.size
    v = {k: np.broadcast_to(samples.get(getattr(tc, k)), (n,)).astype(float)
         for k in ("damping", "stiffness", "x_c", "z_c", "scale_factor")}
    active = mis.lev.shape[2] > 6 and tc.given
    problems = temperature_problems(profile, tc) if active else []
    if problems:  # config.profile.run_problems refuses them before a run
        raise ProfileError(problems, profile.source)
    if active:  # every drawn sample physical over the mission's temperatures (the nominal one is checked on reading)
        for key, message, i in temperature_limits(const.zeta, const.p, g["stiffness"] / g["B"], v["damping"],
                                                  v["stiffness"], profile.motion.temperature_range):
            par = getattr(tc, key)
            problems.append(Problem(f"gyro.temperature_coefficients.{key}", par.line if isinstance(par, Dist) else None,
                                    f"{streams.sample_name(samples.index[i])} violates: {message}; bound the "
                                    "distribution"))
        if problems:
            raise ProfileError(problems, profile.source)
    return TemperatureTerms(**v, active=bool(active))


def torque_forcing(modes: loop.LoopModes, torque: np.ndarray) -> np.ndarray:
    """The gimbal torque's forcing of each closed-loop mode at e^{i omega t} and
    e^{-i omega t} (engine.gyro_analytic.closed_loop_piece's torque).

    Parameters
    ----------
    modes : LoopModes
        The closed loops.
    torque : numpy.ndarray
        (T / J) e^{i psi0} per sample (n,) [rad/s^2], complex.

    Returns
    -------
    numpy.ndarray
        (n, 2, N) [rad/s^2], complex.
    """
    out = np.empty(modes.torque.shape, np.complex128)
    out[:, 0] = modes.torque[:, 0] * torque[:, None]
    out[:, 1] = modes.torque[:, 1] * np.conj(torque)[:, None]
    return out


def servo_arrays(sm: loop.ServoMatrices | None, torque: np.ndarray,
                 n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ODE tier's servo (engine.ode.Gyro's sA, sb, sc, st): the system and the gimbal
    torque's forcing g T / J in the case frame, empty without a type-2 servo.

    Parameters
    ----------
    sm : ServoMatrices or None
        The servo (LoopModes.servo), None open loop.
    torque : numpy.ndarray
        T / J per sample (n,) [rad/s^2], complex.
    n : int
        The samples.

    Returns
    -------
    tuple of numpy.ndarray
        sA (n, S, S), sb (n, S), sc (S,), st (n, S), complex.
    """
    if sm is None or not sm.c.size:
        return (np.zeros((n, 0, 0), np.complex128), np.zeros((n, 0), np.complex128), np.zeros(0, np.complex128),
                np.zeros((n, 0), np.complex128))
    return (np.ascontiguousarray(sm.A), np.ascontiguousarray(sm.b), np.ascontiguousarray(sm.c),
            np.ascontiguousarray(torque[:, None] * sm.g[None, :]))


def run_analytic(inp: GyroInputs, conventional: bool, keep: bool, moments: bool) -> tuple[np.ndarray, Histories | None]:
    """The analytic tier for the oscillogyro, or the spinning-wheel gyro of the same H.

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    conventional : bool
        The conventional gyro instead of the oscillogyro.
    keep : bool
        Keep the histories.
    moments : bool
        Keep W's moments over each output interval (with keep).

    Returns
    -------
    metrics : numpy.ndarray
        (n, 5) in metrics.ENGINE_COLUMNS order [SI].
    histories : Histories or None
    """
    const, n, t_out = inp.const, inp.n, inp.t_out
    ra, rw = inp.terms
    cvc, cvk, mzH = inp.conventional
    fp, fr = inp.filt
    model = MODEL_CONVENTIONAL if conventional else MODEL_OSCILLOGYRO
    rate_mode = conventional or inp.mode == "rate"
    mx, mz = (0.0 * mzH, mzH) if conventional else (const.mxB, const.mzB)
    closed = inp.modes is not None and not conventional
    cpole, cres = (inp.modes.poles, inp.modes.resid) if inp.modes is not None else (np.zeros((n, 0), np.complex128),) * 2
    ctorque = (torque_forcing(inp.modes, inp.torque) if closed and inp.modes is not None
               else np.zeros((n, 2, cpole.shape[1] if closed else 0), np.complex128))
    nh = t_out.size if keep else 0
    metrics = np.zeros((n, len(ENGINE_COLUMNS)))
    hw = np.zeros((n, nh), np.complex128)
    ht, hv, hs = (np.zeros((n, nh)) for _ in range(3))
    hm = np.zeros((n, t_out.size - 1 if keep and moments else 0, N_LIN_MOMENTS), np.complex128)
    empty = np.zeros((1, 0))
    # the platform turns at minus a gyro's indicated error (IEEE Std 1431: output = input +
    # drift), so open loop the kernel's platform is driven by minus the reading: it carries the
    # reading negated, given back after. Closed, W is the platform's own drift (the case
    # follows the rotor); the conventional wheel's W is its own precession
    sign = 1.0 if conventional or closed else -1.0
    # the hinge compliance (the oscillogyro's only): the product of two ramps is quadratic
    # within a piece, whose forcing takes its chord; the pieces are cut for it (split_ramps)
    cm = inp.compliance
    tp, lev = inp.mission.tp, inp.mission.lev
    if cm.active and not conventional:
        tp, lev = split_ramps(tp, lev)
        xk = (cm.kB, cm.xu, cm.xw, cm.xz)
    else:
        xk = (np.zeros(n), np.zeros((n, 0), np.complex128), np.zeros((n, 0)), np.zeros(0, np.int64))
    # the temperature: each piece at its midpoint's (engine.temperature.split_temperature)
    tco = np.zeros((n, 4))
    if lev.shape[2] > 6:
        tp, lev = split_temperature(tp, lev)
        if inp.temperature.active and not conventional:
            tco = inp.temperature.analytic(inp.g, -const.lam.real)
    # with the loop closed and a damping or stiffness coefficient the loop's modes follow the
    # gyro's constants piece by piece (engine.analytic._loop_at) from its matrix at calibration
    # and the servo as calibrated; without, every piece takes cpole, cres, ctorque
    ca, cc, cg = np.zeros((n, 0, 0)), np.zeros((n, 0), np.complex128), np.zeros((n, 2, 0), np.complex128)
    if closed and inp.modes is not None and np.any(tco[:, :2]):
        A, C, G = loop.loop_matrix(const, fp, fr, inp.modes.servo)
        X = inp.torque[:, None]
        ca, cc = np.ascontiguousarray(A), np.ascontiguousarray(C)
        cg = np.ascontiguousarray(np.stack([G[None, :] * X, np.conj(G)[None, :] * np.conj(X)], axis=1))
    hk = (hunting_ratios(inp), np.ascontiguousarray(inp.hunting[1], dtype=float)) if (
        inp.hunting is not None and not conventional) else (np.zeros((n, 0), np.complex128), np.zeros(0))
    propagate(analytic.Setting(model, rate_mode, closed, inp.start == "steady", inp.h, inp.n_sub, inp.duration),
              analytic.Gyro(mx, mz, const.lam, const.omega, const.b, sign / const.gain, fp, fr,
                            cpole if closed else cpole[:, :0], cres if closed else cres[:, :0], ctorque, cvc, cvk,
                            np.exp(1j * inp.psi0), *xk, tco, ca, cc, cg, *hk),
              Mission(tp, lev, empty[..., None], np.zeros(0, np.int64), empty, empty, empty, ra, rw),
              Platform(inp.gravity, inp.radius, inp.tilt0, inp.bias),
              Outputs(metrics, hw, ht, hv, hs, hm))
    hw *= sign  # the reading again
    hm *= sign
    hist = Histories(t_out, hw, ht, hv, hs, hm if moments else None) if keep else None
    return metrics, hist


def hunting_ratios(inp: GyroInputs) -> np.ndarray:
    """The spin's hunting's factor on the analytic tier's reading, R_q e^{i q phi_h} for
    q = -2 .. 2 (phi_h the hunt's phase, sin(nu t + phi_h)). Open loop as read
    (gyro.hunting.harmonics: perturbative, or the envelope form where the detuning's swing is
    not small against nu; the unbalance's forcing: the analytic tier's reading is the g-drift,
    no case turn); the loop closed, the servoed drift's (gyro.hunting.closed_ratios, R_0 to
    second order in h, R_+- to first, R_+-2 = 0).

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs (inp.hunting not None).

    Returns
    -------
    numpy.ndarray
        (n, 5) [-], complex.
    """
    assert inp.hunting is not None
    amp, nu_h, ref, phase = inp.hunting
    g, const = inp.g, inp.const
    if inp.modes is None:
        r = hunting.harmonics(g["A"], g["B"], g["C"], const.p, const.zeta, const.omega, amp, nu_h, ref, "unbalance")
    else:
        lm = inp.modes
        tf = (hunting.loop_response(lm.poles, lm.resid, const.omega, 0.0),
              hunting.loop_response(lm.poles, lm.resid, const.omega, 1j * nu_h),
              hunting.loop_response(lm.poles, lm.resid, const.omega, -1j * nu_h))
        r0, rp, rm = hunting.closed_ratios(g["A"], g["B"], g["C"], const.p, const.zeta, const.omega, amp, nu_h, tf, ref)
        r = np.zeros((const.omega.size, 2 * hunting.Q_HARMONICS + 1), np.complex128)
        r[:, hunting.Q_HARMONICS - 1], r[:, hunting.Q_HARMONICS], r[:, hunting.Q_HARMONICS + 1] = rm, r0, rp
    q = np.arange(-hunting.Q_HARMONICS, hunting.Q_HARMONICS + 1)
    return np.ascontiguousarray(r * np.exp(1j * q[None, :] * np.asarray(phase, dtype=float)[:, None]),
                                dtype=np.complex128)


def _hunting_allowance(inp: GyroInputs, m_an: np.ndarray, floors: tuple) -> tuple[Any, tuple]:
    """What the judge allows the spin's hunting (judge), with wob = sum of |R_q| but R_0's
    (hunting_ratios): the analytic tier multiplies its reading by the steady state's R(t),
    perturbative (to first order in h: the second order, wob^2 of each metric, is left) or
    where the detuning's swing is large the envelope form (to O(nu / 2 omega): nu / omega of
    wob is allowed; the loop closed there is no envelope form, and the perturbative one's
    error is allowed as large as its own |R_0 - 1| + wob); and the ODE tier starts from the
    unhunted steady state, whose passage to the hunted one, a wobble of up to wob |W| decaying
    at r = zeta p, the analytic tier leaves out. The loop closed, a transient's pick-off is
    pumped as the open loop's is: the wobble is up to the open loop's wob (if larger) of |W|,
    decaying at r = the loop's slowest pole's |Re lam|. Its integral, at most wob |W| / r,
    offsets a rate gyro's tilt (a displacement gyro's metric, the servoed platform's angle, is
    allowed wob of itself), and a tilt offset d moves v by up to g d min(T, 1 / w_s) and S by
    g d min(T^2 / 2, 2 / w_s^2) (w_s the Schuler rate, T the mission)."""
    assert inp.hunting is not None
    r = hunting_ratios(inp)
    wob = np.sum(np.abs(r), axis=1) - np.abs(r[:, hunting.Q_HARMONICS])
    const, g = inp.const, inp.g
    amp, nu_h = inp.hunting[0], inp.hunting[1]
    big = np.abs(hunting.detuning_swing(g["A"], g["B"], g["C"], const.p, const.omega, amp) / nu_h) > hunting.ENVELOPE_BETA
    if inp.modes is None:
        rtol = TIER_RTOL + np.where(big, wob * nu_h / const.omega, wob**2)
        decay = const.zeta * const.p
        f_w = wob * np.abs(m_an[:, 0])
    else:
        rtol = TIER_RTOL + np.where(big, np.abs(r[:, hunting.Q_HARMONICS] - 1.0) + wob, wob**2)
        decay = np.min(np.abs(inp.modes.poles.real), axis=1)
        # in a transient the pick-off is not nulled and the hunting pumps it as open loop
        # (the ODE tier: up to 7e-3 of |W| after a g step on OG3 at 0.05 %, type-2's steady
        # wobble 6e-4), which the steady R(t) leaves out: the open loop's wobble bounds it
        ro = hunting.harmonics(g["A"], g["B"], g["C"], const.p, const.zeta, const.omega, amp, nu_h,
                               inp.hunting[2], "unbalance")
        wob_open = np.sum(np.abs(ro), axis=1) - np.abs(ro[:, hunting.Q_HARMONICS])
        f_w = np.maximum(wob, wob_open) * np.abs(m_an[:, 0])
    tilt = f_w / decay if inp.mode == "rate" else f_w
    ws = math.sqrt(inp.gravity / inp.radius)
    v = inp.gravity * tilt * min(inp.duration, 1.0 / ws)
    pos = inp.gravity * tilt * min(0.5 * inp.duration**2, 2.0 / ws**2)
    extra = (f_w, tilt, v, pos, pos)
    return rtol, tuple(f + e for f, e in zip(floors, extra, strict=True))


def judge(inp: GyroInputs, m_og: np.ndarray, m_an: np.ndarray) -> dict[str, np.ndarray]:
    """The tiers' agreement per engine column and sample: |ode - analytic| over its
    tolerance, TIER_RTOL of the analytic value plus the ripple the analytic tier leaves out
    of its reading, as it reaches each metric.

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    m_og, m_an : numpy.ndarray
        The ODE and the analytic tier's metrics (n, 5) [SI].

    Returns
    -------
    dict
        Column -> (n,) [-], at most 1 where the tiers agree.
    """
    const = inp.const
    ripple = ripple_bound(inp.g, const, inp.mission, inp.lines[0], inp.lines[1], inp.lines[2], inp.compliance)
    agreement = {}
    # the ripple's floor for the reading and tilt, and what it does integrated once
    # (velocity, g ripple / omega) and twice (position, g ripple / omega^2); with the
    # loop closed the servo turns the reading's ripple into a drift ripple
    # beta |G| ripple / |G_d|, which the platform angle and tilt take divided by omega
    g_w = inp.gravity / const.omega
    if inp.modes is not None:
        rate_ripple = inp.beta * ripple * np.abs(const.gain / const.gain_d)
        tilt_ripple = rate_ripple / const.omega
        gyro_ripple = rate_ripple if inp.mode == "rate" else tilt_ripple
        floors = (gyro_ripple, tilt_ripple, g_w * tilt_ripple, g_w * tilt_ripple / const.omega,
                  g_w * tilt_ripple / const.omega)
    else:
        floors = (ripple, ripple, g_w * ripple, g_w * ripple / const.omega, g_w * ripple / const.omega)
    # a final value can be near zero by cancellation (a whole Schuler period after a
    # step): it is judged against the trajectory's size too, the ODE tier's position
    # accuracy of 2.2e-6 of its peak with a margin (FINAL_RTOL)
    floors = (*floors[:4], floors[4] + FINAL_RTOL * np.abs(m_an[:, 3]))
    rtol = TIER_RTOL
    if inp.hunting is not None:
        rtol, floors = _hunting_allowance(inp, m_an, floors)
    for j, name in enumerate(ENGINE_COLUMNS):
        tol = rtol * np.abs(m_an[:, j]) + floors[j] + 1e-300
        agreement[name] = np.abs(m_og[:, j] - m_an[:, j]) / tol
    return agreement


@dataclass(frozen=True)
class GyroOutput:
    """What the gyro stage hands on: the oscillogyro's and the conventional gyro's metrics
    (n, 5) (metrics.ENGINE_COLUMNS) and histories, and for an ODE run without turn rates the
    tiers' agreement (judge)."""

    metrics: np.ndarray
    histories: Histories | None
    conventional: np.ndarray
    conventional_histories: Histories | None
    agreement: dict[str, np.ndarray] | None


def gyro_stage(inp: GyroInputs, keep: bool, moments: bool) -> GyroOutput:
    """Both gyros through the block's tier (the ODE tier judged by the analytic one).

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    keep : bool
        Keep the histories.
    moments : bool
        Keep W's moments over each output interval (with keep).

    Returns
    -------
    GyroOutput
    """
    agreement = None
    if inp.tier == "ode":
        m_og, h_og = run_ode(inp, keep, moments)
        if not inp.turning:  # the judge: the analytic tier on the same samples
            m_an, _ = run_analytic(inp, False, False, False)
            agreement = judge(inp, m_og, m_an)
    else:
        m_og, h_og = run_analytic(inp, False, keep, moments)
    m_cv, h_cv = run_analytic(inp, True, keep, moments)
    return GyroOutput(m_og, h_og, m_cv, h_cv, agreement)


#: the run's first samples, on which run.ode_tolerance's step is measured (one block of lanes)
PILOT_SAMPLES = 8
#: a step is tried at most this many times
PILOT_TRIES = 6
#: each next step aims at this fraction of the tolerance
PILOT_AIM = 0.7


def step_phase(profile: MissionProfile) -> float:
    """The ODE tier's step in radians of the fastest frequency: STEP_PHASE, or the one
    chosen for run.ode_tolerance (resolve_step; chosen here when the profile has not been
    resolved).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    float
        [rad].
    """
    chosen = resolve_step(profile).run.step_phase
    return STEP_PHASE if chosen is None else chosen


def resolve_step(profile: MissionProfile) -> MissionProfile:
    """The profile with the ODE tier's step for run.ode_tolerance chosen once
    (run.step_phase and run.step_error; choose_step), so that the chunks of a run do not
    choose it again. Unchanged without the tolerance or on the analytic tier.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    MissionProfile
    """
    r = profile.run
    if r.model != "ode" or r.ode_tolerance is None or r.step_phase is not None:
        return profile
    phase, err = choose_step(profile)
    return dataclasses.replace(profile, run=dataclasses.replace(r, step_phase=phase, step_error=err))


def _pilot_reading(profile: MissionProfile, samples: SampleSet, phase: float) -> np.ndarray:
    """The samples' readings W at the output times, with a step of phase radians."""
    p = dataclasses.replace(profile, run=dataclasses.replace(profile.run, step_phase=phase))
    _, h = run_ode(gyro_inputs(p, samples), True, False)
    assert h is not None
    return h.w


def _pilot_error(w: np.ndarray, ref: np.ndarray) -> float:
    """The largest error of the readings w against ref, relative to each sample's peak of ref
    (samples that read nothing are left out)."""
    peak = np.max(np.abs(ref), axis=1)
    live = peak > 0
    if not live.any():
        return 0.0
    return float(np.max(np.max(np.abs(w - ref), axis=1)[live] / peak[live]))


def choose_step(profile: MissionProfile) -> tuple[float, float]:
    """The longest step, up to MAX_STEP_PHASE, whose error meets run.ode_tolerance on the
    run's first PILOT_SAMPLES samples: its difference from the readings at half the shortest
    step tried (or less), whose own error is 2^-8 of it or less (the method is of order 8).
    The first try is STEP_PHASE; each next one is scaled from the error measured as the
    error scales, h^8, aiming at PILOT_AIM of the tolerance, until it would not be longer
    than the longest met. Refused (ProfileError) when none of PILOT_TRIES steps meets it.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    phase : float
        The step in radians of the fastest frequency [rad].
    error : float
        Its error measured on those samples, relative to their peak readings [-].
    """
    tol = profile.run.ode_tolerance
    assert tol is not None
    samples = draw(profile, 0, PILOT_SAMPLES)
    phase, lo, hi, tried = STEP_PHASE, None, MAX_STEP_PHASE * 1.02, []
    ref_phase = phase / 2  # the reference: at half the shortest step tried, or shorter
    ref = _pilot_reading(profile, samples, ref_phase)
    for _ in range(PILOT_TRIES):
        if ref_phase > phase / 2:
            ref_phase, ref = phase / 2, _pilot_reading(profile, samples, phase / 2)
        err = _pilot_error(_pilot_reading(profile, samples, phase), ref)
        tried.append(f"{err:.2g} at {phase:.3g} rad")
        if err <= tol:
            lo = (phase, err)
        else:
            hi = phase
        # the next try: the h^8 law's, aimed at PILOT_AIM of the tolerance, kept inside the
        # bracket of the longest step met and the shortest one not met (its middle otherwise)
        guess = phase * ((PILOT_AIM * tol / err) ** 0.125 if err > 0 else np.inf)
        floor = lo[0] if lo else 0.0
        phase = min(MAX_STEP_PHASE, guess if floor < guess < hi else math.sqrt(max(floor, 0.1 * hi) * hi))
        if lo and phase <= 1.02 * lo[0]:
            break
    if lo:
        return lo
    line = next((i + 1 for i, text in enumerate(profile.text.splitlines())
                 if re.search(r"\bode_tolerance\s*:", text.split("#")[0])), None)
    raise ProfileError([Problem("run.ode_tolerance", line, f"{tol:g} is not met by the ODE tier on the run's first "
                                f"{PILOT_SAMPLES} samples: it measured {'; '.join(tried)} (of the fastest frequency). "
                                "Give a larger tolerance")], profile.source)


def hunt_array(inp: GyroInputs) -> np.ndarray:
    """The ODE tier's spin hunting (engine.ode.Gyro.hunt), psi' = omega (1 + h sin(nu t +
    phi_h)): omega h [rad/s], nu [rad/s], omega h / nu [rad], 1.0 for the shaft's reference
    (0.0 the drive's) and phi_h [rad] per sample (n, 5); zeros without hunting."""
    hunt = np.zeros((inp.n, 5))
    if inp.hunting is not None:
        h_amp, h_nu, h_ref, h_ph = inp.hunting
        hunt[:, 0] = inp.const.omega * h_amp
        hunt[:, 1] = h_nu
        hunt[:, 2] = inp.const.omega * h_amp / h_nu
        hunt[:, 3] = 1.0 if h_ref == "shaft" else 0.0
        hunt[:, 4] = h_ph
    return hunt


def start_constants(inp: GyroInputs, mzB0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                  loop.LoopModes | None]:
    """The ODE tier's steady start at the temperature at t = 0: the gyro's modal constants at
    dT(0) (engine.temperature.modal_at) and, with the loop closed and a damping or stiffness
    coefficient, the closed loop's modes with their eigenvectors there, the gyro at dT(0) in
    the servo as calibrated (gyro.loop.loop_modes' matrices); at calibration inp.const's and
    inp.modes.

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    mzB0 : numpy.ndarray
        m z_c / B at t = 0 with the hinge compliance's term (n,) [1/m].

    Returns
    -------
    lam, b, mxB, mzB : numpy.ndarray
        (n,) [1/s, s, 1/m, 1/m], lam and b complex.
    modes : LoopModes or None
        The closed loop for the steady start (None open loop).
    """
    const, modes, lev0 = inp.const, inp.modes, inp.mission.lev[:, 0, :]
    if not inp.temperature.active:
        return const.lam, const.b, const.mxB, mzB0, modes
    tco = inp.temperature.analytic(inp.g, -const.lam.real)
    lam0, b0, mxB0, mzT = modal_at(const.lam, const.mxB, const.mzB, tco, lev0[:, 6])
    if modes is not None and inp.start == "steady" and np.any(tco[:, :2] * lev0[:, 6:7]):
        p0 = np.abs(lam0)
        at0 = dataclasses.replace(const, p=p0, zeta=-lam0.real / p0, lam=lam0, mu=lam0 - 1j * const.omega, b=b0)
        modes = loop.loop_modes(at0, None, vectors=True, matrices=modes.servo)
    return lam0, b0, mxB0, mzB0 + (mzT - const.mzB), modes


def run_ode(inp: GyroInputs, keep: bool, moments: bool) -> tuple[np.ndarray, Histories | None]:
    """The ODE tier: eq. (2), the demodulator and the Schuler loop integrated together
    (with inp.modes, the platform servo too).

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    keep : bool
        Keep the histories.
    moments : bool
        Keep W's moments over each output interval (with keep).

    Returns
    -------
    metrics : numpy.ndarray
        (n, 5) in metrics.ENGINE_COLUMNS order [SI].
    histories : Histories or None
    """
    g, const, modes, mis, t_out = inp.g, inp.const, inp.modes, inp.mission, inp.t_out
    sign = 1.0 if modes is not None else -1.0  # open loop the kernel carries minus the reading (run_analytic)
    axes, amp, nu, ph = inp.lines
    vib_terms = inp.terms
    fp, fr = inp.filt
    n = const.omega.size
    rate_mode = inp.mode == "rate"
    nf = fp.shape[1]

    def full(x: Any) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n,)))

    sm = modes.servo if modes is not None else None
    nsv = sm.c.size if sm is not None else 0
    y0 = np.zeros((n, N_STATE_FIXED + 2 * nf + 2 * nsv))
    y0[:, 4] = inp.tilt0
    spin = np.exp(1j * inp.psi0)  # the rotor's angle at t = 0: the lateral force's phase
    # the hinge compliance at the force held at t = 0: -m z_c f_perp gains m^2 (c_z - c_r) f_Z f_perp,
    # each line its products with the static force (engine.compliance.steady_forcing)
    mzB0, vib_terms = steady_forcing(inp.compliance, const.mzB, mis.lev[:, 0, :], vib_terms)
    lam0, b0, mxB0, mzB0, start_modes = start_constants(inp, mzB0)
    if inp.start == "steady" and modes is not None and start_modes is not None:
        lev0 = mis.lev[:, 0, :] if mis.lev.shape[0] == n else np.repeat(mis.lev[:, 0, :], n, axis=0)
        alpha = np.concatenate([(mxB0 * lev0[:, 0])[:, None],
                                (-mzB0 * (lev0[:, 2] - 1j * lev0[:, 4]) * spin)[:, None], vib_terms[0]], axis=1)
        freq = np.concatenate([0 * const.omega[:, None], const.omega[:, None], vib_terms[1]], axis=1)
        x = loop.steady_state(start_modes, alpha, freq, inp.torque, const.omega)  # the level at t = 0 held
        y0[:, 0:2] = x[:, 0:2]
        y0[:, 6:6 + 2 * nf] = x[:, 2:2 + 2 * nf]
        if nsv:  # the servo's states carried by e^{i psi} in the loop's matrix: at t = 0, by e^{i psi0}
            sig = (x[:, 2 + 2 * nf::2] + 1j * x[:, 3 + 2 * nf::2]) * np.conj(spin)[:, None]
            y0[:, 6 + 2 * nf::2] = sig.real
            y0[:, 7 + 2 * nf::2] = sig.imag
    elif inp.start == "steady":
        q, z, u, _ = linear_steady_state(lam0, const.omega, b0, const.K, mxB0, mzB0, spin,
                                         mis.lev[:, 0, :6], mis.rates[:, 0, :], *vib_terms, (fp, fr))
        y0[:, 0] = 2 * q.real
        y0[:, 1] = 2 * (lam0 * q).real
        y0[:, 6::2] = z.real
        y0[:, 7::2] = z.imag
        if not rate_mode:  # aligned to the mean reading, as in the analytic tier (the platform at minus it)
            y0[:, 4] -= (u / const.gain).imag
    nv = len(axes)
    vaxis = np.array([LINE_AXES.index(a) for a in axes], dtype=np.int64)
    vamp, vnu, vph = (np.stack(x, axis=1) if nv else np.zeros((n, 0)) for x in (amp, nu, ph))
    h = step_for(const.p, const.omega, vnu, inp.step_phase)
    nh = t_out.size if keep else 0
    metrics = np.zeros((n, len(ENGINE_COLUMNS)))
    hw = np.zeros((n, nh), np.complex128)
    ht, hv, hs = (np.zeros((n, nh)) for _ in range(3))
    hm = np.zeros((n, t_out.size - 1 if keep and moments else 0, N_LIN_MOMENTS), np.complex128)
    # blocks of up to LANES samples, small enough that every thread gets one
    lanes = int(min(LANES, 8 * -(-n // (8 * numba.get_num_threads()))))
    empty = np.zeros((n, 0))
    integrate(ode.Setting(lanes, rate_mode, modes is not None, inp.turning, inp.hunting is not None),
              ode.Gyro(full(g["B"]), full(g["C"] - g["A"]), full(g["stiffness"]), full(2 * const.zeta * g["B"] * const.p),
                       full(g["mass"] * g["x_c"]), full(g["mass"] * g["z_c"]), full(const.omega), full(const.p),
                       full(const.zeta), modes.kappa if modes is not None else sign / const.gain, fp, fr,
                       full(inp.psi0), *servo_arrays(sm, inp.torque * np.conj(spin), n), full(inp.compliance.mmdc),
                       inp.temperature.ode(g, full(2 * const.zeta * g["B"] * const.p)) if inp.temperature.active
                       else np.zeros((n, 4)),
                       hunt_array(inp)),
              Mission(mis.tp, mis.lev, mis.rates, vaxis, vamp, vnu, vph, empty, empty),
              Platform(inp.gravity, inp.radius, full(inp.tilt0), full(inp.bias)),
              ode.Start(y0, h, t_out), Outputs(metrics, hw, ht, hv, hs, hm))
    hw *= sign  # the reading again
    hm *= sign
    return metrics, (Histories(t_out, hw, ht, hv, hs, hm if moments else None) if keep else None)
