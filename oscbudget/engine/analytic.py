"""The compiled pass over samples: gyro envelope terms -> exact Schuler steps -> metrics.

One sample at a time (threads over samples), one piece at a time. Inside a piece the gyro's
indicated error is a short sum of exponential-polynomial terms (engine.gyro_analytic), so every
step is exact: the terms advance by multiplication, the Schuler loop takes the moments of
its input in closed form (expoly, engine.schuler). A transient shorter than the output step is
therefore integrated exactly, and peaks between output points are caught by looking inside a
step wherever a bound on the terms says the running peak could be exceeded (PEAK_RTOL): |W|
and the tilt by bisection (_search), v and S on a fine grid where they can turn (_refine).
Nothing here allocates per step; memory does not grow with mission length.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from oscbudget.engine.bundles import Mission, Outputs, Platform
from oscbudget.engine.expoly import append_moments, step_coefficients
from oscbudget.engine.gyro_analytic import closed_loop_piece, conventional_piece, oscillogyro_piece
from oscbudget.engine.schuler import N_INS_MOMENTS, schuler_step, schuler_trig
from oscbudget.engine.threads import over_threads

#: relative tolerance of every peak metric (the refinement's sampling error bound)
PEAK_RTOL = 1e-3
#: at most this many fine steps of a step for the tilt, v and S (_refine), and this many
#: levels of bisection for |W| (_search)
_MAX_FINE = 200_000
_MAX_LEVELS = 18

MODEL_OSCILLOGYRO = 0
MODEL_CONVENTIONAL = 1
#: what _search looks for: |W|, |eg|, the tilt of a rate-type platform (b_c + phi), the tilt
#: of a displacement gyro's (b_c - Im W)
SEARCH_W, SEARCH_EG, SEARCH_TILT_DRIFT, SEARCH_TILT = 0, 1, 2, 3

_NMOM = N_INS_MOMENTS + 1  # one more for a rate input's integral
#: moments of W per output interval handed to the INS layer (m_0 .. m_4)
N_LIN_MOMENTS = _NMOM


@njit(cache=True, inline="always")
def _mag(z):
    """|z| without hypot's overflow care (every magnitude here is far from overflow)."""
    return math.sqrt(z.real * z.real + z.imag * z.imag)


@njit(cache=True)
def _powers(L, out):
    """out[n] = L^(n+1) / (n+1)!, the moments of a constant."""
    f = L
    for n in range(out.size):
        out[n] = f
        f *= L / (n + 2)


@njit(cache=True)
def _coefficients(nm, kap, L, E, P, Q, G, slot, work):
    """Step coefficients of every term for a step of length L, into E[slot], P[slot], Q[slot],
    and G[slot] = max(1, |E|), the growth bound of each term over the step."""
    for t in range(nm):
        step_coefficients(kap[t], L, _NMOM, E[slot, t:t + 1], P[slot, t], Q[slot, t], work)
        g = _mag(E[slot, t])
        G[slot, t] = g if g > 1.0 else 1.0


@njit(cache=True, inline="always")
def _excess(nm, kmag, c0, c1, G, slot, L, rate_mode):
    """How far a sum of terms, and the platform's gyro input (the sum itself, or with
    rate_mode its running integral), can rise above the chord between their values at the
    ends of a step of length L.

    Per term the smaller of L^2/8 max|f''| and the size bound (2 |f|, or 2 |f| / |kappa| for
    the integral of an oscillation). Returns (excess of the sum, its curvature bound, bound
    on max |sum| over the step, excess of the input, curvature bound of the input, bound on
    the input's rate of change).
    """
    ex = 0.0
    curv = 0.0
    top = 0.0
    ex_i = 0.0
    curv_i = 0.0
    slope = 0.0
    q = 0.125 * L * L
    for t in range(nm):
        g = G[slot, t]
        a1 = _mag(c1[t]) if c1[t] != 0 else 0.0
        size = (_mag(c0[t]) + a1 * L) * g
        if size == 0.0:
            continue
        k = kmag[t]
        top += size
        slope += k * size + a1 * g
        f2 = k * k * size + 2.0 * k * a1 * g
        curv += f2
        e = q * f2
        ex += e if e < 2.0 * size else 2.0 * size
        if rate_mode:
            f2 = k * size + a1 * g
            cap = 2.0 * size / k if k > 0 else 1e300
            e = q * f2
        else:
            cap = 2.0 * size
        curv_i += f2
        ex_i += e if e < cap else cap
    return ex, curv, top, ex_i, curv_i, top if rate_mode else slope


@njit(cache=True, inline="always")
def _prune(nm, kap, c0, c1, kmag, E, P, Q, G, floor, lev, lev_depth):
    """Drop the decaying terms (the low-pass's settling, a transient) that have fallen below
    floor: the last term takes the place (and the regular step's coefficients, slots 0 and 2,
    and the lev_depth levels of _search held for it) of each dropped one. Returns the new
    number of terms."""
    LE, LP, LQ = lev
    t = 0
    while t < nm:
        if kap[t].real < 0.0 and c1[t] == 0 and _mag(c0[t]) < floor:
            last = nm - 1
            kap[t] = kap[last]
            c0[t] = c0[last]
            c1[t] = c1[last]
            kmag[t] = kmag[last]
            for sl in (0, 2):
                E[sl, t] = E[sl, last]
                G[sl, t] = G[sl, last]
                for n in range(P.shape[2]):
                    P[sl, t, n] = P[sl, last, n]
                    Q[sl, t, n] = Q[sl, last, n]
            for j in range(lev_depth):
                LE[j, t] = LE[j, last]
                LP[j, t] = LP[j, last]
                LQ[j, t] = LQ[j, last]
            nm = last
        else:
            t += 1
    return nm


@njit(cache=True, inline="always")
def _advance(nm, c0, c1, E, P, Q, slot, L, mom, nmom, cm, want_cm):
    """Moments of -Im(W) over the step into mom[0..nmom-1] (and, with want_cm, of W itself
    into cm[0..4]); advance the terms; return W and its integral over the step."""
    for n in range(nmom):
        mom[n] = 0.0
    if want_cm:
        for n in range(cm.size):
            cm[n] = 0.0
    w = 0.0j
    iw = 0.0j
    for t in range(nm):
        a0 = c0[t]
        a1 = c1[t]
        if a0 == 0 and a1 == 0:
            continue
        if a1 == 0:  # a term that does not ramp: a1's products are zeros, which change no sum
            iw += a0 * P[slot, t, 0]
            for n in range(nmom):
                z0 = P[slot, t, n]
                mom[n] -= a0.real * z0.imag + a0.imag * z0.real
            if want_cm:
                for n in range(cm.size):
                    cm[n] += a0 * P[slot, t, n]
            a0 = a0 * E[slot, t]
            c0[t] = a0
            w += a0
            continue
        iw += a0 * P[slot, t, 0] + a1 * Q[slot, t, 0]
        for n in range(nmom):
            z0 = P[slot, t, n]
            z1 = Q[slot, t, n]
            mom[n] -= a0.real * z0.imag + a0.imag * z0.real + a1.real * z1.imag + a1.imag * z1.real
        if want_cm:
            for n in range(cm.size):
                cm[n] += a0 * P[slot, t, n] + a1 * Q[slot, t, n]
        e = E[slot, t]
        a0 = (a0 + a1 * L) * e
        c0[t] = a0
        c1[t] = a1 * e
        w += a0
    return w, iw


class Setting(NamedTuple):
    """model: MODEL_OSCILLOGYRO or MODEL_CONVENTIONAL; rate_mode: the gyro reads a rate
    (the platform integrates it); loop_closed: the platform servoed to null the pick-off
    (gyro.loop), W is then the platform's drift [rad/s] and a displacement gyro's metric its
    integral; steady: the gyro starts in steady state; h [s] the internal step, n_sub
    internal steps per output step; duration [s]."""

    model: int
    rate_mode: bool
    loop_closed: bool
    steady: bool
    h: float
    n_sub: int
    duration: float


class Gyro(NamedTuple):
    """The gyro per sample (ns,): mxB, mzB, lam, omega, b, inv_gain its constants (for the
    conventional model mxB, mzB hold m x_c / H, m z_c / H and cvc, cvk (ns, nc) its
    vibration drift terms); fpole, fres (ns, n_f) the demodulator low-pass's poles and
    residues (gyro.demod); cpole, cres (ns, N) the closed loop's (N = 0 open loop), ctorque
    (ns, 2, N) the gimbal torque's forcing of its modes (engine.gyro_analytic.closed_loop_piece); spin
    e^{i psi0}, the rotor's angle at t = 0 (the spin phase); kB (ns,) the hinge compliance's
    m^2 (c_z - c_r) / B [s^2/m^2], and xu, xw (ns, nx) the lines' unit terms its static x line
    products take, xz (nx,) 1 where a term multiplies f_Z, 0 where f_X - i f_Y
    (engine.compliance.line_units; nx = 0 without compliance); tco (ns, 4) per kelvin of the
    piece's dT (lev's column 6, constant per piece here: engine.temperature.split_temperature):
    d(zeta p)/dT, d(p^2)/dT, d(m x_c / B)/dT, d(m z_c / B)/dT (zeros at calibration); ca
    (ns, N, N), cc (ns, N), cg (ns, 2, N) the closed loop's real system matrix at calibration
    over its physical state x, its output Y over x and the gimbal torque's two halves' input
    columns, G (T / J) e^{i psi0} and its conjugate (gyro.loop.loop_matrix), given where the
    loop follows the temperature (_loop_at; (ns, 0, 0), (ns, 0), (ns, 2, 0) where it does not,
    and cpole, cres, ctorque serve every piece); hunt (ns, 2 Q + 1) the spin's
    hunting's R_q, q = -Q .. Q, as read (gyro.hunting.harmonics) and hnu (ns,) its frequency
    [rad/s] (both empty without hunting: _hunted)."""

    mxB: np.ndarray
    mzB: np.ndarray
    lam: np.ndarray
    omega: np.ndarray
    b: np.ndarray
    inv_gain: np.ndarray
    fpole: np.ndarray
    fres: np.ndarray
    cpole: np.ndarray
    cres: np.ndarray
    ctorque: np.ndarray
    cvc: np.ndarray
    cvk: np.ndarray
    spin: np.ndarray
    kB: np.ndarray
    xu: np.ndarray
    xw: np.ndarray
    xz: np.ndarray
    tco: np.ndarray
    ca: np.ndarray
    cc: np.ndarray
    cg: np.ndarray
    hunt: np.ndarray
    hnu: np.ndarray


@njit(cache=True, inline="always")
def _modal_at(gy, i, dT):
    """lam, b, m x_c / B, m z_c / B of sample i at the temperature change dT [K]: zeta p and
    p^2 moved by their coefficients (engine.temperature.modal_at, the same in numpy)."""
    if dT == 0.0:
        return gy.lam[i], gy.b[i], gy.mxB[i], gy.mzB[i]
    zp = -gy.lam[i].real + gy.tco[i, 0] * dT
    lr, li = gy.lam[i].real, gy.lam[i].imag
    pd = math.sqrt(lr * lr + li * li + gy.tco[i, 1] * dT - zp * zp)
    return -zp + 1j * pd, -0.5j / pd, gy.mxB[i] + gy.tco[i, 2] * dT, gy.mzB[i] + gy.tco[i, 3] * dT


@njit(cache=True)
def _loop_at(gy, i, dT, yl, lbuf, carry):
    """The closed loop of sample i at the temperature change dT into lbuf = (poles, resid,
    torque, V, out, at): its matrix at calibration (gy.ca) with the gyro's row moved,
    theta'' = -p^2(T) theta - 2 zeta p(T) theta' + ..., the servo left as calibrated (it is
    electronics), diagonalised, x = V y, as gyro.loop.loop_modes does; out = C V and at[0]
    = dT. With carry, the modal state yl (y_j = out_j (V^-1 x)_j, the scaling
    closed_loop_piece's residues take) is carried over by the physical state x, which is
    continuous across the change: x = V_old (y_old / out_old), y_new = out_new (V_new^-1 x).
    A mode the output does not see (out_j = 0) carries nothing, as at calibration."""
    poles, resid, torque, V, out, at = lbuf
    n = poles.size
    x = np.zeros(n)
    if carry:
        for r in range(n):
            acc = 0.0j
            for k in range(n):
                if out[k] != 0:
                    acc += V[r, k] * (yl[k] / out[k])
            x[r] = acc.real
    A = gy.ca[i].astype(np.complex128)
    A[1, 0] -= gy.tco[i, 1] * dT
    A[1, 1] -= 2.0 * gy.tco[i, 0] * dT
    w, Vn = np.linalg.eig(A)
    Vi = np.linalg.inv(Vn)
    for k in range(n):
        o = 0.0j
        for r in range(n):
            o += gy.cc[i, r] * Vn[r, k]
        t0 = 0.0j
        t1 = 0.0j
        y = 0.0j
        for r in range(n):
            t0 += Vi[k, r] * gy.cg[i, 0, r]
            t1 += Vi[k, r] * gy.cg[i, 1, r]
            y += Vi[k, r] * x[r]
        poles[k] = w[k]
        resid[k] = o * Vi[k, 1]
        torque[0, k] = 0.5 * o * t0
        torque[1, k] = 0.5 * o * t1
        out[k] = o
        if carry:
            yl[k] = o * y
        for r in range(n):
            V[r, k] = Vn[r, k]
    at[0] = dT


@njit(cache=True, inline="always")
def _piece_terms(st, gy, i, j, span, lev, il, forcing, state, terms, scratch):
    """The terms of piece j (oscillogyro, closed or open loop, or conventional gyro) into
    terms = (kap, c0, c1); returns their number and the oscillogyro's modal state q. span :
    (t0, L) the piece;  forcing : (ra, rb, rw, nvib);  state : (q, z, yl, lbuf) the open
    loop's modal and filter state, the closed loop's, and the closed loop at the piece's
    temperature (_loop_at);  scratch : (pz, py).

    The hinge compliance (engine.compliance) adds k_B f_Z (f_X - i f_Y) to the lateral slot:
    within a ramp its product is quadratic, and the slot takes its chord over the piece
    (split_ramps cuts the pieces where that matters); and k_B times the piece's f_Z or
    f_X - i f_Y to each line's unit term in the slots after the vibration's.

    The temperature (lev's column 6, one dT per piece) sets the piece's modal constants
    (_modal_at); where it differs from the last piece's, q is carried over by theta and
    theta' (theta = 2 Re q, theta' = 2 Re(lam q)), which are continuous. With the loop
    closed and gy.ca given, the loop's modes follow the gyro's constants at dT too
    (_loop_at, once per change of dT), its state carried by the physical state."""
    t0, L = span
    ra, rb, rw, nvib = forcing
    q, z, yl, lbuf = state
    kap, c0, c1 = terms
    pz, py = scratch
    az0, az1, ax0, ax1, ay0, ay1 = (lev[il, j, 0], lev[il, j, 1], lev[il, j, 2], lev[il, j, 3], lev[il, j, 4],
                                    lev[il, j, 5])
    if st.model == MODEL_OSCILLOGYRO:
        lam, bm, mxB, mzB = gy.lam[i], gy.b[i], gy.mxB[i], gy.mzB[i]
        if lev.shape[2] > 6:
            dT = lev[il, j, 6]
            lam, bm, mxB, mzB = _modal_at(gy, i, dT)
            if j > 0 and lev[il, j - 1, 6] != dT:  # theta, theta' continuous across the change
                lp = _modal_at(gy, i, lev[il, j - 1, 6])[0]
                a = q.real
                q = a + 1j * (lam.real * a - (lp * q).real) / lam.imag
        # the lateral force acts at the rotor's angle omega t + psi0 (spin e^{i psi0}): at
        # omega with the phase psi0, as the vibration's terms already carry it
        spin = gy.spin[i]
        kB = gy.kB[i]
        ra[0] = mxB * az0
        ra[1] = (-mzB + kB * az0) * (ax0 - 1j * ay0) * spin
        rb[0] = 0.0
        rb[1] = 0.0
        nx = gy.xz.size
        for k in range(nx):
            by = az0 + 0j if gy.xz[k] == 1 else ax0 - 1j * ay0
            ra[nvib + 2 + k] = kB * by * gy.xu[i, k]
            rb[nvib + 2 + k] = 0.0
        # the demodulator's reference turns with the rotor: every term of the reading gains
        # e^{-i psi0}, so that the filter's state is carried as if psi0 were 0 (the piece is linear)
        inv_gain = gy.inv_gain[i] * np.conj(spin)
        steady = st.steady and j == 0
        loop = (gy.cpole[i], gy.cres[i])
        ctq = gy.ctorque[i]
        if st.loop_closed and gy.ca.shape[1] > 0:
            # a sample without damping or stiffness coefficients keeps one loop throughout
            dTl = lev[il, j, 6] if gy.tco[i, 0] != 0.0 or gy.tco[i, 1] != 0.0 else 0.0
            if j == 0 or lbuf[5][0] != dTl:
                _loop_at(gy, i, dTl, yl, lbuf, j > 0)
            loop = (lbuf[0], lbuf[1])
            ctq = lbuf[2]
        if steady and (az1 != 0 or ax1 != 0 or ay1 != 0):
            # a ramp at t = 0 starts from the steady state of the level there, not from a
            # ramp since long ago: that state (a piece of no length), then the ramp's transient
            if st.loop_closed:
                closed_loop_piece(t0, 0.0, (gy.omega[i], spin), loop, (gy.fpole[i], gy.fres[i]),
                                  (ra, rb, rw, nvib + 2 + nx), ctq, yl, True, terms, (py[0], py[1]))
            else:
                _, q = oscillogyro_piece(t0, 0.0, (lam, gy.omega[i], bm), inv_gain,
                                         (ra, rb, rw, nvib + 2 + nx), (gy.fpole[i], gy.fres[i]), q, z, True, terms,
                                         (pz[0], pz[1]))
            steady = False
        rb[0] = mxB * az1
        # the product's chord over the piece: (f_Z f_perp)(L) - (f_Z f_perp)(0), over L
        chord = az1 * (ax0 - 1j * ay0) + (az0 + az1 * L) * (ax1 - 1j * ay1)
        rb[1] = (-mzB * (ax1 - 1j * ay1) + kB * chord) * spin
        for k in range(nx):
            by = az1 + 0j if gy.xz[k] == 1 else ax1 - 1j * ay1
            rb[nvib + 2 + k] = kB * by * gy.xu[i, k]
        if st.loop_closed:
            nm = closed_loop_piece(t0, L, (gy.omega[i], spin), loop, (gy.fpole[i], gy.fres[i]),
                                   (ra, rb, rw, nvib + 2 + nx), ctq, yl, steady, terms, (py[0], py[1]))
            return nm, q
        return oscillogyro_piece(t0, L, (lam, gy.omega[i], bm), inv_gain, (ra, rb, rw, nvib + 2 + nx),
                                 (gy.fpole[i], gy.fres[i]), q, z, steady, terms, (pz[0], pz[1]))
    w0 = gy.mzB[i] * (ax0 - 1j * ay0)  # engine.gyro_analytic.conventional_drift
    w1 = gy.mzB[i] * (ax1 - 1j * ay1)
    return conventional_piece(t0, w0, w1, gy.cvc[i], gy.cvk[i], gy.cvc.shape[1], kap, c0, c1), q


@njit(cache=True, inline="always")
def _hunted(nm, t0, ratio, nu, kap, c0, c1):
    """The spin's hunting on a piece's nm terms: the reading times R(t) = sum_q R_q e^{i q nu t},
    q = -Q .. Q (ratio (2 Q + 1,), gyro.hunting.harmonics; t from the mission's start, the
    piece's tau from t0), each term (c0 + c1 tau) e^{kappa tau} 2 Q + 1, at kappa + i q nu;
    returns (2 Q + 1) nm."""
    nq = ratio.size
    qc = nq // 2
    slot = 1
    for k in range(nq):
        if k == qc:
            continue
        q = k - qc
        e = ratio[k] * complex(math.cos(q * nu * t0), math.sin(q * nu * t0))
        for m in range(nm):
            kap[slot * nm + m] = kap[m] + 1j * q * nu
            c0[slot * nm + m] = e * c0[m]
            c1[slot * nm + m] = e * c1[m]
        slot += 1
    for m in range(nm):
        c0[m] = ratio[qc] * c0[m]
        c1[m] = ratio[qc] * c1[m]
    return nq * nm


@njit(cache=True, inline="always")
def _fine_steps(ends, bounds, peaks, Ls, env, drift, angle_of_drift):
    """Where the step needs a closer look so that no peak inside it is missed by more than
    PEAK_RTOL: the exact values lie within `excess` of the chord between the step's ends, and
    a closer look is taken only where that could beat the running peak. Returns (ref_g,
    ref_t, cv_t, n): the values _search's bisection for |W| and for the tilt is good to
    PEAK_RTOL of (0: no search), the tilt's curvature bound, and the fine steps of _refine
    for v and S (0: none).

    ends : ((aw_a, aw), (tilt_a, tilt), (v_a, v), (S_a, S), (bc_a, bc), eg_a) at the step's
    two ends;  bounds : _excess's;  peaks : (pk_g, pk_t, pk_v, pk_s);  env : (g, R, eps)."""
    (aw_a, aw), (tilt_a, new_tilt), (v_a, v), (S_a, S), (bc_a, bc), eg_a = ends
    ex_g, cv_g, ub_g, ex_u, cv_u, du = bounds
    pk_g, pk_t, pk_v, pk_s = peaks
    gravity, radius, eps = env
    if angle_of_drift:  # the metric is |eg|, which rises above its chord by ex_u at most
        aw_a = _mag(eg_a)
        ex_g = ex_u
        cv_g = cv_u
        ub_g = 1e300
    # |b_c''| = |g (b_c + phi_e) + eps| / R
    cv_bc = (gravity * (max(abs(tilt_a), abs(new_tilt)) + ex_u) + abs(eps)) / radius
    ex_t = ex_u + 0.125 * Ls * Ls * cv_bc  # how far the tilt can leave its chord
    top_g = max(aw_a, aw)
    top_t = max(abs(tilt_a), abs(new_tilt))
    ref_g = 0.0
    if min(top_g + ex_g, ub_g) > max(pk_g, top_g) * (1.0 + PEAK_RTOL) and cv_g > 0:
        # a value reached or, where the terms cancel to less than PEAK_RTOL of the bound,
        # PEAK_RTOL of the bound
        ref_g = max(pk_g, top_g, PEAK_RTOL * ex_g)
    # v' = g tilt + eps and S' = v: each can peak inside the step only where its derivative
    # may vanish there (a turn); elsewhere it is monotonic and its peak is at an end
    top_v = max(abs(v_a), abs(v))
    ex_v = 0.125 * Ls * Ls * gravity * (du + top_v / radius)
    turn_v = gravity * (min(tilt_a, new_tilt) - ex_t) + eps <= 0.0 <= gravity * (max(tilt_a, new_tilt) + ex_t) + eps
    turn_s = min(v_a, v) - ex_v <= 0.0 <= max(v_a, v) + ex_v
    need_v = turn_v and top_v + ex_v > max(pk_v, top_v) * (1.0 + PEAK_RTOL)
    top_s = max(abs(S_a), abs(S))
    need_s = turn_s and top_s + 0.125 * Ls * Ls * (gravity * (top_t + ex_t) + abs(eps)) > (
        max(pk_s, top_s) * (1.0 + PEAK_RTOL))
    if not drift:  # tilt = b_c + u with |u| <= ub_g
        ex_t = min(ex_t, abs(bc_a) + abs(bc - bc_a) + ub_g - top_t)
    cv_t = cv_u + cv_bc  # the tilt's curvature bound
    ref_t = max(pk_t, top_t, ex_t)  # the tilt, v and S: PEAK_RTOL of the larger of peak and bound
    need_t = top_t + ex_t > max(pk_t, top_t) * (1.0 + PEAK_RTOL) and cv_t > 0
    if not (need_v or need_s) or cv_t <= 0:
        return ref_g, ref_t if need_t else 0.0, cv_t, 0
    lf = math.sqrt(8.0 * PEAK_RTOL * ref_t / cv_t)
    return ref_g, ref_t if need_t else 0.0, cv_t, int(math.ceil(Ls / max(lf, Ls / _MAX_FINE)))


@njit(cache=True, inline="always")
def _depth(Ls, curv, ref):
    """The levels of bisection at which an interval's curvature term L^2/8 curv is at most
    PEAK_RTOL of ref (0: no search)."""
    if ref <= 0.0:
        return 0
    return min(_MAX_LEVELS, max(1, int(math.ceil(math.log2(Ls * math.sqrt(curv / (8.0 * PEAK_RTOL * ref)))))))


@njit(cache=True)
def _levels(nm, kap, Ls, depth, held, lev, work):
    """The coefficients of _search's bisection for a step of length Ls into lev = (LE, LP,
    LQ): at level j (0 .. depth - 1) the sub-step Ls 2^(j - depth)'s e^{kappa l} and the
    integrals of e^{kappa s} and s e^{kappa s} over it, per term.

    held (0 < held < depth) levels of the same step are in lev already, for depth held: level
    j of those is level j + depth - held now (the same sub-step, bit for bit), so they move up
    and only the depth - held finer ones are computed. A regular step's search deepens one
    level at a time as the running peak and the curvature ask: computed afresh each time,
    these were a quarter of a random-vibration run."""
    LE, LP, LQ = lev
    up = depth - held if 0 < held < depth else depth
    for j in range(depth - 1, up - 1, -1):
        for t in range(nm):
            LE[j, t] = LE[j - up, t]
            LP[j, t] = LP[j - up, t]
            LQ[j, t] = LQ[j - up, t]
    for j in range(up):
        sub = Ls * 2.0 ** (j - depth)
        for t in range(nm):
            step_coefficients(kap[t], sub, 1, LE[j, t:t + 1], LP[j, t:t + 1], LQ[j, t:t + 1], work)


@njit(cache=True)
def _search_buffers(nmax):
    """_levels' arrays for nmax terms, and _search's scratch (a slot per level and two more)."""
    levels = (np.zeros((_MAX_LEVELS, nmax), np.complex128), np.zeros((_MAX_LEVELS, nmax), np.complex128),
              np.zeros((_MAX_LEVELS, nmax), np.complex128))
    ns = _MAX_LEVELS + 2
    scratch = (np.zeros((ns, nmax), np.complex128), np.zeros((ns, nmax), np.complex128), np.zeros(ns, np.complex128),
               np.zeros(ns, np.int64), np.zeros(ns), np.zeros(ns, np.int64), np.zeros(ns, np.int64))
    return levels, scratch


@njit(cache=True)
def _search(nm, start, ends, lev, depth, Ls, bound, pk, kind, scratch):
    """The peak of a metric over the step just taken, to PEAK_RTOL, by bisection: an interval
    is settled once the chord bound (the larger end value plus L^2/8 times the metric's
    curvature bound over the step) cannot beat the running peak by PEAK_RTOL, or once its
    curvature term is PEAK_RTOL of ref (a value reached, or the floor _fine_steps sets);
    otherwise its midpoint is evaluated exactly and both halves are looked at, left to right,
    the terms carried forward from the left end. Most of the step is settled by a few wide
    intervals; the cost goes where the metric comes near its peak.

    kind : SEARCH_W |W|, SEARCH_EG |eg|, SEARCH_TILT_DRIFT |b_c + phi| (phi = phi_a -
    Im(eg - eg_a)), SEARCH_TILT |b_c - Im W|, b_c taken on its chord (it leaves that by
    L^2/8 |b_c''|, below 1e-10 of the Schuler loop's scale);  start : (s0, s1, eg_a, bc_a,
    bc_b, phi_a) at the step's start (bc_b at its end);  ends : the metric at its ends;
    bound : (curv, ref);  lev : _levels';  scratch : (C0, C1, EG, pos, val, slot, free).
    Returns the peak."""
    s0, s1, eg_a, bc_a, bc_b, phi_a = start
    curv, ref = bound
    LE, LP, LQ = lev
    C0, C1, EG, pos, val, slot, free = scratch
    top = 1.0 + PEAK_RTOL
    with_eg = kind == SEARCH_EG or kind == SEARCH_TILT_DRIFT
    floor = PEAK_RTOL * ref
    pk = max(pk, ends[0], ends[1])
    for k in range(depth + 1):
        free[k] = k + 1
    nfree = depth + 1
    ls = 0  # the left end's slot (its terms and eg)
    ramps = False
    for m in range(nm):
        C0[0, m] = s0[m]
        C1[0, m] = s1[m]
        ramps = ramps or s1[m] != 0
    EG[0] = eg_a
    left = 0
    v_left = ends[0]
    pos[0] = 1 << depth  # the pending right ends, nearest on top; the step's end has no slot
    val[0] = ends[1]
    slot[0] = -1
    sp = 1
    unit = Ls / (1 << depth)
    while sp > 0:
        r = sp - 1
        n = pos[r] - left
        L = n * unit
        rem = 0.125 * L * L * curv
        if n == 1 or rem <= floor or max(v_left, val[r]) + rem <= pk * top:
            free[nfree] = ls
            nfree += 1
            ls = slot[r]
            left = pos[r]
            v_left = val[r]
            sp -= 1
            continue
        half = n >> 1
        j = 0
        while (2 << j) <= half:
            j += 1
        ms = free[nfree - 1]
        nfree -= 1
        sub = half * unit
        w = 0.0j
        eg = EG[ls]
        if ramps:
            for m in range(nm):
                a0 = C0[ls, m]
                a1 = C1[ls, m]
                e = LE[j, m]
                if with_eg:
                    eg += a0 * LP[j, m] + a1 * LQ[j, m]
                a0 = (a0 + a1 * sub) * e
                C0[ms, m] = a0
                C1[ms, m] = a1 * e
                w += a0
        else:  # no term grows linearly (no ramp in the piece): the cheaper loop
            for m in range(nm):
                a0 = C0[ls, m]
                if with_eg:
                    eg += a0 * LP[j, m]
                a0 *= LE[j, m]
                C0[ms, m] = a0
                w += a0
        EG[ms] = eg
        if kind == SEARCH_W:
            v = _mag(w)
        elif kind == SEARCH_EG:
            v = _mag(eg)
        else:
            b = bc_a + (bc_b - bc_a) * ((left + half) / (1 << depth))
            v = abs(b + phi_a - (eg - eg_a).imag) if kind == SEARCH_TILT_DRIFT else abs(b - w.imag)
        if v > pk:
            pk = v
        pos[sp] = left + half
        val[sp] = v
        slot[sp] = ms
        sp += 1
    return pk


@njit(cache=True, inline="always")
def _refine(nm, coef, n_fine, Ls, start, bc, peaks, env, drift):
    """The peaks of v and S (and of the tilt they are integrated from) over n_fine fine steps
    of the step just taken, from its start: the terms advanced exactly, the platform by the
    trapezoid on the resolved tilt.
    coef : (s0, s1, E, P, Q) the terms at the step's start and the fine step's coefficients
    (slot 2);  start : (phi, v, S, tilt, bc) at the step's start;  bc : b_c at its end;
    peaks : (pk_t, pk_v, pk_s);  env : (g, R, eps). Returns the peaks."""
    s0, s1, E, P, Q = coef
    phi_f, vf, sf, tprev, bc_a = start
    pk_t, pk_v, pk_s = peaks
    gravity, _, eps = env
    df = Ls / n_fine
    for k in range(1, n_fine):
        wf = 0.0j
        for m in range(nm):
            a0 = s0[m]
            a1 = s1[m]
            ef = E[2, m]
            if drift:
                z0 = P[2, m, 0]
                z1 = Q[2, m, 0]
                phi_f -= a0.real * z0.imag + a0.imag * z0.real + a1.real * z1.imag + a1.imag * z1.real
            a0 = (a0 + a1 * df) * ef
            s0[m] = a0
            s1[m] = a1 * ef
            wf += a0
        tf = bc_a + (bc - bc_a) * (k / n_fine) + (phi_f if drift else -wf.imag)
        if abs(tf) > pk_t:
            pk_t = abs(tf)
        dv = (gravity * 0.5 * (tprev + tf) + eps) * df  # trapezoid on a resolved tilt
        sf += (vf + 0.5 * dv) * df
        vf += dv
        tprev = tf
        if abs(vf) > pk_v:
            pk_v = abs(vf)
        if abs(sf) > pk_s:
            pk_s = abs(sf)
    return pk_t, pk_v, pk_s


@njit(cache=True, inline="always")
def _look_inside(nm, kap, step, start, ends, bounds, peaks, env, mode, bufs):
    """The peaks between the ends of the step just taken, where _fine_steps says they could
    lie: |W| (or |eg|) and the tilt by _search, v and S by _refine. step : (Ls, regular,
    (lev_depth, fine, fine_L), looks) its length, whether it is the piece's regular step,
    what is held for that (the depth of the levels, -1: none; the fine steps slot 2's
    coefficients are for, 0: none, and the step they divide) and _fine_steps' answer;  start : (s0, s1, phi) the terms and phi at
    its start;  ends : _fine_steps';  mode : (drift, angle_of_drift);  bufs : (levels,
    scratch, E, P, Q, G, work). Returns the four peaks and what is now held."""
    Ls, regular, (lev_depth, fine, fine_L), (ref_g, ref_t, cv_t, n_fine) = step
    s0, s1, phi_a = start
    (aw_a, aw), (tilt_a, tilt_b), (v_a, _), (S_a, _), (bc_a, bc), eg_a = ends
    drift, angle_of_drift = mode
    levels, scratch, E, P, Q, G, work = bufs
    pk_g, pk_t, pk_v, pk_s = peaks
    cv_g = bounds[4] if angle_of_drift else bounds[1]
    depth = max(_depth(Ls, cv_g, ref_g), _depth(Ls, cv_t, ref_t))
    if depth > 0:
        if not (regular and lev_depth >= depth):  # a regular step's levels serve the whole piece
            _levels(nm, kap, Ls, depth, lev_depth if regular else 0, levels, work)
            lev_depth = depth
        used = lev_depth
        if not regular:
            lev_depth = -1
        at_start = (s0, s1, eg_a, bc_a, bc, phi_a)
        if ref_g > 0:
            pk_g = _search(nm, at_start, (_mag(eg_a) if angle_of_drift else aw_a, aw), levels, used, Ls, (cv_g, ref_g),
                           pk_g, SEARCH_EG if angle_of_drift else SEARCH_W, scratch)
        if ref_t > 0:
            pk_t = _search(nm, at_start, (abs(tilt_a), abs(tilt_b)), levels, used, Ls, (cv_t, ref_t), pk_t,
                           SEARCH_TILT_DRIFT if drift else SEARCH_TILT, scratch)
    if n_fine > 0:
        if not (regular and fine == n_fine and fine_L == Ls):  # kept while a regular step asks the same
            _coefficients(nm, kap, Ls / n_fine, E, P, Q, G, 2, work)
        fine = n_fine if regular else 0
        fine_L = Ls
        pk_t, pk_v, pk_s = _refine(nm, (s0, s1, E, P, Q), n_fine, Ls, (phi_a, v_a, S_a, tilt_a, bc_a), bc,
                                   (pk_t, pk_v, pk_s), env, drift)
    return pk_g, pk_t, pk_v, pk_s, (lev_depth, fine, fine_L)


@njit(cache=True, inline="always")
def _store(out, i, o, wnow, tilt, v, S, acc, clear):
    """Output o of sample i: W, the tilt, v, S and (when kept, o > 0) W's moments over the
    interval that ends there, cleared after with clear."""
    out.hist_w[i, o] = wnow
    out.hist_tilt[i, o] = tilt
    out.hist_v[i, o] = v
    out.hist_s[i, o] = S
    if o > 0 and out.hist_m.shape[1] > 0:
        for n in range(N_LIN_MOMENTS):
            out.hist_m[i, o - 1, n] = acc[n]
            if clear:
                acc[n] = 0.0


@njit(cache=True, inline="always")
def _forcing(i, ra_vib, rw_vib, omega, xw):
    """Sample i's forcing terms: slot 0 the axial unbalance, 1 the lateral (at omega), then the
    vibration lines (alpha over B [1/s^2], Omega [rad/s]), then the hinge compliance's static
    x line products at xw; the piece fills 0, 1 and the products' alpha and beta."""
    nvib = ra_vib.shape[1]
    nx = xw.shape[1]
    ra = np.zeros(nvib + 2 + nx, np.complex128)
    rb = np.zeros(nvib + 2 + nx, np.complex128)
    rw = np.zeros(nvib + 2 + nx)
    for k in range(nvib):
        ra[k + 2] = ra_vib[i, k]
        rw[k + 2] = rw_vib[i, k]
    for k in range(nx):
        rw[nvib + 2 + k] = xw[i, k]
    rw[1] = omega
    return ra, rb, rw


@njit(cache=True)
def _sample(i, st, gy, mis, plat, out):
    """One sample over the mission, piece by piece, step by step: its metrics and histories."""
    tp, lev, ra_vib, rw_vib = mis.tp, mis.lev, mis.ra, mis.rw
    gravity, radius, h, n_sub = plat.gravity, plat.radius, st.h, st.n_sub
    nvib = ra_vib.shape[1]
    n_pieces = tp.shape[1] - 1
    nf = gy.fpole.shape[1]
    nl = gy.cpole.shape[1]
    nr = nvib + 2 + gy.xz.size  # the forcing terms (_forcing)
    nmax = max(2 + 4 * nr + nf, 2 * nr + nl)
    hunting = gy.hnu.size > 0
    if hunting:  # each term 2 Q + 1 (_hunted)
        nmax *= gy.hunt.shape[1]
    n_hist = out.hist_w.shape[1]
    # with the loop closed the gyro's output is the platform's drift, which the platform
    # integrates (as a rate gyro's reading, open loop); a displacement gyro's metric is then
    # the platform angle it gives, the drift's integral eg
    drift = st.rate_mode or st.loop_closed
    angle_of_drift = st.loop_closed and not st.rate_mode
    want_cm = out.hist_m.shape[1] > 0
    ws = math.sqrt(gravity / radius)
    rc, rs, rm = schuler_trig(h, ws)
    nmom = N_INS_MOMENTS + 1 if drift else N_INS_MOMENTS
    ip = np.int64(i) * np.int64(1 if tp.shape[0] > 1 else 0)
    il = np.int64(i) * np.int64(1 if lev.shape[0] > 1 else 0)
    terms = np.zeros((5, nmax), np.complex128)  # kappa, c0, c1 and c0, c1 at the step's start
    kap, c0, c1, s0, s1 = terms[0], terms[1], terms[2], terms[3], terms[4]
    z = np.zeros(nf, np.complex128)
    pz = np.zeros((2, nf), np.complex128)
    yl = np.zeros(nl, np.complex128)
    py = np.zeros((2, nl), np.complex128)
    nt = nl if gy.ca.shape[1] > 0 else 0  # the loop at the piece's temperature (_loop_at)
    lbuf = (np.zeros(nt, np.complex128), np.zeros(nt, np.complex128), np.zeros((2, nt), np.complex128),
            np.zeros((nt, nt), np.complex128), np.zeros(nt, np.complex128), np.zeros(1))
    # step coefficients: slot 0 the regular step of the piece, 1 a partial step, 2 fine steps
    E = np.zeros((3, nmax), np.complex128)
    P = np.zeros((3, nmax, _NMOM), np.complex128)
    Q = np.zeros((3, nmax, _NMOM), np.complex128)
    G = np.ones((3, nmax))
    kmag = np.zeros(nmax)
    fac = np.zeros((2, N_INS_MOMENTS))
    _powers(h, fac[0])
    work = np.zeros(_NMOM + 2, np.complex128)
    mom = np.zeros(_NMOM)
    cm = np.zeros(N_LIN_MOMENTS, np.complex128)
    acc = np.zeros(N_LIN_MOMENTS, np.complex128)
    mw = np.zeros(N_INS_MOMENTS)
    levels, scratch = _search_buffers(nmax)
    ra, rb, rw = _forcing(i, ra_vib, rw_vib, gy.omega[i], gy.xw)
    S = v = phi = bc = tilt = 0.0  # phi: the integral of the rate error (rate-type gyros)
    q = wnow = eg = 0.0j  # eg: the drift's integral since t = 0 (loop closed)
    eps = plat.bias[i]
    env = (gravity, radius, eps)
    pk_g = pk_t = pk_v = pk_s = 0.0
    kgrid = 1
    t = tp[ip, 0]
    for j in range(n_pieces):
        t0 = tp[ip, j]
        t1 = tp[ip, j + 1]
        nm, q = _piece_terms(st, gy, i, j, (t0, t1 - t0), lev, il, (ra, rb, rw, nvib), (q, z, yl, lbuf), (kap, c0, c1),
                             (pz, py))
        if hunting:
            nm = _hunted(nm, t0, gy.hunt[i], gy.hnu[i], kap, c0, c1)
        wnow = 0.0j
        for m in range(nm):
            wnow += c0[m]
            kmag[m] = _mag(kap[m])
        aw = _mag(wnow)
        if j == 0:
            # the platform is aligned to tilt0 before the mission: in steady start with the
            # gyro's steady error present, in rest start before any force acts (no error)
            u0 = -wnow.imag
            bc = plat.tilt0[i] - (u0 if st.steady and not drift else 0.0)
            tilt = bc + (phi if drift else u0)
            pk_g = 0.0 if angle_of_drift else _mag(wnow)
            pk_t = abs(tilt)
            if n_hist > 0:
                _store(out, i, 0, wnow, tilt, 0.0, 0.0, acc, False)
        else:
            # a step in the force starts its transient at once: W (and with it a
            # displacement gyro's tilt) jumps at the piece boundary
            tilt = bc + (phi if drift else -wnow.imag)
            if not angle_of_drift and _mag(wnow) > pk_g:
                pk_g = _mag(wnow)
            if abs(tilt) > pk_t:
                pk_t = abs(tilt)
        have_regular = False
        held = (-1, 0, 0.0)  # what this piece's regular step holds: _search's levels (-1: none), fine steps (0: none)
        while t < t1:
            tg = kgrid * h
            on_grid = tg <= t1 * (1.0 + 1e-15)
            tn = tg if on_grid else t1
            Ls = tn - t
            if Ls > 0.0:
                # one whole grid interval: its length is h up to the rounding of kgrid h, which
                # grows with t / h (a 1e-12 test on Ls took every step of 0.25 ms after 2 s,
                # or of 10 ms after 128 s, for a partial one and paid its exponentials)
                regular = on_grid and t == (kgrid - 1) * h
                if regular:
                    if not have_regular:
                        _coefficients(nm, kap, h, E, P, Q, G, 0, work)
                        have_regular = True
                    slot = 0
                    tc, ts, tm = rc, rs, rm
                else:
                    slot = 1
                    _coefficients(nm, kap, Ls, E, P, Q, G, 1, work)
                    _powers(Ls, fac[1])
                    tc, ts, tm = schuler_trig(Ls, ws)
                for m in range(nm):
                    s0[m] = c0[m]
                    s1[m] = c1[m]
                aw_a, tilt_a, v_a, S_a, bc_a, phi_a, eg_a = aw, tilt, v, S, bc, phi, eg
                wnow, dint = _advance(nm, c0, c1, E, P, Q, slot, Ls, mom, nmom, cm, want_cm)
                eg += dint
                if want_cm:
                    append_moments(acc, cm, Ls)
                if drift:
                    for n in range(N_INS_MOMENTS):
                        mw[n] = gravity * (phi * fac[slot, n] + mom[n + 1]) + eps * fac[slot, n]
                    phi += mom[0]
                else:
                    for n in range(N_INS_MOMENTS):
                        mw[n] = gravity * mom[n] + eps * fac[slot, n]
                S, v, bc = schuler_step(S, v, bc, Ls, ws, radius, mw, tc, ts, tm)
                new_tilt = bc + (phi if drift else -wnow.imag)
                bounds = _excess(nm, kmag, s0, s1, G, slot, Ls, drift)
                aw = _mag(eg) if angle_of_drift else _mag(wnow)
                ends = ((aw_a, aw), (tilt_a, new_tilt), (v_a, v), (S_a, S), (bc_a, bc), eg_a)
                looks = _fine_steps(ends, bounds, (pk_g, pk_t, pk_v, pk_s), Ls, env, drift, angle_of_drift)
                if looks[0] > 0 or looks[1] > 0 or looks[3] > 0:
                    pk_g, pk_t, pk_v, pk_s, held = _look_inside(
                        nm, kap, (Ls, regular, held, looks), (s0, s1, phi_a), ends, bounds,
                        (pk_g, pk_t, pk_v, pk_s), env, (drift, angle_of_drift), (levels, scratch, E, P, Q, G, work))
                tilt = new_tilt
                if aw > pk_g:
                    pk_g = aw
                if abs(tilt) > pk_t:
                    pk_t = abs(tilt)
                if abs(v) > pk_v:
                    pk_v = abs(v)
                if abs(S) > pk_s:
                    pk_s = abs(S)
                if regular:
                    nm = _prune(nm, kap, c0, c1, kmag, E, P, Q, G, 1e-18 * max(aw, pk_g), levels, held[0])
            t = tn
            if on_grid:
                if n_hist > 0 and kgrid % n_sub == 0 and kgrid // n_sub < n_hist:
                    _store(out, i, kgrid // n_sub, wnow, tilt, v, S, acc, True)
                kgrid += 1
    if n_hist > 0 and abs(st.duration - (n_hist - 1) * h * n_sub) > 1e-9 * st.duration:
        _store(out, i, n_hist - 1, wnow, tilt, v, S, acc, False)
    out.metrics[i, 0] = pk_g
    out.metrics[i, 1] = pk_t
    out.metrics[i, 2] = pk_v
    out.metrics[i, 3] = pk_s
    out.metrics[i, 4] = abs(S)


@njit(cache=True, nogil=True)
def _propagate_range(lo, hi, setting, gyro, mission, platform, out):
    """Samples lo .. hi - 1 of propagate, run by threads.over_threads on one part of them per
    call, without the GIL."""
    for i in range(lo, hi):
        _sample(i, setting, gyro, mission, platform, out)


def propagate(setting: Setting, gyro: Gyro, mission: Mission, platform: Platform, out: Outputs) -> None:
    """Run every sample through one mission (the analytic tier takes mission.tp, lev, ra
    and rw); writes out.

    Parameters
    ----------
    setting : Setting
        The model, its mode, the loop, the start and the internal step.
    gyro : Gyro
        The gyro per sample.
    mission : Mission
        The mission's pieces and lines.
    platform : Platform
        The Schuler loop, the initial tilts and biases.
    out : Outputs
        Metrics and histories, written [SI].
    """
    over_threads(_propagate_range, out.metrics.shape[0], setting, gyro, mission, platform, out)
