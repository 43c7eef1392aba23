"""Physical consistency of a gyro's parameters, for one set or element-wise over samples:
the profile reader checks the nominal gyro, the budget every drawn sample."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from oscbudget.gyro.demod import group_delay
from oscbudget.gyro.loop import SPREAD, Servo, default_servo_bandwidth, loop_modes, unstable
from oscbudget.gyro.params import GyroConstants, gyro_constants


def check_gyro_physics(values: dict[str, Any]) -> list[tuple[str, str, int]]:
    """Physical consistency of one set (or arrays) of gyro parameters, element-wise.

    Parameters
    ----------
    values : dict
        A, B, C [kg m^2], stiffness [N m/rad] and spin_rate [rad/s], floats or arrays.

    Returns
    -------
    list of (str, str, int)
        (key, message, index) for each violated condition: index is the first failing
        element, and the message names its inertias.
    """
    A, B, C = (np.asarray(values[k], dtype=float) for k in ("A", "B", "C"))
    k = np.asarray(values["stiffness"], dtype=float)
    w = np.asarray(values["spin_rate"], dtype=float)
    out: list[tuple[str, str, int]] = []
    checks = [
        ("A", A > 0, "moment of inertia A must be > 0"),
        ("B", B > 0, "moment of inertia B must be > 0"),
        ("C", C > 0, "moment of inertia C must be > 0"),
        ("A", B + C - A > 0, "B + C - A must be > 0: it is the effective angular momentum over omega"),
        ("C", A + B >= C, "a rigid body needs C <= A + B (triangle inequality of principal moments)"),
        ("B", A + C >= B, "a rigid body needs B <= A + C (triangle inequality of principal moments)"),
        ("stiffness", k / B + (C - A) * w**2 / B > 0, "p^2 = k/B + (C - A) omega^2 / B must be > 0 (the bar is unstable)"),
    ]
    for key, ok, message in checks:
        ok = np.atleast_1d(ok)
        if not ok.all():
            i = int(np.argmin(ok))
            vals = f"A={np.atleast_1d(A)[i]:.4g}, B={np.atleast_1d(B)[i]:.4g}, C={np.atleast_1d(C)[i]:.4g} kg m^2"
            out.append((key, f"{message} ({vals})", i))
    return out


def temperature_limits(zeta: Any, p: Any, k_over_B: Any, k_d: Any, k_s: Any,
                       dT_range: tuple[float, float]) -> list[tuple[str, str, int]]:
    """Where a temperature change leaves the gyro unphysical, element-wise: the damping
    c (1 + k_d dT) and the hinge stiffness k (1 + k_s dT) must stay positive and the rotor
    underdamped, p(T)^2 = p^2 + (k / B) k_s dT above (zeta p (1 + k_d dT))^2, over the
    mission's range of dT (engine.temperature). Each condition is linear or concave in dT,
    so its ends decide it.

    Parameters
    ----------
    zeta, p : float or numpy.ndarray
        The damping ratio [-] and the natural frequency [rad/s] at the calibration.
    k_over_B : float or numpy.ndarray
        The hinge stiffness over B [1/s^2].
    k_d, k_s : float or numpy.ndarray
        gyro.temperature_coefficients' damping and stiffness [1/K].
    dT_range : (float, float)
        MotionSpec.temperature_range [K].

    Returns
    -------
    list of (str, str, int)
        (key under gyro.temperature_coefficients, message, index of the first failing element).
    """
    zeta, p, kB, kd, ks = np.broadcast_arrays(*(np.atleast_1d(np.asarray(x, dtype=float))
                                                for x in (zeta, p, k_over_B, k_d, k_s)))
    out: list[tuple[str, str, int]] = []
    lo, hi = dT_range
    underdamped = "the rotor must stay underdamped, p(T)^2 > (zeta p (1 + k_d dT))^2"
    for key, what, value in (
            ("damping", "the damping c (1 + k_d dT) must stay > 0", lambda dT: 1 + kd * dT),
            ("stiffness", "the hinge stiffness k (1 + k_s dT) must stay > 0", lambda dT: 1 + ks * dT),
            # the rotor's own frequency falling below its calibration's damping: the stiffness's doing
            ("stiffness", underdamped, lambda dT: p**2 + kB * ks * dT - (zeta * p) ** 2),
            ("damping", underdamped, lambda dT: p**2 + kB * ks * dT - (zeta * p * (1 + kd * dT)) ** 2)):
        for dT in (lo, hi):
            bad = np.nonzero(value(dT) <= 0)[0]
            if bad.size:
                out.append((key, f"{what} over the mission's temperature change, {lo:g} .. {hi:g} K; it fails at "
                                 f"dT = {dT:g} K", int(bad[0])))
                return out  # the first failure: the later conditions follow from it
    return out


def nominal_constants(values: dict[str, float], mode: str) -> GyroConstants:
    """The constants of one gyro (gyro.params.gyro_constants), as arrays of one sample.

    Parameters
    ----------
    values : dict
        The gyro's parameters (gyro.params.gyro_constants' keys) [SI].
    mode : str
        'displacement' or 'rate'.

    Returns
    -------
    GyroConstants
    """
    nom = {k: np.atleast_1d(float(v)) for k, v in values.items()}
    return gyro_constants(nom["A"], nom["B"], nom["C"], nom["stiffness"], nom["spin_rate"], nom["mass"],
                          nom["damping_ratio"], nom["x_c"], nom["z_c"], mode)


def loop_instability(values: dict[str, float], mode: str, servo: Servo) -> tuple[str, str] | None:
    """Why the platform loop is unstable with this one gyro, or None where it is stable.

    Parameters
    ----------
    values : dict
        The gyro's parameters (gyro.params.gyro_constants' keys) [SI].
    mode : str
        'displacement' or 'rate'.
    servo : Servo
        The platform servo (gyro.loop.make_servo).

    Returns
    -------
    (str, str) or None
        The key to blame (ins.servo_bandwidth, ins.servo.integral_corner) and the message.
    """
    const = nominal_constants(values, mode)
    if not unstable(loop_modes(const, servo)).size:
        return None
    spin = float(values["spin_rate"])
    key = unstable_key(const, servo)
    if key == "ins.servo.integral_corner":
        return key, (f"the type-2 platform loop is unstable with its integral corner at {servo.integral_corner:.4g} "
                     f"rad/s and the nominal gyro; at the default, a tenth of the bandwidth "
                     f"({servo.bandwidth / SPREAD:.4g} rad/s), it is stable")
    return key, (f"the {servo.kind} platform loop is unstable at {servo.bandwidth:.4g} rad/s with the nominal gyro: the "
                 f"demodulator's delay ({float(group_delay(np.array([spin]))[0]) * 1e3:.3g} ms) allows about "
                 f"{default_servo_bandwidth(spin):.3g} rad/s for a 60 deg phase margin")


def unstable_key(const: GyroConstants, servo: Servo) -> str:
    """The key to blame for an unstable loop: the type-2 servo's integral corner where the
    loop is stable at the default corner, else the bandwidth.

    Parameters
    ----------
    const : GyroConstants
        The gyros whose loop is unstable.
    servo : Servo
        The servo.

    Returns
    -------
    str
        ins.servo.integral_corner or ins.servo_bandwidth.
    """
    if servo.states and servo.integral_corner != servo.bandwidth / SPREAD:
        default = dataclasses.replace(servo, integral_corner=servo.bandwidth / SPREAD)
        if not unstable(loop_modes(const, default)).size:
            return "ins.servo.integral_corner"
    return "ins.servo_bandwidth"
