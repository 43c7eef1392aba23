"""The ODE tier's compiled kernel: eq. (2), the demodulator and the Schuler loop.

State per sample: theta, theta' (the hinge), the demodulator low-pass's modes and the
platform's S, v, b_c (and phi, the integral of a rate gyro's indicated rate).

**The hinge.** Eq. (2) is written theta'' = -p^2 theta - 2 zeta p theta' + g(t, theta, theta'),
where g holds everything else: the unbalance forcing, the turn terms and every nonlinear and
parametric term (engine.gyro_ode.hinge_acceleration less the linear part). It is integrated by the
Lawson form of a Runge-Kutta method: the linear part is carried exactly by its 2 x 2
propagator e^{A h}, the rest by the stages of Dormand and Prince's 8th-order DOP853 tableau
(taken from scipy.integrate.DOP853, the solver a user would otherwise call) at a fixed step.
A free oscillation thus keeps its phase over any number of cycles, and the step is set by how
fast g changes, not by an accumulating phase error. In the linear regime g is the forcing
alone, evaluated point by point from the profile: nothing of the analytic tier's closed forms
is used, so the two tiers check each other.

**The demodulator.** The pick-off is multiplied by the spin reference and low-passed. In the
case frame the low-pass's modes zeta_k = z_k e^{i psi} obey zeta_k' = (s_k + i omega) zeta_k
+ 2 r_k theta, a linear system driven by theta alone, integrated the same way (Lawson, exact in
its own dynamics, theta from the stages). The indicated error is W = e^{-i psi} sum zeta_k / G.
With the platform's servo in the loop the stages need W too, but only the modes' sums: the
modes' propagators from the earlier stages' theta are summed over the modes once a step, so a
stage adds them once and then each mode's own e^{mu c h} zeta_k (_stage_modes).

**The spin's hunting** (gyro.spin_hunting, Setting.hunting): psi' = omega (1 + h sin(nu t +
phi_h)). Each step _hunt_stages turns the stages' spin phasor to the shaft's psi and sets their
spin rate; the demodulator keeps the drive's phasor omega t + psi0, and with the shaft's
reference its modes take theta e^{-i (psi - omega t - psi0)}. With the loop closed the servo's
sums take that input too and are turned to the drive's phasor (_stage_modes_hunted). Without
hunting those passes are skipped.

**The platform.** Over one step the Schuler loop moves by parts in 1e-7, so it takes the
analytic tier's exact step (engine.schuler) with the moments of its input from the cubic Hermite
interpolant of W (W and W' are known exactly at both ends of every step). The same
interpolant finds the peak of |W| and of the tilt between step ends.

**Steps and lanes.** The mission is cut at every piece boundary (a segment, a ramp's end, a
CSV row) and every output time; each interval takes a whole number of equal steps no longer
than the sample's target step, so events land on step boundaries. Samples run in blocks of
LANES with the sample index innermost in every loop, which the compiler vectorises; threads
take blocks. Samples whose intervals differ (dispersed event times) keep their own step
lengths inside the block. Only the output-step histories are stored: memory does not grow
with the mission.

**The code.** A block's lane arrays are bundled by what they hold (_Block: the hinge, the
modes, the clock, the gyro's constants, the step's propagators, the forcing, the platform,
what the outputs track); the kernel is a loop over blocks of set-up (_allocate, _load,
_first_outputs) and, per step, _setup, the stages (_series_holds, then for each stage
_stage_state and, with the loop open, no vibration line and the series holding, _stage_point,
else _stage_force, _stage_trig, _stage_modes, _stage_g; then _advance) and the step's end
(_end_readings, _platform_steps, _step_moments, _peaks, _interval_ends). Every part is
inlined into the kernel (numba inline="always"), so the compiler sees the lane arrays as the
kernel's own allocations and vectorises the loops over lanes. Four rules keep it fast:
(i) a part takes the arrays shared by the threads (the mission, the output times) one by
one, not from their bundle, since each member taken from a bundle counts a reference and the
threads would contend for it; (ii) the work at a step's end runs as passes over the lanes,
not as per-lane calls, for the same reason; (iii) a step makes as few passes over the lanes
as it can. A block's arrays are larger than L1, so every pass streams what it reads from L2,
and every pass pays a loop's fixed cost (its set-up and checks); hence one pass for a
stage's g (_stage_point), two earlier stages to a pass in _stage_state, and LANES = 128
rather than 64, which spreads the fixed cost over twice the lanes (benchmarks/ode.py:
together 1.6 - 1.7 times the throughput of the five passes a stage took at 64 lanes, the
same bits); (iv) a pass over the lanes vectorises only with no branch inside it (a finished
lane is stepped with the others; the kernel is compiled with error_model="numpy", so a
division has no zero test) and with few arrays (the compiler checks at run time that they
do not overlap, and gives up past a handful): benchmarks/kernel_profile.py shows what is
still run a lane at a time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.polynomial import polynomial as npoly
from scipy.integrate import DOP853

from oscbudget.engine.analytic import N_LIN_MOMENTS
from oscbudget.engine.bundles import Mission, Outputs, Platform
from oscbudget.engine.expoly import append_moments
from oscbudget.engine.gyro_ode import SMALL_ANGLE, hinge_acceleration, small_angle_trig
from oscbudget.engine.schuler import N_INS_MOMENTS, schuler_position, schuler_tilt, schuler_trig, schuler_velocity
from oscbudget.engine.threads import over_threads

#: samples integrated in lockstep (a multiple of the SIMD width)
LANES = 128
#: the tableau: 12 stages, order 8
RK_A = np.ascontiguousarray(DOP853.A, dtype=np.float64)
RK_B = np.ascontiguousarray(DOP853.B, dtype=np.float64)
RK_C = np.ascontiguousarray(DOP853.C, dtype=np.float64)
N_STAGES = RK_B.size
#: the stages with a nonzero weight in the update
_BNZ = np.flatnonzero(RK_B).astype(np.int64)
#: the earlier stages each stage's sum takes (RK_A's nonzeros below the diagonal), padded
_A_NNZ = np.array([np.count_nonzero(RK_A[st, :st]) for st in range(N_STAGES)], dtype=np.int64)
_A_NZ = np.zeros((N_STAGES, N_STAGES), dtype=np.int64)
for _st in range(N_STAGES):
    _A_NZ[_st, :_A_NNZ[_st]] = np.flatnonzero(RK_A[_st, :_st])
N_STATE_FIXED = 6  # theta, theta', S, v, b_c, phi (plus 2 per low-pass mode)


def _hermite_moments(n_moments: int) -> np.ndarray:
    """M[n, b] = int_0^1 (1 - s)^n / n! H_b(s) ds for the cubic Hermite basis H00, H10, H01, H11."""
    basis = ([1, 0, -3, 2], [0, 1, -2, 1], [0, 0, 3, -2], [0, 0, -1, 1])
    out = np.zeros((n_moments, 4))
    for n in range(n_moments):
        w = npoly.polypow([1.0, -1.0], n) / math.factorial(n)
        for b, hb in enumerate(basis):
            out[n, b] = npoly.polyval(1.0, npoly.polyint(npoly.polymul(w, hb)))
    return out


HERMITE_MOMENTS = _hermite_moments(N_INS_MOMENTS + 1)
if N_INS_MOMENTS != 4:  # _platform_steps passes the platform's four velocity moments as a tuple
    raise ImportError(f"_platform_steps passes 4 velocity moments, engine.schuler has {N_INS_MOMENTS}")
#: the step, in radians of the fastest of p, omega and the vibration frequencies, without
#: run.ode_tolerance
STEP_PHASE = 1.3
#: the longest step run.ode_tolerance may choose: beyond it the stages no longer resolve the
#: demodulator's ripple at twice the spin rate, and the error stops falling as h^8
MAX_STEP_PHASE = 2.5


def step_for(p: np.ndarray, omega: np.ndarray, nu: np.ndarray, phase: float) -> np.ndarray:
    """The step per sample: phase radians of the fastest of p, omega and the vibration
    frequencies. Its accuracy is measured in tests/physics/test_ode.py and tests/physics/test_ode_tolerance.py.

    Parameters
    ----------
    p : numpy.ndarray
        The natural frequency (n,) [rad/s].
    omega : numpy.ndarray
        The spin rate (n,) [rad/s].
    nu : numpy.ndarray
        The vibration frequencies (n, nv) [rad/s].
    phase : float
        The step in radians of the fastest frequency [rad].

    Returns
    -------
    numpy.ndarray
        (n,) [s].
    """
    fastest = np.maximum(p, omega)
    if nu.size:
        fastest = np.maximum(fastest, nu.max(axis=1))
    return np.ascontiguousarray(phase / fastest)


#: interior points of a step where |W| and the tilt are looked at when they could be a peak
_PEAK_POINTS = np.array([0.2, 0.4, 0.6, 0.8])


@njit(cache=True, inline="always")
def _propagator(alpha, beta, p2, d):
    """e^{A d} for theta'' = -p^2 theta - 2 alpha theta' (beta = p_d), row by row: (00, 01, 10,
    11). Its second column (01, 11) is the response of (theta, theta') to a unit kick in theta'."""
    e = math.exp(-alpha * d)
    cb = math.cos(beta * d)
    sb = math.sin(beta * d)
    return e * (cb + alpha / beta * sb), e * sb / beta, -e * p2 / beta * sb, e * (cb - alpha / beta * sb)


@njit(cache=True, inline="always")
def _reading(ln, zr, zi, th, cw, sw, pre, pim, qre, qim, gre, gim):
    """The reading W = e^{-i psi} sum zeta_k / G and its rate W' = e^{-i psi} sum (s_k zeta_k
    + 2 r_k theta) / G of lane ln, as (Re W, Im W, Re W', Im W')."""
    sr_ = 0.0
    si_ = 0.0
    dr_ = 0.0
    di_ = 0.0
    for j in range(zr.shape[0]):
        sr_ += zr[j, ln]
        si_ += zi[j, ln]
        dr_ += pre[j, ln] * zr[j, ln] - pim[j, ln] * zi[j, ln] + 2.0 * qre[j, ln] * th[ln]
        di_ += pre[j, ln] * zi[j, ln] + pim[j, ln] * zr[j, ln] + 2.0 * qim[j, ln] * th[ln]
    return _demodulated(ln, sr_, si_, dr_, di_, cw, sw, gre, gim)


@njit(cache=True, inline="always")
def _demodulated(ln, sr_, si_, dr_, di_, cw, sw, gre, gim):
    """W and W' of lane ln (as _reading) from the modes' sums sum zeta_k (sr_, si_) and
    sum (s_k zeta_k + 2 r_k theta) (dr_, di_)."""
    ar = sr_ * cw[ln] + si_ * sw[ln]
    ai = si_ * cw[ln] - sr_ * sw[ln]
    br = dr_ * cw[ln] + di_ * sw[ln]
    bi = di_ * cw[ln] - dr_ * sw[ln]
    return (ar * gre[ln] - ai * gim[ln], ar * gim[ln] + ai * gre[ln],
            br * gre[ln] - bi * gim[ln], br * gim[ln] + bi * gre[ln])


@njit(cache=True, inline="always")
def _servo_rates(ln, st, ur, ui, sv, xr, xi):
    """The type-2 servo's state rates x' = A x + b u + t of lane ln at the state (xr, xi)
    (S,) and the demodulated sum u = (ur, ui), into sv.kr, sv.ki at stage st; returns the
    servo's W and W' (c x, c x') as (Re W, Im W, Re W', Im W')."""
    wr = 0.0
    wi = 0.0
    dr = 0.0
    di = 0.0
    for j in range(xr.shape[0]):
        kr = sv.br[j, ln] * ur - sv.bi[j, ln] * ui + sv.tr[j, ln]
        ki = sv.br[j, ln] * ui + sv.bi[j, ln] * ur + sv.ti[j, ln]
        for q in range(xr.shape[0]):
            kr += sv.Ar[j, q, ln] * xr[q] - sv.Ai[j, q, ln] * xi[q]
            ki += sv.Ar[j, q, ln] * xi[q] + sv.Ai[j, q, ln] * xr[q]
        sv.kr[st, j, ln] = kr
        sv.ki[st, j, ln] = ki
        wr += sv.cr[j, ln] * xr[j] - sv.ci[j, ln] * xi[j]
        wi += sv.cr[j, ln] * xi[j] + sv.ci[j, ln] * xr[j]
        dr += sv.cr[j, ln] * kr - sv.ci[j, ln] * ki
        di += sv.cr[j, ln] * ki + sv.ci[j, ln] * kr
    return wr, wi, dr, di


@njit(cache=True, inline="always")
def _rotated(sr_, si_, c, s):
    """e^{-i psi} (sr_ + i si_) for the spin phasor (c, s) = (cos psi, sin psi)."""
    return sr_ * c + si_ * s, si_ * c - sr_ * s


@njit(cache=True, inline="always")
def _hermite(f0, d0, f1, d1, h, x):
    """The cubic Hermite interpolant at x in [0, 1] of a step of length h."""
    x2 = x * x
    x3 = x2 * x
    return ((2 * x3 - 3 * x2 + 1) * f0 + (x3 - 2 * x2 + x) * h * d0 + (3 * x2 - 2 * x3) * f1
            + (x3 - x2) * h * d1)


class _Hinge(NamedTuple):
    """The hinge per lane: th, dth theta and theta' (lanes,); Xs, Vs, G theta, theta' and g
    at each stage (N_STAGES, lanes); Sn, Cs sin and cos of the stage's theta (lanes,)."""

    th: np.ndarray
    dth: np.ndarray
    Xs: np.ndarray
    Vs: np.ndarray
    G: np.ndarray
    Sn: np.ndarray
    Cs: np.ndarray


class _Modes(NamedTuple):
    """The low-pass modes zeta_k in the case frame: zr, zi (nf, lanes); with the loop closed
    the servo's sums over them at the stage being taken, sums (4, lanes) (else empty)."""

    zr: np.ndarray
    zi: np.ndarray
    sums: np.ndarray


class _Clock(NamedTuple):
    """Per lane: t [s], the step h and h_set, the step the propagators were made for [s];
    left, the steps left in the interval; ip, the piece; io, the next output; tend, the
    interval's end [s]; active; need_setup, at an interval's start; fresh, a new step whose
    propagators are still to be made."""

    t: np.ndarray
    h: np.ndarray
    h_set: np.ndarray
    left: np.ndarray
    ip: np.ndarray
    io: np.ndarray
    tend: np.ndarray
    active: np.ndarray
    need_setup: np.ndarray
    fresh: np.ndarray


class _Consts(NamedTuple):
    """The gyro per lane, as Gyro names them: cB = B, iB = 1 / B, cA = C - A, ck = k,
    cc = c, cx = m x_c, cz = m z_c, can = m^2 (c_z - c_r), cwr = omega, cph = the spin phase, p2 = p^2, tzp = 2 zeta
    p, gre, gim = inv_gain, eps = the accelerometer bias; pre, pim, qre, qim (nf, lanes) the
    low-pass's poles and residues; ctc (4, lanes) Gyro.tc, per kelvin of the piece's dT."""

    cB: np.ndarray
    iB: np.ndarray
    cA: np.ndarray
    ck: np.ndarray
    cc: np.ndarray
    cx: np.ndarray
    cz: np.ndarray
    can: np.ndarray
    cwr: np.ndarray
    cph: np.ndarray
    p2: np.ndarray
    tzp: np.ndarray
    gre: np.ndarray
    gim: np.ndarray
    eps: np.ndarray
    pre: np.ndarray
    pim: np.ndarray
    qre: np.ndarray
    qim: np.ndarray
    ctc: np.ndarray


class _Steps(NamedTuple):
    """What a lane's step length fixes: the hinge's propagators Ec (N_STAGES, 4), Ac
    (N_STAGES, N_STAGES, 2), Eb (N_STAGES, 2), Eh (4,); the modes' ezr, ezi (nf,) over the
    step, gzr, gzi (nf, nb) from the stages' theta, and with the loop closed, for the servo's
    sums over the modes at each stage (_stage_modes): ezsr, ezsi (N_STAGES, nf) the modes'
    e^{mu c h}, mzsr, mzsi (N_STAGES, nf) those times their poles s_k, gsum (N_STAGES,
    N_STAGES, 4) the sums over the modes of their propagators from each earlier stage's theta
    and of those times s_k (re, im, rate re, rate im), qsum (2,) 2 sum r_k; the spin phasor's turn
    to each stage rc, rs and over the step ec, es; the vibration lines' vrc, vrs, vec, ves;
    the platform's trc, trs, trm (ins.schuler_trig) and the Hermite moments hm (nhm, 4) and
    h^(n+1) / (n+1)! fac (nhm,). Every array has a last axis of lanes."""

    Ec: np.ndarray
    Ac: np.ndarray
    Eb: np.ndarray
    Eh: np.ndarray
    ezr: np.ndarray
    ezi: np.ndarray
    gzr: np.ndarray
    gzi: np.ndarray
    ezsr: np.ndarray
    ezsi: np.ndarray
    mzsr: np.ndarray
    mzsi: np.ndarray
    gsum: np.ndarray
    qsum: np.ndarray
    rc: np.ndarray
    rs: np.ndarray
    ec: np.ndarray
    es: np.ndarray
    vrc: np.ndarray
    vrs: np.ndarray
    vec: np.ndarray
    ves: np.ndarray
    trc: np.ndarray
    trs: np.ndarray
    trm: np.ndarray
    hm: np.ndarray
    fac: np.ndarray


class _Drive(NamedTuple):
    """The forcing per lane: the spin phasor cw, sw at t; the vibration lines' phasors vc,
    vs, amplitudes amp and amp nu, ampd (nv, lanes); the piece's force and rate at its start
    f0 and slopes f1 (6, lanes: f_X, f_Y, f_Z, Omega_X, Omega_Y, dT), its start tps; fx, fy, fz
    the stage's specific force and ox, oy, dox, doy the case's rate Omega_X, Omega_Y and
    its derivative there (the piece's and the angular vibration's)."""

    cw: np.ndarray
    sw: np.ndarray
    vc: np.ndarray
    vs: np.ndarray
    amp: np.ndarray
    ampd: np.ndarray
    f0: np.ndarray
    f1: np.ndarray
    tps: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    ox: np.ndarray
    oy: np.ndarray
    dox: np.ndarray
    doy: np.ndarray


class _Plat(NamedTuple):
    """The platform per lane: S, v, b_c and phi (the integral of a rate gyro's reading)."""

    S: np.ndarray
    v: np.ndarray
    bc: np.ndarray
    phi: np.ndarray


class _Servo(NamedTuple):
    """The type-2 servo's states per lane in the case frame (gyro.loop.ServoMatrices), S of
    them (none for the proportional law or an open loop): xr, xi (S, lanes); their rates at
    each stage kr, ki (N_STAGES, S, lanes); the system Ar, Ai (S, S, lanes), br, bi, cr, ci
    (S, lanes), the gimbal torque's forcing tr, ti (S, lanes); at the stage being taken the
    states sr, si (S, lanes), the demodulated sum u (2, lanes) and the servo's W and W' w
    (4, lanes: Re W, Im W, Re W', Im W')."""

    xr: np.ndarray
    xi: np.ndarray
    kr: np.ndarray
    ki: np.ndarray
    Ar: np.ndarray
    Ai: np.ndarray
    br: np.ndarray
    bi: np.ndarray
    cr: np.ndarray
    ci: np.ndarray
    tr: np.ndarray
    ti: np.ndarray
    sr: np.ndarray
    si: np.ndarray
    u: np.ndarray
    w: np.ndarray


class _Track(NamedTuple):
    """What the outputs need per lane: W and W' at the step's start w0r, w0i, d0r, d0i; the
    peaks pk (4, lanes: |W|, tilt, v, S); the true turn angle tar, tai (re, im of Phi_X -
    i Phi_Y); the platform angle eg_r, eg_i (loop closed); the moments of W over the output
    interval macc (lanes, N_LIN_MOMENTS); cm a step's moments (scratch); at the step's
    end W and W' w1 (4, lanes: Re W, Im W, Re W', Im W') and the tilt at both ends tilt_a,
    tilt with b_c at its start bc_a; aw |W| (or the platform angle's) at the step's end and
    look (2, lanes) whether a peak of |W|, of the tilt could lie inside the step (_peaks);
    mwl (N_INS_MOMENTS, lanes) the platform's velocity moments over the step and vt its v
    at the step's end (scratch, _platform_steps)."""

    w0r: np.ndarray
    w0i: np.ndarray
    d0r: np.ndarray
    d0i: np.ndarray
    pk: np.ndarray
    tar: np.ndarray
    tai: np.ndarray
    eg_r: np.ndarray
    eg_i: np.ndarray
    macc: np.ndarray
    cm: np.ndarray
    w1: np.ndarray
    tilt_a: np.ndarray
    tilt: np.ndarray
    bc_a: np.ndarray
    aw: np.ndarray
    look: np.ndarray
    mwl: np.ndarray
    vt: np.ndarray


class _Hunt(NamedTuple):
    """The spin's hunting per lane (Gyro.hunt): aw = omega h [rad/s], nu [rad/s], beta =
    omega h / nu [rad], shaft (1.0: the demodulator's reference is the shaft, 0.0: the drive),
    ph the hunt's phase phi_h [rad]; at each stage of the step the spin rate wst (N_STAGES,
    lanes) [rad/s] (omega throughout without hunting), the modes' input phasor e^{-i shaft
    dpsi} uc, us (N_STAGES, lanes), dpsi = -beta cos(nu t + phi_h) the rotor's lead on the
    drive, and e^{i dpsi} pc, ps (N_STAGES, lanes), which turns the closed loop's sums from the
    shaft's phasor to the drive's (_stage_modes_hunted); ue (2, lanes) the input phasor at the
    step's end (_hunt_stages)."""

    aw: np.ndarray
    nu: np.ndarray
    beta: np.ndarray
    shaft: np.ndarray
    ph: np.ndarray
    wst: np.ndarray
    uc: np.ndarray
    us: np.ndarray
    pc: np.ndarray
    ps: np.ndarray
    ue: np.ndarray


class _Block(NamedTuple):
    """A block's lane arrays, allocated in the kernel (each a separate allocation, so that the
    compiler can prove them apart and vectorise the loops over lanes)."""

    hinge: _Hinge
    modes: _Modes
    clock: _Clock
    consts: _Consts
    steps: _Steps
    drive: _Drive
    plat: _Plat
    track: _Track
    servo: _Servo
    hunt: _Hunt


@njit(cache=True, inline="always")
def _allocate(lanes, nf, nv, ncl, nsv):
    """A block's arrays (_Block), every lane at rest: inactive lanes (h = 0) stay so."""
    ns_ = N_STAGES
    nb = _BNZ.size
    nhm = N_INS_MOMENTS + 1
    hinge = _Hinge(np.zeros(lanes), np.zeros(lanes), np.zeros((ns_, lanes)), np.zeros((ns_, lanes)),
                   np.zeros((ns_, lanes)), np.zeros(lanes), np.ones(lanes))
    nsc = lanes if ncl else 0
    modes = _Modes(np.zeros((nf, lanes)), np.zeros((nf, lanes)), np.zeros((4, nsc)))
    clock = _Clock(np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes, np.int64),
                   np.zeros(lanes, np.int64), np.ones(lanes, np.int64), np.zeros(lanes),
                   np.zeros(lanes, np.bool_), np.zeros(lanes, np.bool_), np.zeros(lanes, np.bool_))
    consts = _Consts(np.ones(lanes), np.ones(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                     np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                     np.ones(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                     np.zeros((nf, lanes)),
                     np.zeros((nf, lanes)), np.zeros((nf, lanes)), np.zeros((nf, lanes)), np.zeros((4, lanes)))
    steps = _Steps(np.zeros((ns_, 4, lanes)), np.zeros((ns_, ns_, 2, lanes)), np.zeros((ns_, 2, lanes)),
                   np.zeros((4, lanes)), np.zeros((nf, lanes)), np.zeros((nf, lanes)), np.zeros((nf, nb, lanes)),
                   np.zeros((nf, nb, lanes)), np.zeros((ns_, ncl, lanes)), np.zeros((ns_, ncl, lanes)),
                   np.zeros((ns_, ncl, lanes)), np.zeros((ns_, ncl, lanes)), np.zeros((ns_, ns_, 4, nsc)),
                   np.zeros((2, nsc)), np.zeros((ns_, lanes)),
                   np.zeros((ns_, lanes)), np.ones(lanes), np.zeros(lanes), np.zeros((ns_, nv, lanes)),
                   np.zeros((ns_, nv, lanes)), np.ones((nv, lanes)), np.zeros((nv, lanes)), np.zeros(lanes),
                   np.zeros(lanes), np.zeros(lanes), np.zeros((nhm, 4, lanes)), np.zeros((nhm, lanes)))
    drive = _Drive(np.zeros(lanes), np.zeros(lanes), np.zeros((nv, lanes)), np.zeros((nv, lanes)),
                   np.zeros((nv, lanes)), np.zeros((nv, lanes)), np.zeros((6, lanes)), np.zeros((6, lanes)),
                   np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                   np.zeros(lanes), np.zeros(lanes), np.zeros(lanes))
    plat = _Plat(np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes))
    track = _Track(np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros((4, lanes)),
                   np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                   np.zeros((lanes, N_LIN_MOMENTS), np.complex128), np.zeros(N_LIN_MOMENTS, np.complex128),
                   np.zeros((4, lanes)), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                   np.zeros((2, lanes), np.bool_), np.zeros((N_INS_MOMENTS, lanes)), np.zeros(lanes))
    servo = _Servo(np.zeros((nsv, lanes)), np.zeros((nsv, lanes)), np.zeros((N_STAGES, nsv, lanes)),
                   np.zeros((N_STAGES, nsv, lanes)), np.zeros((nsv, nsv, lanes)), np.zeros((nsv, nsv, lanes)),
                   np.zeros((nsv, lanes)), np.zeros((nsv, lanes)), np.zeros((nsv, lanes)), np.zeros((nsv, lanes)),
                   np.zeros((nsv, lanes)), np.zeros((nsv, lanes)), np.zeros((nsv, lanes)), np.zeros((nsv, lanes)),
                   np.zeros((2, lanes)), np.zeros((4, lanes)))
    hunt = _Hunt(np.zeros(lanes), np.ones(lanes), np.zeros(lanes), np.zeros(lanes), np.zeros(lanes),
                 np.zeros((ns_, lanes)), np.ones((ns_, lanes)), np.zeros((ns_, lanes)), np.ones((ns_, lanes)),
                 np.zeros((ns_, lanes)), np.zeros((2, lanes)))
    return _Block(hinge, modes, clock, consts, steps, drive, plat, track, servo, hunt)


@njit(cache=True, inline="always")
def _load(l0, nl, gyro, vamp, vnu, bias, start, b):
    """The block's lanes l0 .. l0 + nl - 1: their constants and initial state."""
    hg, md, ck_, cs, dv, pl = b.hinge, b.modes, b.clock, b.consts, b.drive, b.plat
    y0 = start.y0
    nf = md.zr.shape[0]
    nv = dv.amp.shape[0]
    for ln in range(nl):
        i = l0 + ln
        hg.th[ln] = y0[i, 0]
        hg.dth[ln] = y0[i, 1]
        pl.S[ln] = y0[i, 2]
        pl.v[ln] = y0[i, 3]
        pl.bc[ln] = y0[i, 4]
        pl.phi[ln] = y0[i, 5]
        for j in range(nf):
            md.zr[j, ln] = y0[i, 6 + 2 * j]
            md.zi[j, ln] = y0[i, 7 + 2 * j]
        cs.cB[ln] = gyro.B[i]
        cs.iB[ln] = 1.0 / gyro.B[i]
        cs.cA[ln] = gyro.CmA[i]
        cs.ck[ln] = gyro.k[i]
        cs.cc[ln] = gyro.cdamp[i]
        cs.cx[ln] = gyro.mxc[i]
        cs.cz[ln] = gyro.mzc[i]
        cs.can[ln] = gyro.aniso[i]
        cs.cwr[ln] = gyro.omega[i]
        cs.cph[ln] = gyro.psi0[i]
        cs.p2[ln] = gyro.p[i] * gyro.p[i]
        cs.tzp[ln] = 2.0 * gyro.zeta[i] * gyro.p[i]
        cs.gre[ln] = gyro.inv_gain[i].real
        cs.gim[ln] = gyro.inv_gain[i].imag
        cs.eps[ln] = bias[i]
        for j in range(4):
            cs.ctc[j, ln] = gyro.tc[i, j]
        for j in range(nf):
            cs.pre[j, ln] = gyro.fpole[i, j].real
            cs.pim[j, ln] = gyro.fpole[i, j].imag
            cs.qre[j, ln] = gyro.fres[i, j].real
            cs.qim[j, ln] = gyro.fres[i, j].imag
        for m in range(nv):
            dv.amp[m, ln] = vamp[i, m]
            dv.ampd[m, ln] = vamp[i, m] * vnu[i, m]
        sv = b.servo
        for j in range(sv.xr.shape[0]):
            sv.xr[j, ln] = y0[i, 6 + 2 * nf + 2 * j]
            sv.xi[j, ln] = y0[i, 7 + 2 * nf + 2 * j]
            sv.br[j, ln] = gyro.sb[i, j].real
            sv.bi[j, ln] = gyro.sb[i, j].imag
            sv.cr[j, ln] = gyro.sc[j].real
            sv.ci[j, ln] = gyro.sc[j].imag
            sv.tr[j, ln] = gyro.st[i, j].real
            sv.ti[j, ln] = gyro.st[i, j].imag
            for q in range(sv.xr.shape[0]):
                sv.Ar[j, q, ln] = gyro.sA[i, j, q].real
                sv.Ai[j, q, ln] = gyro.sA[i, j, q].imag
        hu = b.hunt
        hu.aw[ln] = gyro.hunt[i, 0]
        hu.nu[ln] = gyro.hunt[i, 1]
        hu.beta[ln] = gyro.hunt[i, 2]
        hu.shaft[ln] = gyro.hunt[i, 3]
        hu.ph[ln] = gyro.hunt[i, 4]
        for st in range(N_STAGES):
            hu.wst[st, ln] = gyro.omega[i]
        ck_.active[ln] = True
        ck_.need_setup[ln] = True
        ck_.t[ln] = start.t_out[0]
        dv.cw[ln] = math.cos(cs.cwr[ln] * ck_.t[ln] + cs.cph[ln])
        dv.sw[ln] = math.sin(cs.cwr[ln] * ck_.t[ln] + cs.cph[ln])


@njit(cache=True, inline="always")
def _first_outputs(l0, nl, rate_mode, drift, angle_of_drift, rates, out, b):
    """W and W' at the start, less the truth, the first peaks and the first output (drift,
    angle_of_drift as the kernel sets them)."""
    hg, md, cs, dv, pl, tr = b.hinge, b.modes, b.consts, b.drive, b.plat, b.track
    sr = np.int64(1 if rates.shape[0] > 1 else 0)
    n_hist = out.hist_w.shape[1]
    for ln in range(nl):
        i = l0 + ln
        tr.w0r[ln], tr.w0i[ln], tr.d0r[ln], tr.d0i[ln] = _reading(
            ln, md.zr, md.zi, hg.th, dv.cw, dv.sw, cs.pre, cs.pim, cs.qre, cs.qim, cs.gre, cs.gim)
        sv = b.servo
        if sv.xr.shape[0] > 0:  # the type-2 servo's W is its state
            sr_ = 0.0
            si_ = 0.0
            for j in range(md.zr.shape[0]):
                sr_ += md.zr[j, ln]
                si_ += md.zi[j, ln]
            ur, ui = _rotated(sr_, si_, dv.cw[ln], dv.sw[ln])
            wr, wi, dr, di = _servo_rates(ln, 0, ur, ui, sv, sv.xr[:, ln], sv.xi[:, ln])
            tr.w0r[ln] += wr
            tr.w0i[ln] += wi
            tr.d0r[ln] += dr
            tr.d0i[ln] += di
        # the indicated error: less the true rate (rate gyros) or angle (displacement). Only
        # an open loop turns, and there the kernel carries minus the reading (its gain is
        # negated, tiers.run_ode): the platform turns at minus the indicated error, so the
        # truth is added back
        ir = i * sr
        if rate_mode:
            tr.w0r[ln] += rates[ir, 0, 0]
            tr.w0i[ln] -= rates[ir, 0, 2]
            tr.d0r[ln] += rates[ir, 0, 1]
            tr.d0i[ln] -= rates[ir, 0, 3]
        else:
            tr.d0r[ln] += rates[ir, 0, 0]
            tr.d0i[ln] -= rates[ir, 0, 2]
        tilt = pl.bc[ln] + (pl.phi[ln] if drift else -tr.w0i[ln])
        tr.pk[0, ln] = 0.0 if angle_of_drift else math.sqrt(tr.w0r[ln] ** 2 + tr.w0i[ln] ** 2)
        tr.pk[1, ln] = abs(tilt)
        if n_hist > 0:
            out.hist_w[i, 0] = complex(tr.w0r[ln], tr.w0i[ln])
            out.hist_tilt[i, 0] = tilt
            out.hist_v[i, 0] = pl.v[ln]
            out.hist_s[i, 0] = pl.S[ln]


@njit(cache=True, inline="always")
def _phasor_turns(l0, nl, vnu, b):
    """The spin phasor's and the vibration lines' turns over each stage offset and the step,
    for the lanes whose step is new (clock.fresh)."""
    stp, fresh, h, cwr = b.steps, b.clock.fresh, b.clock.h, b.consts.cwr
    ec, es, rc, rs, vec, ves, vrc, vrs = stp.ec, stp.es, stp.rc, stp.rs, stp.vec, stp.ves, stp.vrc, stp.vrs
    for ln in range(nl):
        if not fresh[ln]:
            continue
        i = l0 + ln
        hl = h[ln]
        wl = cwr[ln]
        ec[ln] = math.cos(wl * hl)
        es[ln] = math.sin(wl * hl)
        for st in range(N_STAGES):
            rc[st, ln] = math.cos(wl * RK_C[st] * hl)
            rs[st, ln] = math.sin(wl * RK_C[st] * hl)
        for m in range(vnu.shape[1]):
            nu = vnu[i, m]
            vec[m, ln] = math.cos(nu * hl)
            ves[m, ln] = math.sin(nu * hl)
            for st in range(N_STAGES):
                vrc[st, m, ln] = math.cos(nu * RK_C[st] * hl)
                vrs[st, m, ln] = math.sin(nu * RK_C[st] * hl)


@njit(cache=True, inline="always")
def _hinge_propagators(nl, b):
    """The hinge's linear propagators for the step's stages (Lawson), for the lanes whose step
    is new."""
    stp, fresh, h, tzp_, p2_ = b.steps, b.clock.fresh, b.clock.h, b.consts.tzp, b.consts.p2
    Ec, Ac, Eb, Eh = stp.Ec, stp.Ac, stp.Eb, stp.Eh
    for ln in range(nl):
        if not fresh[ln]:
            continue
        hl = h[ln]
        tzp = tzp_[ln]
        p2 = p2_[ln]
        al = 0.5 * tzp
        be = math.sqrt(p2 - al * al)
        for st in range(N_STAGES):
            Ec[st, 0, ln], Ec[st, 1, ln], Ec[st, 2, ln], Ec[st, 3, ln] = _propagator(
                al, be, p2, RK_C[st] * hl)
            for q in range(st):
                a = RK_A[st, q]
                if a != 0.0:
                    _, c0_, _, c1_ = _propagator(al, be, p2, (RK_C[st] - RK_C[q]) * hl)
                    Ac[st, q, 0, ln] = hl * a * c0_
                    Ac[st, q, 1, ln] = hl * a * c1_
            _, c0_, _, c1_ = _propagator(al, be, p2, (1.0 - RK_C[st]) * hl)
            Eb[st, 0, ln] = hl * RK_B[st] * c0_
            Eb[st, 1, ln] = hl * RK_B[st] * c1_
        Eh[0, ln], Eh[1, ln], Eh[2, ln], Eh[3, ln] = _propagator(al, be, p2, hl)


@njit(cache=True, inline="always")
def _mode_propagators(nl, loop_closed, b):
    """The low-pass modes' propagators, mu = s + i omega: over the step, from the stages'
    theta, and with the loop closed to each stage; for the lanes whose step is new."""
    stp, cs, fresh, h, cwr = b.steps, b.consts, b.clock.fresh, b.clock.h, b.consts.cwr
    pre, pim, qre, qim = cs.pre, cs.pim, cs.qre, cs.qim
    ezr, ezi, ezsr, ezsi, gzr, gzi = stp.ezr, stp.ezi, stp.ezsr, stp.ezsi, stp.gzr, stp.gzi
    mzsr, mzsi, gsum, qsum = stp.mzsr, stp.mzsi, stp.gsum, stp.qsum
    for ln in range(nl):
        if not fresh[ln]:
            continue
        hl = h[ln]
        wl = cwr[ln]
        if loop_closed:
            qsum[0, ln] = 0.0
            qsum[1, ln] = 0.0
            for st in range(N_STAGES):
                for q in range(st):
                    for c in range(4):
                        gsum[st, q, c, ln] = 0.0
        for jf in range(pre.shape[0]):
            mr = pre[jf, ln]
            mi = pim[jf, ln] + wl
            qr = qre[jf, ln]
            qi = qim[jf, ln]
            ex = math.exp(mr * hl)
            ezr[jf, ln] = ex * math.cos(mi * hl)
            ezi[jf, ln] = ex * math.sin(mi * hl)
            sr = pre[jf, ln]  # the pole s_k that takes a mode's value to its rate
            si = pim[jf, ln]
            if loop_closed:
                qsum[0, ln] += 2.0 * qr
                qsum[1, ln] += 2.0 * qi
            for st in range(N_STAGES if loop_closed else 0):
                d = RK_C[st] * hl
                ex = math.exp(mr * d)
                er = ex * math.cos(mi * d)
                ei = ex * math.sin(mi * d)
                ezsr[st, jf, ln] = er
                ezsi[st, jf, ln] = ei
                mzsr[st, jf, ln] = sr * er - si * ei
                mzsi[st, jf, ln] = sr * ei + si * er
                for q in range(st):
                    a = RK_A[st, q]
                    if a == 0.0:
                        continue
                    d = (RK_C[st] - RK_C[q]) * hl
                    ex = 2.0 * hl * a * math.exp(mr * d)
                    er = ex * math.cos(mi * d)
                    ei = ex * math.sin(mi * d)
                    gr = qr * er - qi * ei
                    gi = qr * ei + qi * er
                    gsum[st, q, 0, ln] += gr
                    gsum[st, q, 1, ln] += gi
                    gsum[st, q, 2, ln] += sr * gr - si * gi
                    gsum[st, q, 3, ln] += sr * gi + si * gr
            for kb in range(_BNZ.size):
                st = _BNZ[kb]
                d = (1.0 - RK_C[st]) * hl
                ex = 2.0 * hl * RK_B[st] * math.exp(mr * d)
                er = ex * math.cos(mi * d)
                ei = ex * math.sin(mi * d)
                gzr[jf, kb, ln] = qr * er - qi * ei
                gzi[jf, kb, ln] = qr * ei + qi * er


@njit(cache=True, inline="always")
def _platform_moments(nl, ws, b):
    """The platform's step (ins.schuler_trig) and the Hermite moments of its input, for the
    lanes whose step is new; the last of the four passes, so it clears clock.fresh."""
    stp, fresh, h = b.steps, b.clock.fresh, b.clock.h
    trc, trs, trm, hm, fac = stp.trc, stp.trs, stp.trm, stp.hm, stp.fac
    for ln in range(nl):
        if not fresh[ln]:
            continue
        fresh[ln] = False
        hl = h[ln]
        trc[ln], trs[ln], trm[ln] = schuler_trig(hl, ws)
        f = hl
        for nn in range(fac.shape[0]):
            fac[nn, ln] = f
            f *= hl / (nn + 2)
            sc = hl ** (nn + 1)
            hm[nn, 0, ln] = sc * HERMITE_MOMENTS[nn, 0]
            hm[nn, 1, ln] = sc * hl * HERMITE_MOMENTS[nn, 1]
            hm[nn, 2, ln] = sc * HERMITE_MOMENTS[nn, 2]
            hm[nn, 3, ln] = sc * hl * HERMITE_MOMENTS[nn, 3]


@njit(cache=True, inline="always")
def _hunt_stages(lanes, b):
    """With the spin hunting, psi' = omega (1 + h sin(nu t + phi_h)), psi = omega t + psi0 +
    dpsi, dpsi = -beta cos(nu t + phi_h): every step, the rotor's turn to each stage from the
    drive's phasor at the step's start, into steps.rc, rs (so that the stages' cos and sin of
    psi are the shaft's, while drive.cw, sw and steps.ec, es stay the drive's), the spin rate at
    each stage (hunt.wst), the modes' input phasor (hunt.uc, us, ue; 1 with the drive's
    reference) and e^{i dpsi} (hunt.pc, ps). Not called without hunting, whose rc, rs and wst
    (_phasor_turns, _load) stand."""
    t, h, cwr, rc, rs = b.clock.t, b.clock.h, b.consts.cwr, b.steps.rc, b.steps.rs
    hu = b.hunt
    aw, nu, beta, shaft, ph, wst, uc, us, ue = hu.aw, hu.nu, hu.beta, hu.shaft, hu.ph, hu.wst, hu.uc, hu.us, hu.ue
    pc, ps = hu.pc, hu.ps
    for ln in range(lanes):
        tl = t[ln]
        hl = h[ln]
        wl = cwr[ln]
        for st in range(N_STAGES):
            ts = tl + RK_C[st] * hl
            dpsi = -beta[ln] * math.cos(nu[ln] * ts + ph[ln])
            rc[st, ln] = math.cos(wl * RK_C[st] * hl + dpsi)
            rs[st, ln] = math.sin(wl * RK_C[st] * hl + dpsi)
            wst[st, ln] = wl + aw[ln] * math.sin(nu[ln] * ts + ph[ln])
            uc[st, ln] = math.cos(shaft[ln] * dpsi)
            us[st, ln] = -math.sin(shaft[ln] * dpsi)
            pc[st, ln] = math.cos(dpsi)
            ps[st, ln] = math.sin(dpsi)
        dpsi = -beta[ln] * math.cos(nu[ln] * (tl + hl) + ph[ln])
        ue[0, ln] = math.cos(shaft[ln] * dpsi)
        ue[1, ln] = -math.sin(shaft[ln] * dpsi)


@njit(cache=True, inline="always")
def _setup(l0, nl, tp, lev, rates, vnu, vph, t_out, h_target, b):
    """Lanes at the start of an interval: the piece's inputs and the step; a step unlike the
    last is marked fresh for the passes that make its propagators. The arrays shared by the
    threads come one by one (tp .. h_target as Mission and Start name them): taken from a
    bundle, each would count a reference on every call, and the threads would contend for it."""
    ck_, dv = b.clock, b.drive
    t, h, h_set, left, ip, io, tend = ck_.t, ck_.h, ck_.h_set, ck_.left, ck_.ip, ck_.io, ck_.tend
    active, need_setup, fresh = ck_.active, ck_.need_setup, ck_.fresh
    cw, sw, vc, vs, f0, f1, tps = dv.cw, dv.sw, dv.vc, dv.vs, dv.f0, dv.f1, dv.tps
    cwr, cph = b.consts.cwr, b.consts.cph
    sp = np.int64(1 if tp.shape[0] > 1 else 0)
    sl = np.int64(1 if lev.shape[0] > 1 else 0)
    sr = np.int64(1 if rates.shape[0] > 1 else 0)
    n_pieces = tp.shape[1] - 1
    for ln in range(nl):
        if not (active[ln] and need_setup[ln]):
            continue
        need_setup[ln] = False
        i = l0 + ln
        ipl = i * sp
        tl = t[ln]
        while ip[ln] < n_pieces - 1 and tp[ipl, ip[ln] + 1] <= tl:
            ip[ln] += 1
        j = ip[ln]
        e = min(tp[ipl, j + 1], t_out[io[ln]])
        n = max(1, int(math.ceil((e - tl) / h_target[i] - 1e-9)))
        tend[ln] = e
        left[ln] = n
        hl = (e - tl) / n
        h[ln] = hl
        tps[ln] = tp[ipl, j]
        il = i * sl
        ir = i * sr
        for q, c in enumerate((2, 4, 0)):  # f_X, f_Y, f_Z
            f0[q, ln] = lev[il, j, c]
            f1[q, ln] = lev[il, j, c + 1]
        for q, c in enumerate((0, 2)):  # Omega_X, Omega_Y
            f0[3 + q, ln] = rates[ir, j, c]
            f1[3 + q, ln] = rates[ir, j, c + 1]
        if lev.shape[2] > 6:  # the temperature's change from the calibration's [K]
            f0[5, ln] = lev[il, j, 6]
            f1[5, ln] = lev[il, j, 7]
        cw[ln] = math.cos(cwr[ln] * tl + cph[ln])
        sw[ln] = math.sin(cwr[ln] * tl + cph[ln])
        for m in range(vnu.shape[1]):
            ph = vnu[i, m] * tl + vph[i, m]
            vc[m, ln] = math.cos(ph)
            vs[m, ln] = math.sin(ph)
        if abs(hl - h_set[ln]) <= 1e-12 * hl:
            h[ln] = h_set[ln]  # the same step as before: its propagators stand
            continue
        h_set[ln] = hl
        fresh[ln] = True  # the propagators follow, in passes over the lanes


@njit(cache=True, inline="always")
def _stage_state(st, lanes, hg, stp):
    """theta, theta' at stage st from the step's start and the earlier stages' g (Lawson).
    The earlier stages come two to a pass over the lanes, the first with the start, so that
    the stage's theta and theta' are read and written once per pass; the sum is taken in the
    tableau's order, term by term, whatever the passes."""
    th, dth, Xs, Vs, G = hg.th, hg.dth, hg.Xs, hg.Vs, hg.G
    Ec, Ac = stp.Ec, stp.Ac
    nq = _A_NNZ[st]
    q0 = _A_NZ[st, 0]
    for ln in range(lanes):
        x = Ec[st, 0, ln] * th[ln] + Ec[st, 1, ln] * dth[ln]
        y = Ec[st, 2, ln] * th[ln] + Ec[st, 3, ln] * dth[ln]
        if nq > 0:
            x += Ac[st, q0, 0, ln] * G[q0, ln]
            y += Ac[st, q0, 1, ln] * G[q0, ln]
        Xs[st, ln] = x
        Vs[st, ln] = y
    for j in range(1, nq - 1, 2):
        q1 = _A_NZ[st, j]
        q2 = _A_NZ[st, j + 1]
        for ln in range(lanes):
            Xs[st, ln] = Xs[st, ln] + Ac[st, q1, 0, ln] * G[q1, ln] + Ac[st, q2, 0, ln] * G[q2, ln]
            Vs[st, ln] = Vs[st, ln] + Ac[st, q1, 1, ln] * G[q1, ln] + Ac[st, q2, 1, ln] * G[q2, ln]
    if nq > 1 and nq % 2 == 0:
        q1 = _A_NZ[st, nq - 1]
        for ln in range(lanes):
            Xs[st, ln] += Ac[st, q1, 0, ln] * G[q1, ln]
            Vs[st, ln] += Ac[st, q1, 1, ln] * G[q1, ln]


@njit(cache=True, inline="always")
def _stage_force(st, lanes, vaxis, t, h, dv, stp):
    """The specific force and the case's rate at stage st: the piece's lines and the
    vibration lines (engine.bundles.LINE_AXES), an angular one's derivative exactly, amp nu cos, as eq. (2)'s
    -B (Omega' . y') needs it (a finite difference's error would move the 2 omega
    rectification by its share of B / (B + C - A))."""
    f0, f1, tps, fx, fy, fz = dv.f0, dv.f1, dv.tps, dv.fx, dv.fy, dv.fz
    ox, oy, dox, doy = dv.ox, dv.oy, dv.dox, dv.doy
    amp, ampd, vc, vs, vrc, vrs = dv.amp, dv.ampd, dv.vc, dv.vs, stp.vrc, stp.vrs
    cst = RK_C[st]
    for ln in range(lanes):
        ds = t[ln] + cst * h[ln] - tps[ln]
        fx[ln] = f0[0, ln] + f1[0, ln] * ds
        fy[ln] = f0[1, ln] + f1[1, ln] * ds
        fz[ln] = f0[2, ln] + f1[2, ln] * ds
        ox[ln] = f0[3, ln] + f1[3, ln] * ds
        oy[ln] = f0[4, ln] + f1[4, ln] * ds
        dox[ln] = f1[3, ln]
        doy[ln] = f1[4, ln]
    for m in range(vaxis.size):
        ax = vaxis[m]
        if ax < 3:
            for ln in range(lanes):
                val = amp[m, ln] * (vs[m, ln] * vrc[st, m, ln] + vc[m, ln] * vrs[st, m, ln])
                if ax == 0:
                    fx[ln] += val
                elif ax == 1:
                    fy[ln] += val
                else:
                    fz[ln] += val
        else:
            rate, accel = (ox, dox) if ax == 3 else (oy, doy)
            for ln in range(lanes):
                rate[ln] += amp[m, ln] * (vs[m, ln] * vrc[st, m, ln] + vc[m, ln] * vrs[st, m, ln])
                accel[ln] += ampd[m, ln] * (vc[m, ln] * vrc[st, m, ln] - vs[m, ln] * vrs[st, m, ln])


@njit(cache=True, inline="always")
def _stage_trig(st, lanes, big, hg, p2):
    """sin and cos of the stage's theta: the series for every lane (the loop is the same for
    all lanes, so it vectorises), then the library for the lanes whose oscillation is large."""
    th, dth, Xs, Sn, Cs = hg.th, hg.dth, hg.Xs, hg.Sn, hg.Cs
    for ln in range(lanes):
        s_th, c_th = small_angle_trig(Xs[st, ln])
        Sn[ln] = s_th
        Cs[ln] = c_th
    if big:
        for ln in range(lanes):
            if th[ln] * th[ln] + dth[ln] * dth[ln] / p2[ln] > 0.25 * SMALL_ANGLE * SMALL_ANGLE:
                Sn[ln] = math.sin(Xs[st, ln])
                Cs[ln] = math.cos(Xs[st, ln])


@njit(cache=True, inline="always")
def _stage_modes(st, lanes, hg, md, stp):
    """With the loop closed, the servo's sums at stage st into md.sums: sum zeta_k and its
    rate sum (s_k zeta_k + 2 r_k theta) (re, im, rate re, rate im), the servo's turn rate W
    and W' before e^{-i psi} and the gain kappa. A mode at stage st is e^{mu c h} zeta_k
    plus its propagators times the earlier stages' theta; the sums take the propagators
    summed over the modes (_mode_propagators), the earlier stages two to a pass as in
    _stage_state, and then the modes' own parts, a pass per mode."""
    zr, zi, ss, Xs = md.zr, md.zi, md.sums, hg.Xs
    ezsr, ezsi, mzsr, mzsi, gsum, qsum = stp.ezsr, stp.ezsi, stp.mzsr, stp.mzsi, stp.gsum, stp.qsum
    nq = _A_NNZ[st]
    q0 = _A_NZ[st, 0]
    for ln in range(lanes):
        x = Xs[st, ln]
        s0 = 0.0
        s1 = 0.0
        s2 = qsum[0, ln] * x
        s3 = qsum[1, ln] * x
        if nq > 0:
            xq = Xs[q0, ln]
            s0 += gsum[st, q0, 0, ln] * xq
            s1 += gsum[st, q0, 1, ln] * xq
            s2 += gsum[st, q0, 2, ln] * xq
            s3 += gsum[st, q0, 3, ln] * xq
        ss[0, ln] = s0
        ss[1, ln] = s1
        ss[2, ln] = s2
        ss[3, ln] = s3
    for j in range(1, nq - 1, 2):
        q1 = _A_NZ[st, j]
        q2 = _A_NZ[st, j + 1]
        for ln in range(lanes):
            x1 = Xs[q1, ln]
            x2 = Xs[q2, ln]
            ss[0, ln] = ss[0, ln] + gsum[st, q1, 0, ln] * x1 + gsum[st, q2, 0, ln] * x2
            ss[1, ln] = ss[1, ln] + gsum[st, q1, 1, ln] * x1 + gsum[st, q2, 1, ln] * x2
            ss[2, ln] = ss[2, ln] + gsum[st, q1, 2, ln] * x1 + gsum[st, q2, 2, ln] * x2
            ss[3, ln] = ss[3, ln] + gsum[st, q1, 3, ln] * x1 + gsum[st, q2, 3, ln] * x2
    if nq > 1 and nq % 2 == 0:
        q1 = _A_NZ[st, nq - 1]
        for ln in range(lanes):
            x1 = Xs[q1, ln]
            ss[0, ln] += gsum[st, q1, 0, ln] * x1
            ss[1, ln] += gsum[st, q1, 1, ln] * x1
            ss[2, ln] += gsum[st, q1, 2, ln] * x1
            ss[3, ln] += gsum[st, q1, 3, ln] * x1
    for jf in range(zr.shape[0]):
        for ln in range(lanes):
            a = zr[jf, ln]
            b = zi[jf, ln]
            ss[0, ln] += ezsr[st, jf, ln] * a - ezsi[st, jf, ln] * b
            ss[1, ln] += ezsr[st, jf, ln] * b + ezsi[st, jf, ln] * a
            ss[2, ln] += mzsr[st, jf, ln] * a - mzsi[st, jf, ln] * b
            ss[3, ln] += mzsr[st, jf, ln] * b + mzsi[st, jf, ln] * a


@njit(cache=True, inline="always")
def _stage_modes_hunted(st, lanes, hg, md, stp, hu):
    """_stage_modes with the spin hunting. The modes' input at each stage is theta e^{-i shaft
    dpsi} (hunt.uc, us), complex, so the propagators' sums take it a complex product at a time
    (the earlier stages one to a pass: this pass runs only with hunting); and the sums are
    turned by e^{i dpsi} (hunt.pc, ps), so that the e^{-i psi} at the shaft's psi with which
    _stage_servo and _stage_g demodulate them is the drive's e^{-i psi_c} (the modes' frame,
    psi_c = psi - dpsi), as _end_readings demodulates them at the step's end."""
    zr, zi, ss, Xs = md.zr, md.zi, md.sums, hg.Xs
    ezsr, ezsi, mzsr, mzsi, gsum, qsum = stp.ezsr, stp.ezsi, stp.mzsr, stp.mzsi, stp.gsum, stp.qsum
    uc, us, pc, ps = hu.uc, hu.us, hu.pc, hu.ps
    for ln in range(lanes):
        xr = Xs[st, ln] * uc[st, ln]
        xi = Xs[st, ln] * us[st, ln]
        ss[0, ln] = 0.0
        ss[1, ln] = 0.0
        ss[2, ln] = qsum[0, ln] * xr - qsum[1, ln] * xi
        ss[3, ln] = qsum[0, ln] * xi + qsum[1, ln] * xr
    for j in range(_A_NNZ[st]):
        q = _A_NZ[st, j]
        for ln in range(lanes):
            xr = Xs[q, ln] * uc[q, ln]
            xi = Xs[q, ln] * us[q, ln]
            ss[0, ln] += gsum[st, q, 0, ln] * xr - gsum[st, q, 1, ln] * xi
            ss[1, ln] += gsum[st, q, 0, ln] * xi + gsum[st, q, 1, ln] * xr
            ss[2, ln] += gsum[st, q, 2, ln] * xr - gsum[st, q, 3, ln] * xi
            ss[3, ln] += gsum[st, q, 2, ln] * xi + gsum[st, q, 3, ln] * xr
    for jf in range(zr.shape[0]):
        for ln in range(lanes):
            a = zr[jf, ln]
            b = zi[jf, ln]
            ss[0, ln] += ezsr[st, jf, ln] * a - ezsi[st, jf, ln] * b
            ss[1, ln] += ezsr[st, jf, ln] * b + ezsi[st, jf, ln] * a
            ss[2, ln] += mzsr[st, jf, ln] * a - mzsi[st, jf, ln] * b
            ss[3, ln] += mzsr[st, jf, ln] * b + mzsi[st, jf, ln] * a
    for ln in range(lanes):
        c = pc[st, ln]
        s = ps[st, ln]
        a, b = ss[0, ln], ss[1, ln]
        ss[0, ln] = a * c - b * s
        ss[1, ln] = a * s + b * c
        a, b = ss[2, ln], ss[3, ln]
        ss[2, ln] = a * c - b * s
        ss[3, ln] = a * s + b * c


@njit(cache=True, inline="always")
def _stage_servo(st, lanes, b):
    """With a type-2 servo, its states at stage st from the step's start and the earlier
    stages' rates (the tableau's explicit sum: they are slow), their rates there, and the
    servo's W and W' into servo.w, in passes over the lanes that vectorise (within
    _stage_g's pass they kept it scalar: 1.7 times the time of a step)."""
    sv, ss, h = b.servo, b.modes.sums, b.clock.h
    cw, sw, rc, rs = b.drive.cw, b.drive.sw, b.steps.rc, b.steps.rs
    nsv = sv.xr.shape[0]
    for j in range(nsv):
        sr, si = sv.sr[j], sv.si[j]
        for ln in range(lanes):
            sr[ln] = sv.xr[j, ln]
            si[ln] = sv.xi[j, ln]
        for q in range(st):
            a = RK_A[st, q]
            if a == 0.0:
                continue
            kqr, kqi = sv.kr[q, j], sv.ki[q, j]
            for ln in range(lanes):
                sr[ln] += h[ln] * a * kqr[ln]
                si[ln] += h[ln] * a * kqi[ln]
    u, w = sv.u, sv.w
    for ln in range(lanes):
        cps = cw[ln] * rc[st, ln] - sw[ln] * rs[st, ln]
        sps = sw[ln] * rc[st, ln] + cw[ln] * rs[st, ln]
        u[0, ln] = ss[0, ln] * cps + ss[1, ln] * sps
        u[1, ln] = ss[1, ln] * cps - ss[0, ln] * sps
        w[0, ln] = 0.0
        w[1, ln] = 0.0
        w[2, ln] = 0.0
        w[3, ln] = 0.0
    kr, ki, sr, si = sv.kr[st], sv.ki[st], sv.sr, sv.si
    for j in range(nsv):  # a pass per term, each with few arrays (rule iv of the module docstring)
        br, bi, tr, ti = sv.br[j], sv.bi[j], sv.tr[j], sv.ti[j]
        for ln in range(lanes):
            kr[j, ln] = br[ln] * u[0, ln] - bi[ln] * u[1, ln] + tr[ln]
            ki[j, ln] = br[ln] * u[1, ln] + bi[ln] * u[0, ln] + ti[ln]
        for q in range(nsv):
            ar, ai = sv.Ar[j, q], sv.Ai[j, q]
            for ln in range(lanes):
                kr[j, ln] += ar[ln] * sr[q, ln] - ai[ln] * si[q, ln]
                ki[j, ln] += ar[ln] * si[q, ln] + ai[ln] * sr[q, ln]
        cr, ci = sv.cr[j], sv.ci[j]
        for ln in range(lanes):
            w[0, ln] += cr[ln] * sr[j, ln] - ci[ln] * si[j, ln]
            w[1, ln] += cr[ln] * si[j, ln] + ci[ln] * sr[j, ln]
        for ln in range(lanes):
            w[2, ln] += cr[ln] * kr[j, ln] - ci[ln] * ki[j, ln]
            w[3, ln] += cr[ln] * ki[j, ln] + ci[ln] * kr[j, ln]


@njit(cache=True, inline="always")
def _stage_g(st, lanes, loop_closed, b):
    """g, theta'' less its linear part, at stage st of every lane (eq. 2); with a type-2
    servo its W and W' from _stage_servo."""
    hg, md, cs, dv, stp, sw_ = b.hinge, b.modes, b.consts, b.drive, b.steps, b.servo.w
    nsv = b.servo.xr.shape[0]
    Xs, Vs, G, Sn, Cs = hg.Xs, hg.Vs, hg.G, hg.Sn, hg.Cs
    cw, sw, rc, rs, fx, fy, fz = dv.cw, dv.sw, stp.rc, stp.rs, dv.fx, dv.fy, dv.fz
    sox, soy, sdox, sdoy = dv.ox, dv.oy, dv.dox, dv.doy
    cB, iB, cA, ck, cc, cx, cz, p2, tzp = cs.cB, cs.iB, cs.cA, cs.ck, cs.cc, cs.cx, cs.cz, cs.p2, cs.tzp
    can, ctc, wst, f0, f1, tps, t, h = cs.can, cs.ctc, b.hunt.wst, dv.f0, dv.f1, dv.tps, b.clock.t, b.clock.h
    ss, gre, gim = md.sums, cs.gre, cs.gim
    cst = RK_C[st]
    for ln in range(lanes):
        x = Xs[st, ln]
        y = Vs[st, ln]
        # the temperature's change at the stage: c, k, m x_c, m z_c at it (the linear part
        # p2, tzp stays at the calibration's: g carries the difference)
        dT = f0[5, ln] + f1[5, ln] * (t[ln] + cst * h[ln] - tps[ln])
        cps = cw[ln] * rc[st, ln] - sw[ln] * rs[st, ln]
        sps = sw[ln] * rc[st, ln] + cw[ln] * rs[st, ln]
        ox = sox[ln]
        oy = soy[ln]
        dox = sdox[ln]
        doy = sdoy[ln]
        if loop_closed:  # the servo's rate W = kappa e^{-i psi} sum zeta and its W'
            sr_, si_, dr_, di_ = ss[0, ln], ss[1, ln], ss[2, ln], ss[3, ln]
            ar, ai = sr_ * cps + si_ * sps, si_ * cps - sr_ * sps
            br, bi = dr_ * cps + di_ * sps, di_ * cps - dr_ * sps
            ox += ar * gre[ln] - ai * gim[ln]
            oy -= ar * gim[ln] + ai * gre[ln]
            dox += br * gre[ln] - bi * gim[ln]
            doy -= br * gim[ln] + bi * gre[ln]
            if nsv > 0:  # the type-2 servo's, from _stage_servo
                ox += sw_[0, ln]
                oy -= sw_[1, ln]
                dox += sw_[2, ln]
                doy -= sw_[3, ln]
        acc = hinge_acceleration(x, y, Sn[ln], Cs[ln], cps, sps, (fx[ln], fy[ln], fz[ln]), (ox, oy, dox, doy),
                                 (cB[ln], iB[ln], cA[ln], ck[ln] + ctc[1, ln] * dT, cc[ln] + ctc[0, ln] * dT,
                                  cx[ln] + ctc[2, ln] * dT, cz[ln] + ctc[3, ln] * dT, wst[st, ln], can[ln]))
        G[st, ln] = acc + p2[ln] * x + tzp[ln] * y


@njit(cache=True, inline="always")
def _stage_point(st, lanes, t, h, b):
    """Stage st in one pass over the lanes, for a step with the loop open, no vibration line
    and the series for sin and cos holding in every lane: the specific force, sin and cos of
    theta and g (eq. 2), as _stage_force, _stage_trig and _stage_g give them, without their
    arrays between."""
    hg, cs, dv, stp = b.hinge, b.consts, b.drive, b.steps
    Xs, Vs, G = hg.Xs, hg.Vs, hg.G
    cw, sw, rc, rs, f0, f1, tps = dv.cw, dv.sw, stp.rc, stp.rs, dv.f0, dv.f1, dv.tps
    cB, iB, cA, ck, cc, cx, cz, p2, tzp = cs.cB, cs.iB, cs.cA, cs.ck, cs.cc, cs.cx, cs.cz, cs.p2, cs.tzp
    can, ctc, wst = cs.can, cs.ctc, b.hunt.wst
    cst = RK_C[st]
    for ln in range(lanes):
        x = Xs[st, ln]
        y = Vs[st, ln]
        ds = t[ln] + cst * h[ln] - tps[ln]
        dT = f0[5, ln] + f1[5, ln] * ds
        force = (f0[0, ln] + f1[0, ln] * ds, f0[1, ln] + f1[1, ln] * ds, f0[2, ln] + f1[2, ln] * ds)
        s_th, c_th = small_angle_trig(x)
        cps = cw[ln] * rc[st, ln] - sw[ln] * rs[st, ln]
        sps = sw[ln] * rc[st, ln] + cw[ln] * rs[st, ln]
        rate = (f0[3, ln] + f1[3, ln] * ds, f0[4, ln] + f1[4, ln] * ds, f1[3, ln], f1[4, ln])
        acc = hinge_acceleration(x, y, s_th, c_th, cps, sps, force, rate,
                                 (cB[ln], iB[ln], cA[ln], ck[ln] + ctc[1, ln] * dT, cc[ln] + ctc[0, ln] * dT,
                                  cx[ln] + ctc[2, ln] * dT, cz[ln] + ctc[3, ln] * dT, wst[st, ln], can[ln]))
        G[st, ln] = acc + p2[ln] * x + tzp[ln] * y


@njit(cache=True, inline="always")
def _advance(lanes, hg, md, stp, ck_, dv, sv, hunting, hu):
    """The step's end: the low-pass modes from the stages' theta, the hinge, the servo's
    states from their stage rates, time and the phasors. With the spin hunting and the
    shaft's reference, the modes (in the drive's frame, turning at omega) take the complex
    input theta e^{-i dpsi} (_hunt_stages): the demodulator multiplies by e^{-i psi}, and
    psi = omega t + psi0 + dpsi."""
    th, dth, Xs, G = hg.th, hg.dth, hg.Xs, hg.G
    zr, zi, ezr, ezi, gzr, gzi = md.zr, md.zi, stp.ezr, stp.ezi, stp.gzr, stp.gzi
    Eh, Eb, t, h = stp.Eh, stp.Eb, ck_.t, ck_.h
    if hunting:
        uc, us = hu.uc, hu.us
        for jf in range(zr.shape[0]):
            for ln in range(lanes):
                a = zr[jf, ln]
                b = zi[jf, ln]
                ar = ezr[jf, ln] * a - ezi[jf, ln] * b
                ai = ezr[jf, ln] * b + ezi[jf, ln] * a
                for kb in range(_BNZ.size):
                    st = _BNZ[kb]
                    xr = Xs[st, ln] * uc[st, ln]
                    xi = Xs[st, ln] * us[st, ln]
                    ar += gzr[jf, kb, ln] * xr - gzi[jf, kb, ln] * xi
                    ai += gzr[jf, kb, ln] * xi + gzi[jf, kb, ln] * xr
                zr[jf, ln] = ar
                zi[jf, ln] = ai
    for jf in range(zr.shape[0] if not hunting else 0):
        for ln in range(lanes):  # the sum's length is fixed, so the compiler unrolls it
            a = zr[jf, ln]
            b = zi[jf, ln]
            ar = ezr[jf, ln] * a - ezi[jf, ln] * b
            ai = ezr[jf, ln] * b + ezi[jf, ln] * a
            for kb in range(_BNZ.size):
                ar += gzr[jf, kb, ln] * Xs[_BNZ[kb], ln]
                ai += gzi[jf, kb, ln] * Xs[_BNZ[kb], ln]
            zr[jf, ln] = ar
            zi[jf, ln] = ai
    for ln in range(lanes):
        x = Eh[0, ln] * th[ln] + Eh[1, ln] * dth[ln]
        y = Eh[2, ln] * th[ln] + Eh[3, ln] * dth[ln]
        for kb in range(_BNZ.size):
            x += Eb[_BNZ[kb], 0, ln] * G[_BNZ[kb], ln]
            y += Eb[_BNZ[kb], 1, ln] * G[_BNZ[kb], ln]
        th[ln] = x
        dth[ln] = y
    for j in range(sv.xr.shape[0]):
        for ln in range(lanes):
            for kb in range(_BNZ.size):
                st = _BNZ[kb]
                sv.xr[j, ln] += h[ln] * RK_B[st] * sv.kr[st, j, ln]
                sv.xi[j, ln] += h[ln] * RK_B[st] * sv.ki[st, j, ln]
    cw, sw, ec, es = dv.cw, dv.sw, stp.ec, stp.es
    vc, vs, vec, ves = dv.vc, dv.vs, stp.vec, stp.ves
    for ln in range(lanes):
        t[ln] += h[ln]
        c_ = cw[ln] * ec[ln] - sw[ln] * es[ln]
        sw[ln] = sw[ln] * ec[ln] + cw[ln] * es[ln]
        cw[ln] = c_
    for m in range(vc.shape[0]):
        for ln in range(lanes):
            c_ = vc[m, ln] * vec[m, ln] - vs[m, ln] * ves[m, ln]
            vs[m, ln] = vs[m, ln] * vec[m, ln] + vc[m, ln] * ves[m, ln]
            vc[m, ln] = c_


@njit(cache=True, inline="always")
def _series_holds(lanes, hg, p2):
    """Whether the series for sin and cos holds for every lane this step: while the
    oscillation's amplitude sqrt(theta^2 + theta'^2 / p^2) stays within half of SMALL_ANGLE
    (a factor 2 for what the forcing adds within a step). Each lane's choice is its own
    (_stage_trig) and the series comes from one loop for all lanes, so no sample's numbers
    depend on which samples share its block."""
    th, dth = hg.th, hg.dth
    big = False
    for ln in range(lanes):
        if th[ln] * th[ln] + dth[ln] * dth[ln] / p2[ln] > 0.25 * SMALL_ANGLE * SMALL_ANGLE:
            big = True
    return not big


@njit(cache=True, inline="always")
def _end_readings(nl, turning, rate_mode, hunting, b):
    """W and W' at the step's end of every lane, into track.w1 (Re W, Im W, Re W',
    Im W'): the reading, and when the case turns less the true rate (rate gyros) or the true
    angle turned since t = 0 (displacement), the rate linear within the step. With the spin
    hunting, the modes' input in W' is theta e^{-i dpsi} (hunt.ue, as _advance)."""
    zr, zi, th, cw, sw = b.modes.zr, b.modes.zi, b.hinge.th, b.drive.cw, b.drive.sw
    pre, pim, qre, qim, gre, gim = b.consts.pre, b.consts.pim, b.consts.qre, b.consts.qim, b.consts.gre, b.consts.gim
    f0, f1, tps, t, h, active = b.drive.f0, b.drive.f1, b.drive.tps, b.clock.t, b.clock.h, b.clock.active
    tar, tai, w1 = b.track.tar, b.track.tai, b.track.w1
    # the modes' sums in a pass per mode over all the lanes, the additions in _reading's order
    # (a lane at a time, a loop over the modes inside kept this scalar: 13 % of the kernel's
    # instructions on the benchmark's case); an idle lane's w1 is never read again
    for ln in range(nl):
        w1[0, ln] = 0.0
        w1[1, ln] = 0.0
        w1[2, ln] = 0.0
        w1[3, ln] = 0.0
    ue = b.hunt.ue
    for j in range(zr.shape[0] if hunting else 0):
        for ln in range(nl):
            xr = th[ln] * ue[0, ln]
            xi = th[ln] * ue[1, ln]
            w1[0, ln] += zr[j, ln]
            w1[1, ln] += zi[j, ln]
            w1[2, ln] += pre[j, ln] * zr[j, ln] - pim[j, ln] * zi[j, ln] + 2.0 * (qre[j, ln] * xr - qim[j, ln] * xi)
            w1[3, ln] += pre[j, ln] * zi[j, ln] + pim[j, ln] * zr[j, ln] + 2.0 * (qre[j, ln] * xi + qim[j, ln] * xr)
    for j in range(zr.shape[0] if not hunting else 0):
        for ln in range(nl):
            w1[0, ln] += zr[j, ln]
            w1[1, ln] += zi[j, ln]
            w1[2, ln] += pre[j, ln] * zr[j, ln] - pim[j, ln] * zi[j, ln] + 2.0 * qre[j, ln] * th[ln]
            w1[3, ln] += pre[j, ln] * zi[j, ln] + pim[j, ln] * zr[j, ln] + 2.0 * qim[j, ln] * th[ln]
    sv = b.servo
    if sv.xr.shape[0] > 0:  # the type-2 servo's W and W' from its states and the demodulated sum
        for ln in range(nl):
            ur, ui = _rotated(w1[0, ln], w1[1, ln], cw[ln], sw[ln])
            w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln] = _servo_rates(ln, 0, ur, ui, sv, sv.xr[:, ln], sv.xi[:, ln])
    else:
        for ln in range(nl):  # every lane, so that the pass vectorises: a finished lane's is never read
            w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln] = _demodulated(ln, w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln],
                                                                      cw, sw, gre, gim)
    if not turning:
        return
    for ln in range(nl):
        if not active[ln]:
            continue
        hl = h[ln]
        ds = t[ln] - tps[ln]
        oxb = f0[3, ln] + f1[3, ln] * ds
        oyb = f0[4, ln] + f1[4, ln] * ds
        oxa = oxb - f1[3, ln] * hl
        oya = oyb - f1[4, ln] * hl
        tar[ln] += 0.5 * hl * (oxa + oxb)
        tai[ln] -= 0.5 * hl * (oya + oyb)
        if rate_mode:  # minus the reading, so the truth added back (_first_outputs)
            w1[0, ln] += oxb
            w1[1, ln] -= oyb
            w1[2, ln] += f1[3, ln]
            w1[3, ln] -= f1[4, ln]
        else:
            w1[0, ln] += tar[ln]
            w1[1, ln] += tai[ln]
            w1[2, ln] += oxb
            w1[3, ln] -= oyb


@njit(cache=True, inline="always")
def _hermite_moment(hm, nn, ln, u0, u0d, u1, u1d):
    """Moment nn over lane ln's step of the Hermite interpolant of a signal with values u0, u1 and
    rates u0d, u1d at the step's ends (steps.hm's weights)."""
    return hm[nn, 0, ln] * u0 + hm[nn, 1, ln] * u0d + hm[nn, 2, ln] * u1 + hm[nn, 3, ln] * u1d


@njit(cache=True, inline="always")
def _platform_steps(nl, drift, angle_of_drift, platform, ws, b):
    """The platform over the step of every lane, its input phi_e = -Im W (or with drift its
    integral phi) by the moments of the Hermite interpolant; with the loop closed the
    platform angle. Keeps the tilt at both ends (track.tilt_a, track.tilt) and b_c at the
    start (track.bc_a) for the peaks.

    A finished lane is stepped too, on its last step's coefficients: its block is dropped
    once every lane is done and nothing reads its state after its metrics, and a pass with
    no branch over the lanes vectorises (a lane at a time, this was 12 % of the kernel's
    instructions, benchmarks/kernel_profile.py). Each pass has few arrays, as the compiler
    vectorises a loop only when it can check cheaply that its arrays do not overlap; the
    arithmetic is schuler_step's, an output at a time."""
    hm, fac, trc, trs, trm = b.steps.hm, b.steps.fac, b.steps.trc, b.steps.trs, b.steps.trm
    S, v, bc, phi, eps = b.plat.S, b.plat.v, b.plat.bc, b.plat.phi, b.consts.eps
    w0r, w0i, d0r, d0i, w1 = b.track.w0r, b.track.w0i, b.track.d0r, b.track.d0i, b.track.w1
    eg_r, eg_i, tilt_a, tilt, bc_a = b.track.eg_r, b.track.eg_i, b.track.tilt_a, b.track.tilt, b.track.bc_a
    gravity, radius = platform.gravity, platform.radius
    mwl, vt = b.track.mwl, b.track.vt
    if angle_of_drift:  # the platform angle, by the interpolant's integral
        for ln in range(nl):
            eg_r[ln] += _hermite_moment(hm, 0, ln, w0r[ln], d0r[ln], w1[0, ln], w1[2, ln])
            eg_i[ln] += _hermite_moment(hm, 0, ln, w0i[ln], d0i[ln], w1[1, ln], w1[3, ln])
    if drift:
        for ln in range(nl):
            tilt_a[ln] = bc[ln] + phi[ln]
    else:
        for ln in range(nl):
            tilt_a[ln] = bc[ln] + -w0i[ln]
    for ln in range(nl):
        bc_a[ln] = bc[ln]
    if drift:  # the velocity moments with phi at the step's start, then phi at its end
        for ln in range(nl):
            u0, u0d, u1, u1d = -w0i[ln], -d0i[ln], -w1[1, ln], -w1[3, ln]
            for nn in range(N_INS_MOMENTS):
                mwl[nn, ln] = (gravity * (phi[ln] * fac[nn, ln] + _hermite_moment(hm, nn + 1, ln, u0, u0d, u1, u1d))
                               + eps[ln] * fac[nn, ln])
        for ln in range(nl):
            phi[ln] += _hermite_moment(hm, 0, ln, -w0i[ln], -d0i[ln], -w1[1, ln], -w1[3, ln])
    else:
        for ln in range(nl):
            u0, u0d, u1, u1d = -w0i[ln], -d0i[ln], -w1[1, ln], -w1[3, ln]
            for nn in range(N_INS_MOMENTS):
                mwl[nn, ln] = gravity * _hermite_moment(hm, nn, ln, u0, u0d, u1, u1d) + eps[ln] * fac[nn, ln]
    # the Schuler step an output at a time (S from the old v and b_c, then v aside, then b_c
    # from the old v), so that no pass has more arrays than the compiler checks for overlap
    for ln in range(nl):
        S[ln] = schuler_position(S[ln], v[ln], bc[ln], ws, radius, (mwl[0, ln], mwl[1, ln], mwl[2, ln], mwl[3, ln]),
                                 trs[ln], trm[ln])
    for ln in range(nl):
        vt[ln] = schuler_velocity(v[ln], bc[ln], ws, radius, (mwl[0, ln], mwl[1, ln], mwl[2, ln], mwl[3, ln]), trc[ln],
                                  trs[ln])
    for ln in range(nl):
        bc[ln] = schuler_tilt(v[ln], bc[ln], ws, radius, (mwl[0, ln], mwl[1, ln], mwl[2, ln], mwl[3, ln]), trc[ln],
                              trs[ln])
    for ln in range(nl):
        v[ln] = vt[ln]
    if drift:
        for ln in range(nl):
            tilt[ln] = bc[ln] + phi[ln]
    else:
        for ln in range(nl):
            tilt[ln] = bc[ln] + -w1[1, ln]


@njit(cache=True, inline="always")
def _step_moments(nl, b):
    """The moments of W over the step of every active lane, appended to its output
    interval's."""
    hm, h, active = b.steps.hm, b.clock.h, b.clock.active
    w0r, w0i, d0r, d0i, w1, cm, macc = b.track.w0r, b.track.w0i, b.track.d0r, b.track.d0i, b.track.w1, b.track.cm, b.track.macc
    for ln in range(nl):
        if not active[ln]:
            continue
        w1r, w1i, d1r, d1i = w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln]
        for nn in range(N_LIN_MOMENTS):
            cm[nn] = complex(_hermite_moment(hm, nn, ln, w0r[ln], d0r[ln], w1r, d1r),
                             _hermite_moment(hm, nn, ln, w0i[ln], d0i[ln], w1i, d1i))
        append_moments(macc[ln], cm, h[ln])


@njit(cache=True, inline="always")
def _peaks(nl, drift, angle_of_drift, b):
    """The peaks of |W|, the tilt, v and S of every active lane: at the step's end and,
    where the interpolant's bound says a new peak could lie between the ends, at
    _PEAK_POINTS within the step.

    In three passes, so that the two over every lane vectorise (a lane at a time, with the
    points inside, this was the kernel's largest scalar code): the ends' values and whether
    to look inside, against the peaks as the step found them; the points inside, a lane at a
    time, where a lane looks; the ends' values into the peaks. A maximum does not depend on
    the order its values come in, so the peaks are those of the one pass it was (the
    comparisons are the same, so a NaN is passed over as it was). A finished
    lane's peaks move on after its metrics are written, and are never read again."""
    pk, h, active, S, v, bc = b.track.pk, b.clock.h, b.clock.active, b.plat.S, b.plat.v, b.plat.bc
    w0r, w0i, d0r, d0i, w1 = b.track.w0r, b.track.w0i, b.track.d0r, b.track.d0i, b.track.w1
    eg_r, eg_i, tilt_a, tilt, bc_a = b.track.eg_r, b.track.eg_i, b.track.tilt_a, b.track.tilt, b.track.bc_a
    aw, look = b.track.aw, b.track.look
    if angle_of_drift:  # |eps| at the step ends: it moves by parts in 1e-2 of itself a step
        for ln in range(nl):
            aw[ln] = math.sqrt(eg_r[ln] ** 2 + eg_i[ln] ** 2)
            look[0, ln] = False
    else:
        for ln in range(nl):
            a1 = math.sqrt(w1[0, ln] * w1[0, ln] + w1[1, ln] * w1[1, ln])
            a0 = math.sqrt(w0r[ln] ** 2 + w0i[ln] ** 2)
            slope = (4.0 / 27.0) * h[ln] * (math.sqrt(d0r[ln] ** 2 + d0i[ln] ** 2)
                                            + math.sqrt(w1[2, ln] * w1[2, ln] + w1[3, ln] * w1[3, ln]))
            aw[ln] = a1
            look[0, ln] = max(a0, a1) + slope > pk[0, ln]
    if drift:
        for ln in range(nl):
            look[1, ln] = False
    else:
        for ln in range(nl):
            tslope = (4.0 / 27.0) * h[ln] * (abs(d0i[ln]) + abs(w1[3, ln]))
            look[1, ln] = max(abs(tilt_a[ln]), abs(tilt[ln])) + tslope > pk[1, ln]
    for ln in range(nl):
        if not active[ln] or not (look[0, ln] or look[1, ln]):
            continue
        hl = h[ln]
        w1r, w1i, d1r, d1i = w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln]
        if look[0, ln]:
            for x in _PEAK_POINTS:
                xr = _hermite(w0r[ln], d0r[ln], w1r, d1r, hl, x)
                xi = _hermite(w0i[ln], d0i[ln], w1i, d1i, hl, x)
                am = math.sqrt(xr * xr + xi * xi)
                if am > pk[0, ln]:
                    pk[0, ln] = am
        if look[1, ln]:
            u0, u0d, u1, u1d = -w0i[ln], -d0i[ln], -w1i, -d1i
            for x in _PEAK_POINTS:
                tx = bc_a[ln] + (bc[ln] - bc_a[ln]) * x + _hermite(u0, u0d, u1, u1d, hl, x)
                if abs(tx) > pk[1, ln]:
                    pk[1, ln] = abs(tx)
    for ln in range(nl):  # a NaN is passed over, as the comparison it was
        pk[0, ln] = aw[ln] if aw[ln] > pk[0, ln] else pk[0, ln]
        pk[1, ln] = abs(tilt[ln]) if abs(tilt[ln]) > pk[1, ln] else pk[1, ln]
        pk[2, ln] = abs(v[ln]) if abs(v[ln]) > pk[2, ln] else pk[2, ln]
        pk[3, ln] = abs(S[ln]) if abs(S[ln]) > pk[3, ln] else pk[3, ln]


@njit(cache=True, inline="always")
def _interval_ends(l0, nl, t_out, out, b):
    """The step's end becomes the next step's start; lanes at their interval's end take the
    exact time, an output if it is one, and at the mission's end their metrics. Returns the
    lanes that finished. (out is read only at an output, which is rare: see _setup.)"""
    t, tend, left, io, h, active, need_setup = (b.clock.t, b.clock.tend, b.clock.left, b.clock.io, b.clock.h,
                                                b.clock.active, b.clock.need_setup)
    w0r, w0i, d0r, d0i, w1, tilt, macc, pk = (b.track.w0r, b.track.w0i, b.track.d0r, b.track.d0i, b.track.w1,
                                               b.track.tilt, b.track.macc, b.track.pk)
    S, v = b.plat.S, b.plat.v
    done = 0
    for ln in range(nl):
        if not active[ln]:
            continue
        w0r[ln], w0i[ln], d0r[ln], d0i[ln] = w1[0, ln], w1[1, ln], w1[2, ln], w1[3, ln]
        left[ln] -= 1
        if left[ln] > 0:
            continue
        t[ln] = tend[ln]
        need_setup[ln] = True
        i = l0 + ln
        o = io[ln]
        if tend[ln] < t_out[o] * (1.0 - 1e-15):
            continue
        if out.hist_w.shape[1] > 0:
            out.hist_w[i, o] = complex(w1[0, ln], w1[1, ln])
            out.hist_tilt[i, o] = tilt[ln]
            out.hist_v[i, o] = v[ln]
            out.hist_s[i, o] = S[ln]
        if out.hist_m.shape[1] > 0:
            for nn in range(N_LIN_MOMENTS):
                out.hist_m[i, o - 1, nn] = macc[ln, nn]
                macc[ln, nn] = 0.0
        io[ln] = o + 1
        if o + 1 < t_out.size:
            continue
        active[ln] = False
        h[ln] = 0.0
        done += 1
        for q in range(4):
            out.metrics[i, q] = pk[q, ln]
        out.metrics[i, 4] = abs(S[ln])
    return done


@njit(cache=True, nogil=True, error_model="numpy")
def _integrate_range(lo, hi, setting, gyro, mission, platform, start, out):
    """Blocks lo .. hi - 1 of setting.lanes samples each, as integrate describes; run by
    threads.over_threads on one part of them per call, without the GIL."""
    ns = out.metrics.shape[0]
    lanes = setting.lanes
    nf = gyro.fpole.shape[1]
    ncl = nf if setting.loop_closed else 0
    nsv = gyro.sc.size
    ws = math.sqrt(platform.gravity / platform.radius)
    # loop closed: the case turns at the servo's W = kappa e^{-i psi} sum zeta_k (inv_gain holds
    # kappa, so the output W is that drift); the platform integrates it, and a displacement
    # gyro's metric is its integral (the platform angle)
    drift = setting.rate_mode or setting.loop_closed
    angle_of_drift = setting.loop_closed and not setting.rate_mode
    tp, lev, rates, vaxis, vnu, vph = mission.tp, mission.lev, mission.rates, mission.vaxis, mission.vnu, mission.vph
    t_out, h_target = start.t_out, start.h_target
    want_cm = out.hist_m.shape[1] > 0
    # the stages in one pass over the lanes each (_stage_point) where nothing else is needed
    plain = not setting.loop_closed and vaxis.size == 0
    for blk in range(lo, hi):
        l0 = np.int64(blk) * lanes
        nl = min(lanes, ns - l0)
        b = _allocate(lanes, nf, vaxis.size, ncl, nsv)
        _load(l0, nl, gyro, mission.vamp, vnu, platform.bias, start, b)
        _first_outputs(l0, nl, setting.rate_mode, drift, angle_of_drift, rates, out, b)
        n_active = nl
        while n_active > 0:
            _setup(l0, nl, tp, lev, rates, vnu, vph, t_out, h_target, b)
            _phasor_turns(l0, nl, vnu, b)
            _hinge_propagators(nl, b)
            _mode_propagators(nl, setting.loop_closed, b)
            _platform_moments(nl, ws, b)
            if setting.hunting:
                _hunt_stages(lanes, b)
            # one step of every lane (inactive lanes have h = 0 and stay put); the parts are
            # called here, not from a function of their own, as numba copies an inlined
            # function's whole body at each level of inlining (compile time)
            big = not _series_holds(lanes, b.hinge, b.consts.p2)
            if plain and not big:
                for st in range(N_STAGES):
                    _stage_state(st, lanes, b.hinge, b.steps)
                    _stage_point(st, lanes, b.clock.t, b.clock.h, b)
            else:
                for st in range(N_STAGES):
                    _stage_state(st, lanes, b.hinge, b.steps)
                    _stage_force(st, lanes, vaxis, b.clock.t, b.clock.h, b.drive, b.steps)
                    _stage_trig(st, lanes, big, b.hinge, b.consts.p2)
                    if setting.loop_closed and setting.hunting:
                        _stage_modes_hunted(st, lanes, b.hinge, b.modes, b.steps, b.hunt)
                    elif setting.loop_closed:
                        _stage_modes(st, lanes, b.hinge, b.modes, b.steps)
                    if nsv > 0:
                        _stage_servo(st, lanes, b)
                    _stage_g(st, lanes, setting.loop_closed, b)
            _advance(lanes, b.hinge, b.modes, b.steps, b.clock, b.drive, b.servo, setting.hunting, b.hunt)
            _end_readings(nl, setting.turning, setting.rate_mode, setting.hunting, b)
            _platform_steps(nl, drift, angle_of_drift, platform, ws, b)
            if want_cm:
                _step_moments(nl, b)
            _peaks(nl, drift, angle_of_drift, b)
            n_active -= _interval_ends(l0, nl, t_out, out, b)


class Setting(NamedTuple):
    """lanes: samples a block integrates in lockstep (LANES; passed at run time, not as a
    constant, so that the compiler vectorises the loops over samples instead of unrolling
    them); rate_mode: the gyro reads a rate; loop_closed: the case servoed to null the
    pick-off (gyro.loop), W is then the platform's drift, which the platform integrates;
    turning: whether mission.rates holds any turn (the indicated error is then the reading
    less the true rate, or for a displacement gyro the true angle turned since t = 0);
    hunting: whether any sample's spin hunts (Gyro.hunt), open loop or closed."""

    lanes: int
    rate_mode: bool
    loop_closed: bool
    turning: bool
    hunting: bool = False


class Gyro(NamedTuple):
    """The gyro per sample (ns,): B, CmA, k, cdamp, mxc, mzc, omega, aniso as
    engine.gyro_ode.hinge_acceleration takes them; p, zeta the natural frequency and damping ratio
    of the linear part; inv_gain 1 / the calibrated scale factor, or with loop_closed the
    servo's kappa = -beta / G_d (gyro.loop), so that W is the platform's drift; fpole, fres
    (ns, nf) the low-pass; psi0 the spin phase, the rotor's angle psi = omega t + psi0 at t = 0;
    with a type-2 servo its system in the case frame (gyro.loop.ServoMatrices), sA (ns, S, S),
    sb (ns, S), sc (S,), and st (ns, S) the gimbal torque's forcing g T / J (S = 0 without);
    aniso m^2 (c_z - c_r), the hinge compliance's torque per f_x f_z [kg^2 m/N]; tc (ns, 4) per
    kelvin of the mission's dT (lev's column 6): dc/dT, dk/dT, d(m x_c)/dT, d(m z_c)/dT
    (gyro.temperature_coefficients; zeros at the calibration's temperature); hunt (ns, 5)
    the spin's hunting psi' = omega (1 + h sin(nu t + phi_h)): omega h [rad/s], nu [rad/s],
    omega h / nu [rad], 1.0 for the shaft's reference, 0.0 for the drive's, and phi_h [rad]
    (zeros: none)."""

    B: np.ndarray
    CmA: np.ndarray
    k: np.ndarray
    cdamp: np.ndarray
    mxc: np.ndarray
    mzc: np.ndarray
    omega: np.ndarray
    p: np.ndarray
    zeta: np.ndarray
    inv_gain: np.ndarray
    fpole: np.ndarray
    fres: np.ndarray
    psi0: np.ndarray
    sA: np.ndarray
    sb: np.ndarray
    sc: np.ndarray
    st: np.ndarray
    aniso: np.ndarray
    tc: np.ndarray
    hunt: np.ndarray


class Start(NamedTuple):
    """y0 (ns, 6 + 2 nf + 2 S) the initial theta, theta', S, v, b_c, phi, then the modes zeta_k
    (re, im) and the servo's states (re, im); h_target (ns,) the longest step [s]; t_out (n_out,) the output times, the last
    the mission's end."""

    y0: np.ndarray
    h_target: np.ndarray
    t_out: np.ndarray


def integrate(setting: Setting, gyro: Gyro, mission: Mission, platform: Platform, start: Start,
              out: Outputs) -> None:
    """Integrate every sample over the mission, setting.lanes samples at a time; writes
    out, the moments of W over each output interval about its end from the same cubic Hermite
    interpolant as the platform's input.

    The kernel's parts are inlined into it (numba inline="always"), so that its lane arrays
    are allocations the compiler sees and the loops over lanes vectorise (called as separate
    functions, the parts ran 2.0 - 2.4 times slower, measured in benchmarks/ode.py).

    Parameters
    ----------
    setting : Setting
        Lanes, the mode, the loop, whether the case turns.
    gyro : Gyro
        The gyro per sample.
    mission : Mission
        The ODE tier takes tp, lev, rates and the sine lines vaxis, vamp, vnu, vph.
    platform : Platform
        The Schuler loop and the accelerometer bias.
    start : Start
        The initial state, the longest step, the output times.
    out : Outputs
        Metrics and histories, written [SI].
    """
    over_threads(_integrate_range, (out.metrics.shape[0] + setting.lanes - 1) // setting.lanes, setting, gyro,
                 mission, platform, start, out)
