"""The gyro as its datasheet: coefficients of the specification standard's model equation
(IEEE Std 813, two-degree-of-freedom tuned-rotor gyros), derived from the instrument's
physics at the profile's nominal values and over its dispersion.

One sign convention throughout, the standard's model equation (IEEE Std 1431/813): output =
input rate + drift. A drift D turns a platform servoed to the gyro at -D, whether D is a
coefficient here, a term of gyro.errors, or the physics of the run: a bias equal to a
coefficient times a force drifts the platform as the force does (tests/physics/test_sign.py).

Each coefficient says how it was obtained. So far:

* **g-sensitive drift** about X per f_X and about Y per f_Y, D = -m z_c / H_eff with
  H_eff = (B + C - A) omega (closed form). In eq. (2) the offset's torque -m z_c f_perp turns
  with the rotor as a case rate does, (B + C - A) omega Omega_1, so a steady specific force
  across the spin axis reads as the rate -m z_c f / H_eff. The cross terms (about X per f_Y)
  are zero in this model. That is the instrument's coefficient, the open loop's reading.
* **the servoed platform's g-sensitive drift** (ins.platform_loop: closed): its steady drift
  per f_X, a direct part (about X) and a cross part (about Y), from the analytic tier in the
  steady state of a lateral force, stated as the gyro drift that turns the platform so (the
  platform turns at minus it). It is the share F that gyro.loop's final-value theorem gives,
  applied to D: the type-2 servo hands the instrument's coefficient on whole (F = 1); the
  proportional law keeps |F| = 0.71 of it for OG1 at 12 rad/s, turned by 135 degrees (the
  residual spring of a detuned rotor against a type-1 loop). tests/physics/test_datasheet.py checks
  both coefficients against the ODE tier for both laws.
* **the servo**: its bandwidth, integral and motor corners and phase margin (gyro.loop.Servo),
  and for the type-2 servo the platform angle a constant gimbal torque leaves per N m, about
  the torque's axis and across it: 1 / the loop's stiffness (gyro.loop.stiffness).
* **axial acceleration**: no steady drift. The static deflection m x_c f_z / (B p^2) is fixed
  in the rotor, so it is at omega in the case frame and the demodulator removes it. What
  remains is the transient of an axial step, stated per g: its peak indicated error (the
  analytic tier on a 1 g step from rest, through the loop ins.platform_loop chooses) and its
  5 % decay time ln 20 / (zeta p).
* **scale factor** |G| and **output-axis rotation** arg G of the pick-off before calibration
  (closed form, gyro.params). oscbudget calibrates both out of the reading; a datasheet
  states them.
* **tuning**: the detuning p_d - omega.
* **spin hunting** (gyro.spin_hunting, hunting_rows): the spin rate's swing omega h moves p
  by dp/domega = (C - A) omega / (B p) of it, so the detuning p - omega by (dp/domega - 1)
  omega h; the reading of a steady rate is multiplied by R_0 + R_+ e^{i nu t} + R_- e^{-i nu t}
  (gyro.hunting): the steady scale-factor error Re(R_0 - 1) and cross-coupling Im(R_0 - 1),
  and the output axis's wobble |R_+| + |R_-| at nu, through the demodulator's low-pass.

* **the scale factor against rate** (a rate gyro): a rate table by the ODE tier, steady turns
  at the rates that swing the bar by SWEEP_SWINGS; at each the scale-factor error and the
  cross-axis coupling, and over them the nonlinearity (IEEE Std 528: the largest deviation
  from the least-squares line, of full scale). Eq. 2's softening detunes the resonance as
  the swing grows; tests/physics/test_datasheet.py checks the readings against harmonic balance.
* **g^2 terms** (gyro.compliance): the hinge's translational compliance c_z along the spin
  axis and c_r across it moves the mass centre under the load -m f to (x_c - c_r m f_x, .,
  z_c - c_z m f_z), and the hinge torque gains m^2 (c_z - c_r) f_x f_z: the z_c torque with
  z_c replaced by z_c - m (c_z - c_r) f_Z. The anisoelastic drift is therefore
  +m^2 (c_z - c_r) / H_eff about X per f_Z f_X (and about Y per f_Z f_Y), zero when
  c_z = c_r (the mass centre then moves along f, and r x f gains nothing). The same
  coefficient rectifies correlated axial and lateral vibration: per unit mean product
  a_z a_x cos(phi_z - phi_x) / 2 = 1 g^2 of two sines at one frequency nu away from omega.
  With the loop closed the servoed platform's share comes from the analytic tier (the steady
  f = (1, 0, 1) g less f = (1, 0, 0) g); the type-2 servo hands it on whole.
  The rigid rotor's parametric terms make a product of forces too: m x_c f_perp sin(theta)
  acting on the static deflection m x_c f_Z / (B p^2), of order (m x_c)^2 f_Z f_perp /
  (B p^2 H_eff), 1e-6 of the g-drift of a 0.3 um z_c for OG1; it is not stated.

* **vibration rectification** (closed form, vibration.line_mean_square): the steady reading
  of a sine along the spin axis at omega and across it at 2 omega, where the demodulated
  reading is steady (across it at 0 it is the g-sensitive drift); and the RMS reading of a
  flat random vibration on each axis through the reading windows. tests/physics/test_datasheet.py
  checks the lines against the ODE tier.
* **angular vibration** (angular_rectification): a case rate about X or Y at 2 omega reads
  as a steady rate of |C - A - B| / (2 (B + C - A)) of its amplitude (0.130 for OG3, 0.040
  for OG1), in every mode and loop, since it forces the bar at omega as a steady rate does;
  per angle amplitude 2 omega times that; and the RMS reading of a flat PSD of the case's
  rate through its window at 2 omega (a random angular vibration has no mean reading).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from oscbudget.analyses import allan
from oscbudget.analyses.stats import quantile_ci
from oscbudget.config.distributions import Dist, nominal
from oscbudget.config.fields import GYRO_PARAMETERS
from oscbudget.config.schema import MissionProfile, MotionSpec, MotionTable, RandomVibration, Segment
from oscbudget.config.units import G0
from oscbudget.engine.vibration import line_mean_square, vibration_noise_rms
from oscbudget.gyro import hunting, loop
from oscbudget.montecarlo.run import chunk_size, nav_plan, simulate
from oscbudget.montecarlo.tiers import GyroInputs, first_metric, gyro_inputs, hunting_ratios, output_times, servo
from oscbudget.sampling import SampleSet, draw

#: arcseconds per radian, and so deg/h per rad/s
ARCSEC = 180.0 / math.pi * 3600.0
DEG_H = ARCSEC
#: the axial step's length, in nominal 5 % decay times (bounded to 1 .. 120 s)
STEP_DECAYS = 3.0
#: samples of the datasheet a run's summary.json and report carry (at most the run's own)
REPORT_SAMPLES = 1000
#: points per reading window of the random-vibration rows: the tangent substitution resolves
#: the Lorentzian with few (fighter-climb's 1,000 gyros: within 4e-5 of 1,201 points, the
#: fourth figure the datasheet prints, and 20x faster)
RANDOM_GRID = 101
#: the rate sweep's bar swings [rad]: the rates that swing the calibrated bar this far
SWEEP_SWINGS = (0.003, 0.01, 0.03, 0.06)
#: the rate sweep's length in time constants 1 / (zeta p), and its samples (the ODE tier's)
SWEEP_CONSTANTS, SWEEP_SAMPLES = 9.0, 100


@dataclass(frozen=True)
class Coefficient:
    """One line of the datasheet: key; label; unit, the unit it is shown in, and scale, the
    shown value per SI value; method, how it was obtained; values (n,) per sample [SI]."""

    key: str
    label: str
    unit: str
    scale: float
    method: str
    values: np.ndarray


def _with_motion(profile: MissionProfile, duration: float, start: str, a: tuple[float, float, float],
                 step: float) -> MissionProfile:
    """The profile's gyro, platform and loop under a constant specific force a = (a_x, a_y,
    a_z) [m/s^2] for duration [s], from start (rest | steady), by the analytic tier."""
    return dataclasses.replace(
        profile,
        motion=MotionSpec(duration=duration, start=start,
                          segments=(Segment(until=duration, a_x=a[0], a_y=a[1], a_z=a[2], ramp=0.0),),
                          table=None, vibration=()),
        run=dataclasses.replace(profile.run, model="analytic", output_step=step),
    )


def _platform_drift(profile: MissionProfile, samples: SampleSet, a_z: float = 0.0) -> np.ndarray:
    """The servoed platform's steady g-drift per unit f_X as the gyro drift that turns it so,
    complex (about X, about Y) per sample [rad/s per m/s^2]: minus the platform's rate (IEEE
    Std 1431's output = input + drift, which a servo nulls), the analytic tier in the steady
    state of f_X = 1 g (and f_Z = a_z [m/s^2]). A bias of this times the force drifts the
    platform as the force does."""
    out = simulate(_with_motion(profile, 1.0, "steady", (G0, 0.0, a_z), 0.5), samples, navigate=False,
                   histories=True)
    assert out.histories is not None
    w = -out.histories.w[:, -1] / G0  # W = X - i Y, the platform's rate
    return np.asarray(w.real - 1j * w.imag)


def servo_lines(profile: MissionProfile, const: Any) -> list[Coefficient]:
    """The platform servo's design (gyro.loop.Servo) and, for a type-2 servo, the loop's
    static stiffness against a constant gimbal torque as the platform angle it leaves per
    N m, about the torque's axis and across it (gyro.loop.stiffness: the final-value theorem;
    tests/physics/test_servo.py checks it against both tiers).

    Parameters
    ----------
    profile : MissionProfile
        A closed loop's profile.
    const : GyroConstants
        The samples' gyros.

    Returns
    -------
    list of Coefficient
    """
    sv = servo(profile)
    n = const.omega.size
    design = f"{sv.kind} servo (gyro.loop.Servo)"
    out = [Coefficient("servo_bandwidth", f"platform servo bandwidth ({sv.kind})", "rad/s", 1.0, design,
                       np.full(n, sv.bandwidth))]
    if not sv.states:
        return out
    angle = 1.0 / loop.stiffness(const, sv)  # Theta_X - i Theta_Y per (T_X - i T_Y)
    how = "closed form T / S, S = J omega_m omega_i (1 + beta P_0) (gyro.loop.stiffness)"
    return out + [
        Coefficient("servo_integral_corner", "servo integral corner: the closed loop's slowest pole", "rad/s", 1.0,
                    design, np.full(n, sv.integral_corner)),
        Coefficient("servo_motor_corner", "torque motor's corner D / J", "rad/s", 1.0, design,
                    np.full(n, sv.motor_corner)),
        Coefficient("servo_phase_margin", "servo phase margin at its bandwidth (free rotor, after the "
                    "demodulator's delay)", "deg", 180.0 / math.pi, design, np.full(n, sv.phase_margin)),
        Coefficient("platform_torque_angle", "platform angle about X per N m of constant gimbal torque about X "
                    "(and Y per Y): 1 / the loop's stiffness", "urad/(mN*m)", 1e3, how, angle.real),
        Coefficient("platform_torque_angle_cross", "platform angle about Y per N m of gimbal torque about X (and "
                    "-X per Y)", "urad/(mN*m)", 1e3, how, -angle.imag),
    ]


def _axial_step(profile: MissionProfile, samples: SampleSet, decay: np.ndarray) -> tuple[np.ndarray, float]:
    """The peak indicated error of a 1 g axial step from rest, per sample [rad or rad/s],
    through the profile's own platform loop, and the step's length [s]; decay (n,) the 5 %
    decay times [s]."""
    duration = float(np.clip(STEP_DECAYS * np.median(decay), 1.0, 120.0))
    out = simulate(_with_motion(profile, duration, "rest", (0.0, 0.0, G0), duration / 20), samples, navigate=False)
    return out.metrics[first_metric(profile)], duration


def _at_nominal(profile: MissionProfile) -> MissionProfile:
    """The profile with the gyro's parameters at their nominal values."""
    g: dict[str, Any] = {k: nominal(getattr(profile.gyro, k)) for k in GYRO_PARAMETERS}
    c = profile.gyro.compliance
    hinge = dataclasses.replace(c, axial=nominal(c.axial), radial=nominal(c.radial))
    tc = profile.gyro.temperature_coefficients
    temp = dataclasses.replace(tc, **{f.name: nominal(getattr(tc, f.name)) for f in dataclasses.fields(tc)})
    sh = profile.gyro.spin_hunting
    hunt = None if sh is None else dataclasses.replace(sh, amplitude=nominal(sh.amplitude),
                                                       frequency=nominal(sh.frequency))
    return dataclasses.replace(profile, gyro=dataclasses.replace(profile.gyro, **g, compliance=hinge,
                                                                 temperature_coefficients=temp, spin_hunting=hunt))


def _compliant(profile: MissionProfile) -> bool:
    """Whether the profile gives the hinge a compliance (a nonzero or dispersed one)."""
    c = profile.gyro.compliance
    return any(isinstance(v, Dist) or v != 0 for v in (c.axial, c.radial))


def sweep_rates(profile: MissionProfile) -> np.ndarray:
    """The rate sweep's rates: those that swing the nominal gyro's bar by SWEEP_SWINGS.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    numpy.ndarray
        [rad/s].
    """
    at_nominal = _at_nominal(profile)
    c = gyro_inputs(at_nominal, draw(at_nominal, 0, 1)).const
    return np.array(SWEEP_SWINGS) / float(np.abs(c.gain[0]))


def rate_response(profile: MissionProfile, samples: SampleSet) -> list[Coefficient]:
    """A rate gyro on a rate table, by the ODE tier: at each sweep rate about Y, the steady
    reading on the turn's axis over the rate (its scale-factor error against the calibration)
    and across it (the cross-axis coupling); and the scale factor's nonlinearity as IEEE Std
    528 defines it: the largest deviation of the readings from their least-squares straight
    line, over the full-scale reading (the top rate). The reading is odd in the rate, so the
    line through +-Omega passes through zero. The error comes from eq. 2's softening, (C - A)
    omega^2 (sin theta cos theta - theta), which detunes the resonance as the swing grows.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    list of Coefficient
        None for a displacement gyro (empty).
    """
    if profile.gyro.mode != "rate":
        return []
    rates = sweep_rates(profile)
    m = min(len(samples), SWEEP_SAMPLES)
    few = samples.slice(0, m)
    c = gyro_inputs(profile, few).const
    duration = float(SWEEP_CONSTANTS / np.min(c.zeta * c.p))
    on, across = [], []
    for om in rates:
        t = np.array([0.0, duration])
        table = MotionTable(path="<rate table>", t=t, a_x=np.zeros(2), a_y=np.zeros(2), a_z=np.full(2, G0),
                            rate_x=np.zeros(2), rate_y=np.full(2, om), has_rates=True)
        prof = dataclasses.replace(
            profile, motion=MotionSpec(duration=duration, start="steady", segments=None, table=table, vibration=()),
            ins=dataclasses.replace(profile.ins, platform_loop="open", servo_bandwidth=None, aiding=None),
            run=dataclasses.replace(profile.run, model="ode", output_step=duration / 10))
        h = simulate(prof, few, navigate=False, histories=True).histories
        assert h is not None
        reading = 1.0 + h.w[:, -1] / (-1j * om)  # (Y + i X) / Omega: on the turn's axis, and across it
        on.append(reading.real - 1.0)
        across.append(reading.imag)
    err = np.array(on)  # (rates, m)
    out = rates[:, None] * (1.0 + err)  # the readings on the turn's axis
    slope = (rates @ out) / (rates @ rates)
    nonlinearity = np.max(np.abs(out - slope * rates[:, None]), axis=0) / (slope * rates[-1])
    how = f"ODE tier, steady turns about Y on a rate table, {duration:.3g} s each"
    rows = [Coefficient("scale_factor_nonlinearity", f"scale-factor nonlinearity up to {math.degrees(rates[-1]):.3g} "
                        "deg/s: the largest deviation from the least-squares line, of full scale", "ppm", 1e6, how,
                        nonlinearity)]
    for j, om in enumerate(rates):
        at = f"{math.degrees(om):.3g} deg/s"
        rows += [Coefficient(f"scale_factor_error_{j + 1}", f"scale-factor error at {at} (swing "
                             f"{SWEEP_SWINGS[j]:g} rad)", "ppm", 1e6, how, err[j]),
                 Coefficient(f"cross_coupling_{j + 1}", f"cross-axis coupling at {at}: reading about X per rate "
                             "about Y", "ppm", 1e6, how, np.array(across[j]))]
    return rows


def rectification(profile: MissionProfile, inp: GyroInputs) -> list[Coefficient]:
    """Vibration rectification in closed form (vibration.line_mean_square, the analytic tier's
    steady reading of one sine line): per sample the steady reading of a unit sine at the
    frequencies where the demodulated reading is steady, axial at omega and lateral at 2
    omega (lateral at 0 is the g-sensitive drift), and the RMS reading of a flat unit PSD on
    each axis (vibration.vibration_noise_rms over the reading windows). Each sample at its
    own spin rate. With the loop closed, the platform's drift.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    inp : GyroInputs
        The block's inputs.

    Returns
    -------
    list of Coefficient
    """
    c, (fp, fr) = inp.const, inp.filt
    drift = profile.drift_output
    unit, scale = ("deg/h/g", DEG_H * G0) if drift else ("arcsec/g", ARCSEC * G0)
    what = "platform drift" if profile.ins.closed else ("rate reading" if drift else "angle reading")
    how = "closed form: the analytic tier's steady reading of the line (vibration.line_mean_square)"
    rows = []
    for key, axis, k in (("rectification_axial", "z", 1.0), ("rectification_lateral", "x", 2.0)):
        m = line_mean_square(c, fp, fr, axis, (k * c.omega)[:, None], inp.modes)[:, 0]
        rows.append(Coefficient(key, f"steady {what} of a sine along {axis} at {k:g} omega, per g of amplitude",
                                unit, scale, how, np.sqrt(m)))
    for key, axis in (("random_axial", "z"), ("random_lateral", "x")):
        band = RandomVibration(axis=axis, nu=(1e-3 * float(np.min(c.omega)), 3.0 * float(np.max(c.omega))),
                               psd=(1.0, 1.0), path="<datasheet>")
        rms = vibration_noise_rms((band,), c, fp, fr, inp.modes, inp.beta, n_grid=RANDOM_GRID)
        rows.append(Coefficient(key, f"RMS {what} of flat random vibration along {axis}, per g/sqrt(Hz)",
                                unit.replace("/g", "/(g/sqrt(Hz))"), scale,
                                "closed form: the PSD through the reading windows (vibration.vibration_noise_rms)", rms))
    return rows + angular_rectification(inp, what, drift)


def angular_rectification(inp: GyroInputs, what: str, drift: bool) -> list[Coefficient]:
    """An angular vibration's rectification: the steady reading of a unit rate line about x
    at 2 omega over the steady reading of a unit steady rate about x, both the analytic
    tier's (vibration.line_mean_square; a steady rate is the line at nu = 0, phase pi / 2),
    so the equivalent input rate per unit rate amplitude whatever the mode and the loop. The
    closed form it meets is |C - A - B| / (2 (B + C - A)) (docs/physics.md), about y alike.
    Per angle amplitude at 2 omega it is 2 omega times that. And the RMS reading of a flat
    unit PSD of the case's rate about x, through its window at 2 omega.

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.
    what : str
        What the output is (rate reading, angle reading, platform drift).
    drift : bool
        Whether the output is a rate (else an angle).

    Returns
    -------
    list of Coefficient
    """
    c, (fp, fr), modes = inp.const, inp.filt, inp.modes
    at_2w = line_mean_square(c, fp, fr, "rx", (2.0 * c.omega)[:, None], modes)[:, 0]
    steady = line_mean_square(c, fp, fr, "rx", np.zeros((c.omega.size, 1)), modes, phase=0.5 * math.pi)[:, 0]
    ratio = np.sqrt(at_2w / steady)
    how = ("the analytic tier's steady reading of a rate line about x at 2 omega over that of a steady rate "
           "(vibration.line_mean_square)")
    band = RandomVibration(axis="x", nu=(1.0 * float(np.min(c.omega)), 3.0 * float(np.max(c.omega))), psd=(1.0, 1.0),
                           path="<datasheet>", kind="rate")
    rms = vibration_noise_rms((band,), c, fp, fr, modes, inp.beta, n_grid=RANDOM_GRID)
    unit, scale = ("deg/h/((deg/h)/sqrt(Hz))", 1.0) if drift else ("arcsec/((deg/h)/sqrt(Hz))", ARCSEC / DEG_H)
    return [
        Coefficient("rectification_angular", "steady rate an angular vibration about X (and about Y) at 2 omega reads "
                    "as, per unit rate amplitude", "-", 1.0, how, ratio),
        Coefficient("rectification_angular_angle", "the same per angle amplitude at 2 omega", "deg/h/urad",
                    DEG_H * 1e-6, "2 omega times the row above", 2.0 * c.omega * ratio),
        Coefficient("random_angular", f"RMS {what} of flat random angular vibration about X, per (deg/h)/sqrt(Hz)",
                    unit, scale, "closed form: the PSD through its window at 2 omega (vibration.vibration_noise_rms)",
                    rms),
    ]


def hunting_rows(inp: GyroInputs) -> list[Coefficient]:
    """The spin's hunting (gyro.spin_hunting), none without: the detuning's swing
    (dp/domega - 1) omega h, and of the reading of a steady rate as the demodulator gives it
    (gyro.hunting.read_ratios, perturbative: R_0 to second order in h, R_+- to first) the
    steady scale-factor error Re(R_0 - 1), the cross-coupling Im(R_0 - 1) (a rate about X read
    about Y as -Im(R_0 - 1) of it: a steady output-axis rotation) and the wobble's amplitude
    |R_+| + |R_-| at the hunting's frequency (the output axis's rotation, rad per rad).

    Parameters
    ----------
    inp : GyroInputs
        The block's inputs.

    Returns
    -------
    list of Coefficient
    """
    if inp.hunting is None:
        return []
    amp, nu_h, ref, _ = inp.hunting  # the rows do not depend on the hunt's phase
    c, g = inp.const, inp.g
    args = (g["A"], g["B"], g["C"], c.p, c.zeta, c.omega, amp, nu_h, ref)
    r0, rp, rm = hunting.read_ratios(*args, "rate")
    how = (f"closed form (gyro.hunting, {ref} reference): the steady reading of a steady rate, R_0 to second "
           "order in h, R_+- to first, through the demodulator's low-pass")
    return [
        Coefficient("hunting_detuning", "spin hunting's swing of the detuning p - omega, (dp/domega - 1) omega h",
                    "rad/s", 1.0, "closed form, p^2 = k / B + (C - A) omega^2 / B",
                    hunting.detuning_swing(g["A"], g["B"], g["C"], c.p, c.omega, amp)),
        Coefficient("hunting_scale_factor", "spin hunting's steady scale-factor error Re(R_0 - 1)", "ppm", 1e6, how,
                    np.real(r0 - 1.0)),
        Coefficient("hunting_cross_coupling", "spin hunting's steady cross-coupling Im(R_0 - 1) (output-axis rotation)",
                    "ppm", 1e6, how, np.imag(r0 - 1.0)),
        Coefficient("hunting_wobble", "spin hunting's output-axis wobble at its frequency, |R_+| + |R_-|",
                    "deg", 180.0 / math.pi, how, hunting.wobble(rp, rm)),
        *_platform_hunting_rows(inp),
    ]


def _platform_hunting_rows(inp: GyroInputs) -> list[Coefficient]:
    """With the platform loop closed, what the hunting does to the servoed platform's drift
    (montecarlo.tiers.hunting_ratios, the loop closed: gyro.hunting.closed_ratios, R_0 to
    second order in h, R_+- to first): its steady scale Re(R_0 - 1) and turn Im(R_0 - 1), and
    its wobble |R_+| + |R_-| at the hunting's frequency; none open loop."""
    if inp.modes is None:
        return []
    r = hunting_ratios(inp)  # R_q e^{i q phi_h}: the moduli and R_0 do not depend on the phase
    q = hunting.Q_HARMONICS
    r0, rp, rm = r[:, q], r[:, q + 1], r[:, q - 1]
    how = ("closed form (gyro.hunting.closed_ratios): the servoed platform's steady drift under hunting over "
           "the unhunted, through the loop's own response")
    return [
        Coefficient("platform_hunting_scale", "servoed platform's drift scaled by the hunting, Re(R_0 - 1)",
                    "ppm", 1e6, how, np.real(r0 - 1.0)),
        Coefficient("platform_hunting_turn", "servoed platform's drift turned by the hunting, Im(R_0 - 1)",
                    "ppm", 1e6, how, np.imag(r0 - 1.0)),
        Coefficient("platform_hunting_wobble", "servoed platform's drift wobble at the hunting's frequency, "
                    "|R_+| + |R_-|", "ppm", 1e6, how, hunting.wobble(rp, rm)),
    ]


def coefficients(profile: MissionProfile, samples: SampleSet, rate_table: bool = True,
                 compliant: bool | None = None) -> list[Coefficient]:
    """The datasheet's coefficients, per drawn sample.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.
    rate_table : bool
        Include the rate sweep (rate_response), which needs the ODE tier's kernel.
    compliant : bool, optional
        Include the servoed platform's g^2 row (a closed loop with a hinge compliance);
        by default where the profile gives a compliance.

    Returns
    -------
    list of Coefficient
        In the order the datasheet shows them.
    """
    inp = gyro_inputs(profile, samples)
    c, g = inp.const, inp.g
    drift = -g["mass"] * g["z_c"] / c.H  # rad/s per m/s^2
    rate = profile.gyro.mode == "rate"
    decay = math.log(20.0) / (c.zeta * c.p)
    peak, duration = _axial_step(profile, samples, decay)
    loop = "servoed platform" if profile.ins.closed else "open loop"
    sf_unit = "mrad/(rad/s)" if rate else "rad/rad"
    p_d = c.p * np.sqrt(1.0 - c.zeta**2)
    # the hinge compliance's anisoelastic drift, +m^2 (c_z - c_r) / H_eff per f_Z f_perp
    aniso = inp.compliance.mmdc / c.H
    servoed = []
    if profile.ins.closed:
        pd = _platform_drift(profile, samples)
        if _compliant(profile) if compliant is None else compliant:
            pa = (_platform_drift(profile, samples, G0) - pd) / G0
            extra = [Coefficient(
                "platform_anisoelastic_drift", "servoed platform's g^2 drift about X per f_Z f_X (and Y per f_Z f_Y), "
                "as a gyro drift", "deg/h/g^2", DEG_H * G0**2,
                "analytic tier, steady f = (1, 0, 1) g less (1, 0, 0) g through the platform servo", pa.real)]
        else:
            extra = []
        how = "analytic tier, steady f_X = 1 g through the platform servo (gyro.loop)"
        servoed = [
            Coefficient("platform_g_drift", "servoed platform's g-drift about X per f_X (and Y per f_Y), as a gyro "
                        "drift: the platform turns at minus it", "deg/h/g", DEG_H * G0, how, pd.real),
            Coefficient("platform_g_drift_cross", "servoed platform's g-drift about Y per f_X (and -X per f_Y), as "
                        "a gyro drift", "deg/h/g", DEG_H * G0, how, pd.imag),
            *extra,
            *servo_lines(profile, c),
        ]
    return [
        Coefficient("g_drift_x", "g-sensitive drift about X per f_X (and about Y per f_Y)", "deg/h/g",
                    DEG_H * G0, "closed form -m z_c / H_eff, H_eff = (B + C - A) omega (eq. 2, steady)", drift),
        Coefficient("g_drift_cross", "g-sensitive drift about X per f_Y (and about Y per f_X)", "deg/h/g",
                    DEG_H * G0, "zero in the rigid-rotor model (eq. 2)", np.zeros_like(drift)),
        *servoed,
        Coefficient("axial_drift", "steady drift per axial f_Z", "deg/h/g", DEG_H * G0,
                    "zero: the static deflection m x_c f_z / (B p^2) is at omega in the case frame and "
                    "demodulated away", np.zeros_like(drift)),
        Coefficient("axial_step_peak", f"peak {'rate' if rate else 'angle'} error of a 1 g axial step ({loop})",
                    "deg/h" if rate else "arcsec", DEG_H if rate else ARCSEC,
                    f"analytic tier, 1 g a_z step from rest, {duration:.3g} s", peak),
        Coefficient("decay_time", "5 % decay time of a transient", "s", 1.0, "closed form ln 20 / (zeta p)", decay),
        Coefficient("scale_factor", "pick-off scale factor |G| before calibration", sf_unit,
                    1e3 if rate else 1.0, "closed form (gyro.params)", np.abs(c.gain)),
        Coefficient("output_axis_rotation", "output-axis rotation arg G (cross-axis coupling of the raw pick-off)",
                    "deg", 180.0 / math.pi, "closed form (gyro.params)", np.angle(c.gain)),
        Coefficient("detuning", "detuning p_d - omega", "rad/s", 1.0, "closed form", p_d - c.omega),
        *hunting_rows(inp),
        Coefficient("anisoelastic_drift", "g^2 (anisoelastic) drift about X per f_Z f_X (and about Y per f_Z f_Y)",
                    "deg/h/g^2", DEG_H * G0**2, "closed form +m^2 (c_z - c_r) / H_eff, the hinge's compliance "
                    "(gyro.compliance; zero when c_z = c_r; module docstring)", aniso),
        Coefficient("rectification_correlated", "steady drift of correlated axial and lateral sines, per "
                    "a_z a_x cos(phi_z - phi_x) / 2 = 1 g^2 (nu away from omega)", "deg/h/g^2", DEG_H * G0**2,
                    "closed form +m^2 (c_z - c_r) / H_eff: the anisoelastic torque's mean", aniso),
        *rectification(profile, inp),
        *(temperature_rows(profile, inp) if profile.gyro.temperature_coefficients.given else []),
        *(rate_response(profile, samples) if rate_table else []),
    ]


def temperature_rows(profile: MissionProfile, inp: GyroInputs) -> list[Coefficient]:
    """The temperature coefficients (gyro.temperature_coefficients) per sample, first order
    about the calibration's temperature (docs/equations.md, "Temperature").

    Rate mode: G_r = K omega / D, D = p^2 - omega^2 + 2 i zeta p omega, so
    d ln G_r / dT = -(dD/dT) / D with dD/dT = k k_s / B + 2 i omega zeta p k_d: its real part
    the scale-factor TC (-k_d / (1 + (Delta / zeta p)^2) for the damping alone), its imaginary
    part the output axis's turn. Displacement mode: G_d = -i K omega / (2 p_d), so
    -d ln p_d / dT = -(k k_s / B - 2 k_d (zeta p)^2) / (2 p_d^2). The direct scale_factor
    coefficient adds to either. The bias TC is -m k_z / H_eff per g; open loop in rate mode
    the g-drift is also read through G_r(T) / G_r(0), which turns and scales it."""
    c, g, tt = inp.const, inp.g, inp.temperature
    zp = c.zeta * c.p
    rate = profile.gyro.mode == "rate"
    dD = tt.stiffness * g["stiffness"] / g["B"] + 2j * c.omega * zp * tt.damping
    D = c.p**2 - c.omega**2 + 2j * zp * c.omega
    p_d2 = c.p**2 - zp**2
    if rate:
        dlng = -dD / D
        sf, how = dlng.real, "closed form -Re(dD/dT / D), D = p^2 - omega^2 + 2 i zeta p omega, plus scale_factor"
    else:
        dlng = -(tt.stiffness * g["stiffness"] / g["B"] - 2 * tt.damping * zp**2) / (2 * p_d2) + 0j
        sf, how = dlng.real, "closed form -d ln p_d / dT (G_d = -i K omega / (2 p_d)), plus scale_factor"
    rows = [
        Coefficient("temperature_g_drift", "g-drift's temperature coefficient about X per f_X (and Y per f_Y), "
                    "from the z_c coefficient", "deg/h/g/K", DEG_H * G0, "closed form -m k_z / H_eff",
                    -g["mass"] * tt.z_c / c.H),
        Coefficient("temperature_scale_factor", "scale factor's temperature coefficient (calibrated at dT = 0)",
                    "ppm/K", 1e6, how, sf + tt.scale_factor),
        Coefficient("temperature_output_rotation", "output axis's turn per kelvin", "deg/K", 180.0 / math.pi,
                    "closed form -Im(dD/dT / D)" if rate else "zero: G_d's phase does not move", dlng.imag),
    ]
    if rate and not profile.ins.closed:
        drift = -g["mass"] * g["z_c"] / c.H * dlng  # D G_r(T) / G_r(0): W = X - i Y per f_X
        rows += [
            Coefficient("temperature_g_drift_turn", "open loop: the g-drift's change per kelvin about X per f_X, "
                        "read through G_r(T) / G_r(0)", "deg/h/g/K", DEG_H * G0,
                        "closed form -m z_c / H_eff times d ln G_r / dT (the type-2 closed loop removes it)",
                        drift.real),
            Coefficient("temperature_g_drift_turn_cross", "open loop: the same about Y per f_X (and -X per f_Y)",
                        "deg/h/g/K", DEG_H * G0, "closed form, as above", -drift.imag),
        ]
    return rows


#: the error terms as the datasheet shows them: key -> (label, unit, shown per SI)
ERROR_UNITS = {
    "bias": ("fixed bias", "deg/h", DEG_H), "turn_on_bias": ("turn-on bias", "deg/h", DEG_H),
    "scale_factor": ("scale-factor error", "ppm", 1e6), "scale_factor_asymmetry": ("scale-factor asymmetry", "ppm", 1e6),
    "misalignment": ("input-axis misalignment", "arcsec", ARCSEC),
    "arw": ("angle random walk N", "deg/sqrt(h)", DEG_H / 60.0),
    "bias_instability": ("bias instability sigma (Gauss-Markov)", "deg/h", DEG_H),
    "rrw": ("rate random walk K", "deg/h/sqrt(h)", DEG_H * 60.0),
    "quantisation": ("angle quantum", "arcsec", ARCSEC),
}
#: the Allan terms as shown: key -> (unit, shown per SI)
ALLAN_UNITS = {"quantisation": ("arcsec", ARCSEC), "arw": ("deg/sqrt(h)", DEG_H / 60.0),
               "bias_instability": ("deg/h", DEG_H), "rrw": ("deg/h/sqrt(h)", DEG_H * 60.0)}
ALLAN_LABELS = {"quantisation": "angle quantisation Q (the quantum / sqrt 12)", "arw": "angle random walk N",
                "bias_instability": "bias instability B (the floor / 0.664)", "rrw": "rate random walk K"}
#: the Allan deviation's intervals' confidence
ALLAN_CONFIDENCE = 0.9


def _spread(p: Any, samples: SampleSet) -> tuple[float, float, float]:
    v = samples.get(p)
    return float(np.quantile(v, 0.05)), float(np.quantile(v, 0.5)), float(np.quantile(v, 0.95))


def error_terms(profile: MissionProfile, samples: SampleSet) -> dict:
    """The gyro.errors terms as given, in the units engineers use: each one's P5, P50 and
    P95 over the drawn samples (its first axis; the axes draw alike).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    dict
        key -> label, unit, p05, p50, p95; and the Gauss-Markov bias's correlation time and
        the Allan top it produces.
    """
    e = profile.gyro.errors
    if e is None:
        return {}
    out: dict[str, Any] = {}
    for key, (label, unit, scale) in ERROR_UNITS.items():
        v = getattr(e, key)
        first = v[0] if isinstance(v, tuple) else v
        lo, mid, hi = (x * scale for x in _spread(first, samples))
        out[key] = {"label": label, "unit": unit, "p05": lo, "p50": mid, "p95": hi}
    sig = samples.get(e.bias_instability)
    out["bias_instability"]["correlation_time_s"] = e.correlation_time
    out["bias_instability"]["allan_top"] = (f"{allan.MARKOV_TOP:.4f} sigma at tau = {allan.MARKOV_TOP_AT:.3f} T: "
                                            f"{allan.MARKOV_TOP * float(np.median(sig)) * DEG_H:.3g} deg/h at "
                                            f"{allan.MARKOV_TOP_AT * e.correlation_time:.4g} s")
    return out


def _input_avar(profile: MissionProfile, tau: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
    """The Allan variance the given noise terms make (their RMS over the samples), and the
    terms as the standard's Q, N, K [SI]; the tier's own error is not in it."""
    e = profile.gyro.errors
    assert e is not None

    def rms(p: Any) -> float:
        m, sd = p.mean_sd() if hasattr(p, "mean_sd") else (float(p), 0.0)
        return float(np.hypot(m, sd))

    q, n, k, sig = e.quantisation / math.sqrt(12.0), rms(e.arw), rms(e.rrw), rms(e.bias_instability)
    avar = allan.model_avar(tau, q=q, n=n, k=k)
    if sig > 0:
        avar = avar + allan.markov_avar(tau, sig, e.correlation_time)
    return avar, {"quantisation": q, "arw": n, "rrw": k}


def _curve(avar: np.ndarray, tau: np.ndarray, ms: np.ndarray, P: int, axes: tuple[str, ...]) -> dict:
    """One reading's Allan deviation from each sample's Allan variance (avar: (n, axes, T)
    [rad^2/s^2] of P points): its band over the samples, the samples' mean with its
    interval, and the terms read from that mean and from each sample."""
    n = avar.shape[0]
    mean = avar.mean(axis=0)
    alpha = allan.noise_alpha(tau, np.sqrt(mean[-1]))
    dof = allan.edf(alpha, ms, P)
    lo, hi = allan.interval(np.sqrt(mean), n * dof, ALLAN_CONFIDENCE)
    fit_mean, fit_each = allan.read_terms(tau, mean, dof), allan.read_terms(tau, avar, dof)
    adev = np.sqrt(avar) * DEG_H
    terms = {}
    for j, key in enumerate(allan.TERMS):
        scale = ALLAN_UNITS[key][1]
        terms[key] = {"readout": {ax: float(fit_mean[a, j] * scale) for a, ax in enumerate(axes)},
                      "readout_p05": {ax: float(np.quantile(fit_each[:, a, j], 0.05) * scale) for a, ax in enumerate(axes)},
                      "readout_p95": {ax: float(np.quantile(fit_each[:, a, j], 0.95) * scale) for a, ax in enumerate(axes)}}
    return {"band": {ax: {q: np.quantile(adev[:, a], float(q[1:]) / 100, axis=0).tolist() for q in ("p05", "p50", "p95")}
                     for a, ax in enumerate(axes)},
            "mean": {ax: (np.sqrt(mean[a]) * DEG_H).tolist() for a, ax in enumerate(axes)},
            "mean_low": {ax: (lo[a] * DEG_H).tolist() for a, ax in enumerate(axes)},
            "mean_high": {ax: (hi[a] * DEG_H).tolist() for a, ax in enumerate(axes)},
            "edf": dof.tolist(), "alpha": alpha.tolist(), "terms": terms}


#: the fewest output points an Allan deviation is read from: averaging factors 1, 2 and 4, each
#: with 4 m + 1 points (allan.octave_factors), for the three terms the fit reads
ALLAN_MIN_POINTS = 17


def allan_deviation(profile: MissionProfile, samples: SampleSet) -> dict | None:
    """The Allan deviation of each sample's indicated angle per carried case axis
    (navigation.flight.fly's reading), twice: the error terms alone, as a static test reads them,
    and in the mission, with the tier's response to its accelerations added. Each with its
    band over the samples, the samples' mean Allan variance with its interval, and the
    standard's terms read from it (allan.read_terms); beside them the curve the input terms
    make and the same reading of it. The readings are made a block of samples at a time
    (montecarlo.run.chunk_size: as many as the memory allows), so memory does not grow with the
    samples.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    dict or None
        tau [s], axes, samples, confidence, input (the input terms' curve [deg/h]), terms
        (key -> label, unit, input, expected), static and mission (band (axis -> p05, p50, p95),
        mean, mean_low, mean_high [deg/h], edf, alpha, terms (key -> readout, readout_p05,
        readout_p95 per axis)); None without gyro.errors, or for a mission of fewer than
        ALLAN_MIN_POINTS output points.
    """
    e = profile.gyro.errors
    P = output_times(profile.motion.duration, profile.run.output_step).size
    if e is None or P < ALLAN_MIN_POINTS:
        return None
    tau0 = profile.run.output_step
    ms = allan.octave_factors(P)
    tau = ms * tau0
    plan = nav_plan(profile)
    block = chunk_size(profile, plan, len(samples), 1)
    parts: list[tuple[np.ndarray, np.ndarray]] = []
    for a in range(0, len(samples), block):
        nav = simulate(profile, samples.slice(a, a + block), reading=True, plan=plan).nav
        assert nav is not None and nav.reading is not None
        x = np.moveaxis(nav.reading, 2, 1)  # (n, axes, P, 2)
        parts.append((allan.overlapping_avar(x[..., 0], tau0, ms), allan.overlapping_avar(x[..., 1], tau0, ms)))
    static, mission = (_curve(np.concatenate([p[k] for p in parts]), tau, ms, P, e.axes) for k in (0, 1))
    expect, given = _input_avar(profile, tau)
    fit_input = allan.read_terms(tau, expect[None], np.array(static["edf"]))[0]
    terms = {key: {"label": ALLAN_LABELS[key], "unit": ALLAN_UNITS[key][0],
                   "input": given[key] * ALLAN_UNITS[key][1] if key in given else None,
                   "expected": float(fit_input[j] * ALLAN_UNITS[key][1])} for j, key in enumerate(allan.TERMS)}
    return {"tau": tau.tolist(), "axes": list(e.axes), "samples": len(samples), "confidence": ALLAN_CONFIDENCE,
            "input": (np.sqrt(expect) * DEG_H).tolist(), "terms": terms, "static": static, "mission": mission}


def datasheet(profile: MissionProfile, n: int | None = None, rate_table: bool = True) -> dict:
    """The datasheet as plain data: each coefficient at the nominal gyro and its P5, P50 and
    P95 over n drawn samples, each with its 95 % distribution-free interval (a signed
    coefficient's band is P5 .. P95).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    n : int, optional
        Samples to draw (run.samples by default) [-].
    rate_table : bool
        Include the rate sweep, by the ODE tier (compiled on its first use, about 45 s).

    Returns
    -------
    dict
        name, samples, and coefficients: key -> label, unit, method, nominal, p05, p50, p95
        and their intervals, in the shown unit.
    """
    n = n or profile.run.samples
    nominal_profile = _at_nominal(profile)
    compliant = _compliant(profile)
    nom = coefficients(nominal_profile, draw(nominal_profile, 0, 1), rate_table, compliant)
    drawn = draw(profile, 0, n)
    spread = coefficients(profile, drawn, rate_table, compliant)
    out: dict = {"name": profile.name, "samples": n, "coefficients": {}, "error_terms": error_terms(profile, drawn),
                 "allan": allan_deviation(profile, drawn)}
    if profile.gyro.errors is not None and out["allan"] is None:
        points = output_times(profile.motion.duration, profile.run.output_step).size
        out["allan_note"] = (f"no Allan deviation: the mission's {points} output points are too few (it is read "
                             f"from {ALLAN_MIN_POINTS} or more: averaging times of 1, 2 and 4 output steps)")
    for a, b in zip(nom, spread, strict=True):
        v = b.values * b.scale
        row = {"label": b.label, "unit": b.unit, "method": b.method, "nominal": float(a.values[0] * a.scale) + 0.0}
        for q, name in ((0.05, "p05"), (0.5, "p50"), (0.95, "p95")):
            row[name] = float(np.quantile(v, q))
            row[f"{name}_ci"] = list(quantile_ci(v, q))
        out["coefficients"][b.key] = row
    return out


def table(sheet: dict) -> str:
    """The datasheet as the console shows it: a line per coefficient, its unit on the line.

    Parameters
    ----------
    sheet : dict
        datasheet()'s result.

    Returns
    -------
    str
        A plain-text table, then how each coefficient was obtained.
    """
    head = f"{'coefficient':26s} {'unit':18s} {'nominal':>11s} {'P5':>11s} {'P50':>11s} {'P95':>11s}"
    lines = [f"{sheet['name']}: datasheet over {sheet['samples']} samples", head, "-" * len(head)]
    for key, r in sheet["coefficients"].items():
        lines.append(f"{key:26s} {r['unit']:18s} {r['nominal'] + 0.0:11.4g} {r['p05']:11.4g} {r['p50']:11.4g} "
                     f"{r['p95']:11.4g}")
    lines.append("")
    lines += [f"{key}: {r['label']}; {r['method']}" for key, r in sheet["coefficients"].items()]
    if sheet.get("error_terms"):
        lines += ["", f"{'error term (input)':26s} {'unit':18s} {'':>11s} {'P5':>11s} {'P50':>11s} {'P95':>11s}"]
        for key, r in sheet["error_terms"].items():
            lines.append(f"{key:26s} {r['unit']:18s} {'':11s} {r['p05']:11.4g} {r['p50']:11.4g} {r['p95']:11.4g}")
        lines.append(f"bias_instability: correlation time {sheet['error_terms']['bias_instability']['correlation_time_s']:g} s;"
                     f" its Allan deviation tops at {sheet['error_terms']['bias_instability']['allan_top']}")
    a = sheet.get("allan")
    if sheet.get("allan_note"):
        lines += ["", sheet["allan_note"]]
    if a:
        lines += ["", f"Allan deviation over {a['samples']} samples, taus {a['tau'][0]:g} .. {a['tau'][-1]:g} s: the terms "
                  "read from it beside the same reading of the input terms' curve (expected); static: the error terms "
                  "alone, mission: with the unbalance's response to the mission added"]
        lines.append(f"{'term':26s} {'unit':18s} {'input':>11s} {'expected':>11s} " +
                     " ".join(f"{w + ' ' + ax:>11s}" for w in ("static", "mission") for ax in a["axes"]))
        for key, r in a["terms"].items():
            given = "" if r["input"] is None else f"{r['input']:.4g}"
            lines.append(f"{key:26s} {r['unit']:18s} {given:>11s} {r['expected']:11.4g} " +
                         " ".join(f"{a[w]['terms'][key]['readout'][ax]:11.4g}" for w in ("static", "mission")
                                  for ax in a["axes"]))
    return "\n".join(lines)
