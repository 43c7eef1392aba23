"""Profiles built in code, for tests that need exact control of every input; and a run held
at a chosen chunk, for tests that stop a run by a signal at a known moment."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy import signal
from scipy.integrate import solve_ivp

from oscbudget.config.presets import DAMPING, PRESETS
from oscbudget.config.schema import GyroSpec, InsSpec, MissionProfile, MotionSpec, RunSpec, Segment, Vibration
from oscbudget.gyro.params import gyro_constants, tuned_stiffness
from oscbudget.montecarlo.run import _run_chunk, simulate
from oscbudget.sampling import SampleSet

G0 = 9.80665
#: the environment variable that tells `held_chunk` the sample whose chunk it holds back
HOLD_AT = "OSCBUDGET_TEST_HOLD_AT"
#: how long the held chunk waits before it is computed after all [s]: a run nobody stops still ends
HOLD_S = 300.0


def held_chunk(shared, task):
    """A chunk of a run as oscbudget computes it (montecarlo.run._run_chunk), except that the
    chunk that holds sample $OSCBUDGET_TEST_HOLD_AT first waits HOLD_S. The run's process
    takes the results in task order: it saves exactly the chunks before that one and then
    waits on it, while its other workers go on with the chunks after it, as a long run waits
    on its workers."""
    start, stop = task
    if start <= int(os.environ[HOLD_AT]) < stop:
        time.sleep(HOLD_S)
    return _run_chunk(shared, task)


def held_run(args, hold_at: int, **popen) -> subprocess.Popen:
    """`oscbudget *args` in a new process whose chunk that holds sample hold_at is held
    (held_chunk; give it --workers 2 or more, so that the chunks run in worker processes, which
    import this module): a test that waits for the chunks before it to be on disk then
    signals the run while it waits on its workers, whatever the machine's load, and the run
    is not over before the signal comes. popen: subprocess.Popen's keywords."""
    tests = str(Path(__file__).resolve().parent)
    env = {**os.environ, HOLD_AT: str(hold_at),
           "PYTHONPATH": os.pathsep.join(p for p in (tests, os.environ.get("PYTHONPATH")) if p)}
    code = ("import helpers, oscbudget.montecarlo.run as run; run._run_chunk = helpers.held_chunk; "
            "from oscbudget.cli import main; main()")
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], env=env, **popen)


def gyro_spec(preset="OG3", mode="displacement", tuned=False, **over) -> GyroSpec:
    t = dict(PRESETS[preset])
    t.update(damping_ratio=DAMPING[mode], z_c=0.0)
    if tuned:
        t["stiffness"] = float(tuned_stiffness(t["A"], t["B"], t["C"], t["spin_rate"]))
    t.update(over)
    return GyroSpec(preset=preset, mode=mode, **t)


def profile(gyro: GyroSpec, segments, *, duration=None, start="rest", step=0.01, vibration=(),  # noqa: PLR0913  (keyword-only: one per profile key a test sets)
            tilt=0.0, bias=0.0, radius=6_371_000.0, samples=1, seed=0, platform_loop="open",
            **ins) -> MissionProfile:
    """A profile built in code. The platform loop is open by default here, unlike a profile's:
    the oracle tests of the gyro tiers check the reading itself, the seed's picture."""
    segs = tuple(Segment(until=s.get("until", duration), a_x=s.get("a_x", 0.0), a_y=s.get("a_y", 0.0),
                         a_z=s.get("a_z", 0.0), ramp=s.get("ramp", 0.0)) for s in segments)
    duration = duration or segs[-1].until
    vib = tuple(Vibration(axis=v["axis"], amplitude=v["amplitude"], frequency=v["frequency"],
                          phase=v.get("phase", 0.0)) for v in vibration)
    return MissionProfile(
        name="test", source="<test>", sha256="", text="", gyro=gyro,
        motion=MotionSpec(duration=duration, start=start, segments=segs, table=None, vibration=vib),
        ins=InsSpec(**{"model": "single_axis", "earth_radius": radius, "gravity": G0, "latitude": 0.0,
                       "initial_tilt": tilt, "accelerometer_bias": bias, "platform_loop": platform_loop, **ins}),
        run=RunSpec(samples=samples, seed=seed, model="analytic", output_step=step, design="random", budget_samples=1000),
    )


def run_one(prof: MissionProfile, histories=True):
    return simulate(prof, SampleSet(index=np.arange(1), values={}), histories=histories)


def constants(g: GyroSpec, n: int | None = None):
    """The gyro's constants; with n, as arrays of n samples (what the loop's and the tiers'
    functions over a block take)."""
    values = (g.A, g.B, g.C, g.stiffness, g.spin_rate, g.mass, g.damping_ratio, g.x_c, g.z_c)
    return gyro_constants(*(values if n is None else (np.full(n, float(v)) for v in values)), g.mode)


@functools.lru_cache(maxsize=64)
def bessel_modes(omega):
    """Poles and residues of the demodulator's low-pass, from its specification alone (an
    order-8 Bessel, -3 dB at omega / 6, unit gain at DC), by a route apart from gyro.demod:
    scipy's zero-pole form, each residue gain / prod_{j != k} (s_k - s_j) (the filter has
    no zeros). Cached per omega: the ODE references call it at every right-hand side."""
    z, poles, gain = signal.bessel(8, float(omega) / 6.0, analog=True, norm="mag", output="zpk")
    assert z.size == 0
    res = np.array([gain / np.prod(pk - np.delete(poles, k)) for k, pk in enumerate(poles)])
    poles.setflags(write=False)
    res.setflags(write=False)
    return poles, res


def through_filter(coef, kappa, t, omega):
    """The demodulator low-pass's output for the input coef e^{kappa t} switched on at t = 0
    with the filter at rest: coef [H(kappa) e^{kappa t} - sum_k r_k e^{s_k t} / (kappa - s_k)]
    (each mode z_k' = s_k z_k + r_k u from z_k(0) = 0)."""
    poles, res = bessel_modes(omega)
    t = np.asarray(t)[..., None]
    z = res / (kappa - poles) * (np.exp(kappa * t) - np.exp(poles * t))
    return coef * z.sum(axis=-1)


def scale_factor(g: GyroSpec):
    """The calibrated scale factor from the linear hinge equation theta'' + 2 zeta p theta' +
    p^2 theta = K omega Re(W e^{i omega t}) (PHYSICS.md), written out here: displacement
    mode -i K omega / (2 p_d) (a slow turn W grows the envelope at that rate); rate mode the
    steady response K omega / (p^2 - omega^2 + 2 i zeta p omega)."""
    p = np.sqrt(g.stiffness / g.B + (g.C - g.A) * g.spin_rate**2 / g.B)
    K, w, z = (g.B + g.C - g.A) / g.B, g.spin_rate, g.damping_ratio
    if g.mode == "displacement":
        return -1j * K * w / (2 * p * np.sqrt(1 - z * z))
    return K * w / (p * p - w * w + 2j * z * p * w)


def step_reading(g: GyroSpec, a, t):
    """Closed form of the indicated error W(t) after a step a_z = a at t = 0 from rest,
    from the seed's equations and the filter's specification (nothing of oscbudget.gyro).

    theta = theta_s + 2 Re(h e^{lam t}) (the seed's eq. 6), so the demodulator's input
    2 theta e^{-i w t} is four exponentials switched on at t = 0; each goes through the
    low-pass (through_filter), and the steady part of the two that the analytic tier leaves
    out of its output (|H| < 2e-4: the static deflection at -w and the conjugate half of the
    carrier near -2 w) is taken off again, their settling kept. Divided by the scale factor.
    """
    w = g.spin_rate
    p = np.sqrt(g.stiffness / g.B + (g.C - g.A) * w**2 / g.B)
    lam = -g.damping_ratio * p + 1j * p * np.sqrt(1 - g.damping_ratio**2)
    theta_s = g.mass * g.x_c * a / (g.B * p**2)
    h = -theta_s / 2 * (1 + 1j * lam.real / lam.imag)  # theta(0) = theta'(0) = 0
    poles, resid = bessel_modes(w)
    out = 0
    for coef, kappa, dropped in ((2 * theta_s, -1j * w, True), (2 * h, lam - 1j * w, False),
                                 (2 * np.conj(h), np.conj(lam) - 1j * w, True)):
        out = out + through_filter(coef, kappa, t, w)
        if dropped:
            H = np.sum(resid / (kappa - poles))
            assert abs(H) < 2e-4
            out = out - H * coef * np.exp(kappa * np.asarray(t))
    return out / scale_factor(g)


def harmonic_balance_error(g: GyroSpec, Om: float) -> complex:
    """A rate gyro's indicated error in a steady turn at Om about Y (W = -i Om), from
    harmonic balance: the bar's first harmonic swing theta_a softens the hinge by (C - A)
    omega^2 theta_a^2 / 2 (eq. 2's sin theta cos theta - theta), which detunes the resonance;
    iterated to a fixed point. The oracle of the scale factor against rate, apart from the
    ODE tier."""
    c0 = constants(g)
    W = -1j * Om
    th_a, err = 0.0, 0.0
    for _ in range(200):
        keff = g.stiffness - (g.C - g.A) * g.spin_rate**2 * th_a**2 / 2
        p_eff = np.sqrt(keff / g.B + (g.C - g.A) * g.spin_rate**2 / g.B)
        ce = gyro_constants(g.A, g.B, g.C, keff, g.spin_rate, g.mass, g.damping_ratio * c0.p / p_eff, 0, 0, "rate")
        th_a = 0.5 * th_a + 0.5 * abs(ce.gain * W)
        err = ce.gain / c0.gain * W - W
    return complex(err)


def ode_reference(g, segs, duration, t_eval, vib=(), rate_mode=False, rtol=1e-11, kappa=None, servo=None):  # noqa: PLR0913  (the oracle's system and its options, one per term it may add)
    """The whole ODE-tier system written out for scipy: eq. (2) from rest, the low-pass in the
    demodulated frame (z' = s z + r 2 theta e^{-i psi}), the platform; DOP853 at rtol
    (1e-11 by default) with atol scaled to each state (the default atol of 1e-6 is larger than theta).

    With kappa (the servo's -beta_c / G_d) the platform's servo closes the loop as
    docs/equations.md writes it: the case turns at W = Omega_X - i Omega_Y = kappa sum z, its
    rate W' = kappa sum z', and eq. (2) takes its turn terms in full (the hinge's equation
    there, from Euler's); W is then the drift returned (the platform is not integrated).

    With servo, a dict (beta, k_i, w_m, pick, torque), the type-2 servo of docs/equations.md
    closes it instead: the pick-off angle e = pick sum z, the states I' = e and
    W' = -w_m (W + beta e + k_i I) + torque (T / J), the case turning at W."""
    poles, res = bessel_modes(g.spin_rate)  # from the filter's specification (helpers)
    nf = poles.size
    B, CmA, k, w = g.B, g.C - g.A, g.stiffness, g.spin_rate
    p = np.sqrt(k / B + CmA * w**2 / B)
    cdamp = 2 * g.damping_ratio * B * p
    R = 6_371_000.0
    inv_gain = 1 / scale_factor(g)

    def force(t):
        f = np.zeros(3)
        for s in segs:
            if t < s["until"]:
                f = np.array([s.get("a_x", 0.0), s.get("a_y", 0.0), s.get("a_z", 0.0)])
                break
        for v in vib:
            f["xyz".index(v["axis"])] += v["amplitude"] * np.sin(v["frequency"] * t + v.get("phase", 0.0))
        return f

    def rhs(t, y):
        th, dth = y[0], y[1]
        fX, fY, fZ = force(t)
        cps, sps = np.cos(w * t), np.sin(w * t)
        sth, cth = np.sin(th), np.cos(th)
        z = y[2:2 + nf] + 1j * y[2 + nf:2 + 2 * nf]
        dz = poles * z + res * 2 * th * (cps - 1j * sps)
        # eq. (2) with psi = omega t, T_2 = 0; open loop the case does not turn (the seed's
        # phi' = 0), closed it turns at the servo's W = Omega_X - i Omega_Y
        if servo is not None:
            W = y[-4] + 1j * y[-3]
            e = servo["pick"] * z.sum()
            dW = -servo["w_m"] * (W + servo["beta"] * e + servo["k_i"] * (y[-2] + 1j * y[-1])) + servo["torque"]
            turn, dturn = W, dW
        else:
            W = z.sum() * (inv_gain if kappa is None else kappa)
            turn, dturn = (0j, 0j) if kappa is None else (W, kappa * dz.sum())  # Omega_X - i Omega_Y and its rate
        o1 = turn.real * cps - turn.imag * sps  # Omega_1, the turn about the hinge axis
        ody = -dturn.real * sps - dturn.imag * cps  # Omega' . y'
        fperp = fX * cps + fY * sps
        acc = (-cdamp * dth - k * th - CmA * (w**2 - o1**2) * sth * cth - B * ody
               + (B + CmA * (cth**2 - sth**2)) * w * o1
               + g.mass * g.x_c * (fperp * sth + fZ * cth) - g.mass * g.z_c * (fperp * cth - fZ * sth)) / B
        S, v, bc, phi = y[2 + 2 * nf:6 + 2 * nf]
        # about Y (W = X - i Y): open loop the platform turns at minus the reading (IEEE Std
        # 1431: output = input + drift), Y = Im W; closed, W is its drift, -Im W
        u = W.imag if kappa is None and servo is None else -W.imag
        tilt = bc + (phi if rate_mode else u)
        extra = [] if servo is None else [dW.real, dW.imag, e.real, e.imag]
        return np.concatenate([[dth, acc], dz.real, dz.imag, [v, G0 * tilt, -v / R, u], extra])

    scale_th = g.mass * g.x_c * 4 * G0 / (B * p**2) + g.mass * abs(g.z_c) * G0 / (B * p**2)
    atol = np.concatenate([[scale_th, scale_th * p], np.full(2 * nf, scale_th), [1e-12, 1e-12, scale_th, scale_th],
                           [] if servo is None else np.full(4, scale_th)])
    edges = sorted({0.0, *[s["until"] for s in segs if s["until"] < duration], duration})
    out = []
    y = np.zeros(4 + 2 * nf + 2 + (0 if servo is None else 4))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        te = t_eval[(t_eval >= a) & (t_eval <= b)]
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=rtol * atol, t_eval=te,
                        max_step=2 * np.pi / w)
        out.append(sol.y[:, sol.t < b] if b < duration else sol.y)
        y = sol.y[:, -1] if sol.t[-1] == b else solve_ivp(rhs, (sol.t[-1], b), sol.y[:, -1], method="DOP853",
                                                            rtol=rtol, atol=rtol * atol).y[:, -1]
    Y = np.concatenate(out, axis=1)
    if servo is not None:
        return Y[-4] + 1j * Y[-3], Y[2 + 2 * nf]
    W = (Y[2:2 + nf] + 1j * Y[2 + nf:2 + 2 * nf]).sum(axis=0) * (inv_gain if kappa is None else kappa)
    return W, Y[2 + 2 * nf]
