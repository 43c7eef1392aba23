"""The compiled pass over samples: gyro envelope terms -> exact Schuler steps -> metrics.

One sample at a time (threads over samples), one piece at a time. Inside a piece the gyro's
indicated error is a short sum of exponential-polynomial terms (gyro.analytic), so every
step is exact: the terms advance by multiplication, the Schuler loop takes the moments of
its input in closed form (expoly, ins.schuler). A transient shorter than the output step is
therefore integrated exactly, and peaks between output points are caught by refining a step
wherever a bound on the terms says the running peak could be exceeded (PEAK_RTOL).
Nothing here allocates per step; memory does not grow with mission length.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from oscbudget.expoly import append_moments, step_coefficients
from oscbudget.gyro.analytic import closed_loop_piece, conventional_piece, oscillogyro_piece
from oscbudget.ins.schuler import N_INS_MOMENTS, schuler_step, schuler_trig
from oscbudget.threads import over_threads

#: relative tolerance of every peak metric (the refinement's sampling error bound)
PEAK_RTOL = 1e-3
#: refined sub-steps are at most this many radians of the fastest term's phase
_PHASE_STEP = 0.04
_MAX_FINE = 200_000

MODEL_OSCILLOGYRO = 0
MODEL_CONVENTIONAL = 1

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
def _prune(nm, kap, c0, c1, kmag, E, P, Q, G, floor):
    """Drop the decaying terms (the low-pass's settling, a transient) that have fallen below
    floor: the last term takes the place (and the regular step's coefficients, slot 0) of
    each dropped one. Returns the new number of terms."""
    t = 0
    while t < nm:
        if kap[t].real < 0.0 and c1[t] == 0 and _mag(c0[t]) < floor:
            last = nm - 1
            kap[t] = kap[last]
            c0[t] = c0[last]
            c1[t] = c1[last]
            kmag[t] = kmag[last]
            E[0, t] = E[0, last]
            G[0, t] = G[0, last]
            for n in range(P.shape[2]):
                P[0, t, n] = P[0, last, n]
                Q[0, t, n] = Q[0, last, n]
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


@njit(cache=True, nogil=True)
def _propagate_range(lo, hi, model, rate_mode, loop_closed, steady, tp, lev, ra_vib, rw_vib, nvib, mxB, mzB,
                     lam, omega, b, inv_gain, fpole, fres, cpole, cres, cvc, cvk, gravity, radius, tilt0, bias, h,
                     n_sub, duration, metrics, hist_w, hist_tilt, hist_v, hist_s, hist_m):
    """Iterations lo .. hi - 1 of propagate's loop over samples, run by threads.over_threads on
    one part of them per call, without the GIL."""
    n_pieces = tp.shape[1] - 1
    nf = fpole.shape[1]
    nmax = max(2 + 4 * (nvib + 2) + nf, 2 * (nvib + 2) + cpole.shape[1])
    n_hist = hist_w.shape[1]
    # with the loop closed the gyro's output is the platform's drift, which the platform
    # integrates (as a rate gyro's reading, open loop); a displacement gyro's metric is then
    # the platform angle it gives, the drift's integral eg
    drift = rate_mode or loop_closed
    angle_of_drift = loop_closed and not rate_mode
    nl = cpole.shape[1]
    want_cm = hist_m.shape[1] > 0
    ws = math.sqrt(gravity / radius)
    rc, rs, rm = schuler_trig(h, ws)
    nmom = N_INS_MOMENTS + 1 if drift else N_INS_MOMENTS
    sp = np.int64(1 if tp.shape[0] > 1 else 0)
    sl = np.int64(1 if lev.shape[0] > 1 else 0)
    for i in range(lo, hi):
        ip = np.int64(i) * sp
        il = np.int64(i) * sl
        kap = np.zeros(nmax, np.complex128)
        z = np.zeros(nf, np.complex128)
        pz0 = np.zeros(nf, np.complex128)
        pzl = np.zeros(nf, np.complex128)
        yl = np.zeros(nl, np.complex128)
        py0 = np.zeros(nl, np.complex128)
        pyl = np.zeros(nl, np.complex128)
        c0 = np.zeros(nmax, np.complex128)
        c1 = np.zeros(nmax, np.complex128)
        # step coefficients: slot 0 the regular step of the piece, 1 a partial step, 2 fine steps
        E = np.zeros((3, nmax), np.complex128)
        P = np.zeros((3, nmax, _NMOM), np.complex128)
        Q = np.zeros((3, nmax, _NMOM), np.complex128)
        G = np.ones((3, nmax))
        kmag = np.zeros(nmax)
        fac = np.zeros((2, N_INS_MOMENTS))
        _powers(h, fac[0])
        work = np.zeros(_NMOM + 2, np.complex128)
        s0 = np.zeros(nmax, np.complex128)
        s1 = np.zeros(nmax, np.complex128)
        mom = np.zeros(_NMOM)
        cm = np.zeros(N_LIN_MOMENTS, np.complex128)
        acc = np.zeros(N_LIN_MOMENTS, np.complex128)
        mw = np.zeros(N_INS_MOMENTS)
        ra = np.zeros(nvib + 2, np.complex128)
        rb = np.zeros(nvib + 2, np.complex128)
        rw = np.zeros(nvib + 2)
        for k in range(nvib):
            ra[k + 2] = ra_vib[i, k]
            rw[k + 2] = rw_vib[i, k]
        rw[1] = omega[i]
        S = 0.0
        v = 0.0
        phi = 0.0  # integral of the rate error (rate-type gyros)
        q = 0.0j
        bc = 0.0
        bc_a = 0.0
        phi_a = 0.0
        tilt = 0.0
        wnow = 0.0j
        eg = 0.0j  # the drift's integral since t = 0 (loop closed)
        eps = bias[i]
        pk_g = 0.0
        pk_t = 0.0
        pk_v = 0.0
        pk_s = 0.0
        kgrid = 1
        t = tp[ip, 0]
        for j in range(n_pieces):
            t0 = tp[ip, j]
            t1 = tp[ip, j + 1]
            L = t1 - t0
            az0 = lev[il, j, 0]
            az1 = lev[il, j, 1]
            ax0 = lev[il, j, 2]
            ax1 = lev[il, j, 3]
            ay0 = lev[il, j, 4]
            ay1 = lev[il, j, 5]
            if model == MODEL_OSCILLOGYRO:
                ra[0] = mxB[i] * az0
                rb[0] = mxB[i] * az1
                ra[1] = -mzB[i] * (ax0 - 1j * ay0)
                rb[1] = -mzB[i] * (ax1 - 1j * ay1)
                if loop_closed:
                    nm = closed_loop_piece(t0, L, omega[i], cpole[i], cres[i], fpole[i], fres[i], ra, rb, rw,
                                           nvib + 2, yl, steady and j == 0, kap, c0, c1, py0, pyl)
                else:
                    nm, q = oscillogyro_piece(t0, L, lam[i], omega[i], b[i], inv_gain[i], ra, rb, rw, nvib + 2,
                                              fpole[i], fres[i], q, z, steady and j == 0, kap, c0, c1, pz0, pzl)
            else:
                w0 = mzB[i] * (ax0 - 1j * ay0)  # gyro.analytic.conventional_drift
                w1 = mzB[i] * (ax1 - 1j * ay1)
                nm = conventional_piece(t0, w0, w1, cvc[i], cvk[i], cvc.shape[1], kap, c0, c1)
            wnow = 0.0j
            for m in range(nm):
                wnow += c0[m]
                kmag[m] = _mag(kap[m])
            aw = _mag(wnow)
            if j == 0:
                # the platform is aligned to tilt0 before the mission: in steady start with the
                # gyro's steady error present, in rest start before any force acts (no error)
                u0 = -wnow.imag
                bc = tilt0[i] - (u0 if steady and not drift else 0.0)
                tilt = bc + (phi if drift else u0)
                pk_g = 0.0 if angle_of_drift else _mag(wnow)
                pk_t = abs(tilt)
                if n_hist > 0:
                    hist_w[i, 0] = wnow
                    hist_tilt[i, 0] = tilt
                    hist_v[i, 0] = 0.0
                    hist_s[i, 0] = 0.0
            else:
                # a step in the force starts its transient at once: W (and with it a
                # displacement gyro's tilt) jumps at the piece boundary
                tilt = bc + (phi if drift else -wnow.imag)
                if not angle_of_drift and _mag(wnow) > pk_g:
                    pk_g = _mag(wnow)
                if abs(tilt) > pk_t:
                    pk_t = abs(tilt)
            have_regular = False
            while t < t1:
                tg = kgrid * h
                on_grid = tg <= t1 * (1.0 + 1e-15)
                tn = tg if on_grid else t1
                Ls = tn - t
                if Ls > 0.0:
                    regular = abs(Ls - h) <= 1e-12 * h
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
                    aw_a = aw
                    tilt_a = tilt
                    v_a = v
                    S_a = S
                    bc_a = bc
                    phi_a = phi
                    eg_a = eg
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
                    # the peaks inside the step: the exact values lie within `excess` of the
                    # chord between the step's ends; look closer only where that could beat
                    # the running peak by more than PEAK_RTOL
                    ex_g, cv_g, ub_g, ex_u, cv_u, du = _excess(nm, kmag, s0, s1, G, slot, Ls, drift)
                    if angle_of_drift:  # the metric is |eg|, which rises above its chord by ex_u at most
                        aw_a = _mag(eg_a)
                        ex_g = ex_u
                        cv_g = cv_u
                        ub_g = 1e300
                    # |b_c''| = |g (b_c + phi_e) + eps| / R
                    cv_bc = (gravity * (max(abs(tilt_a), abs(new_tilt)) + ex_u) + abs(eps)) / radius
                    ex_t = ex_u + 0.125 * Ls * Ls * cv_bc
                    aw = _mag(eg) if angle_of_drift else _mag(wnow)
                    top_g = max(aw_a, aw)
                    top_t = max(abs(tilt_a), abs(new_tilt))
                    ref_g = max(pk_g, top_g, ex_g)
                    ref_t = max(pk_t, top_t, ex_t)
                    need_g = min(top_g + ex_g, ub_g) > max(pk_g, top_g) * (1.0 + PEAK_RTOL)
                    if not drift:  # tilt = b_c + u with |u| <= ub_g
                        ex_t = min(ex_t, abs(bc_a) + abs(bc - bc_a) + ub_g - top_t)
                    need_t = top_t + ex_t > max(pk_t, top_t) * (1.0 + PEAK_RTOL)
                    # v' = g tilt + eps: v can rise above its chord by L^2/8 g max|tilt'|
                    top_v = max(abs(v_a), abs(v))
                    ex_v = 0.125 * Ls * Ls * gravity * (du + top_v / radius)
                    need_v = top_v + ex_v > max(pk_v, top_v) * (1.0 + PEAK_RTOL)
                    # S'' = g tilt + eps
                    top_s = max(abs(S_a), abs(S))
                    need_s = top_s + 0.125 * Ls * Ls * (gravity * (top_t + ex_t) + abs(eps)) > (
                        max(pk_s, top_s) * (1.0 + PEAK_RTOL))
                    if need_g or need_t or need_v or need_s:
                        lf = Ls
                        if need_g and cv_g > 0:
                            lf = min(lf, math.sqrt(8.0 * PEAK_RTOL * ref_g / cv_g))
                        if (need_t or need_v or need_s) and cv_u + cv_bc > 0:
                            lf = min(lf, math.sqrt(8.0 * PEAK_RTOL * ref_t / (cv_u + cv_bc)))
                        n_fine = int(math.ceil(Ls / max(lf, Ls / _MAX_FINE)))
                        df = Ls / n_fine
                        _coefficients(nm, kap, df, E, P, Q, G, 2, work)
                        phi_f = phi_a
                        eg_f = eg_a
                        vf = v_a
                        sf = S_a
                        tprev = tilt_a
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
                                    eg_f += a0 * z0 + a1 * z1
                                a0 = (a0 + a1 * df) * ef
                                s0[m] = a0
                                s1[m] = a1 * ef
                                wf += a0
                            ag = _mag(eg_f) if angle_of_drift else _mag(wf)
                            if ag > pk_g:
                                pk_g = ag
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
                        nm = _prune(nm, kap, c0, c1, kmag, E, P, Q, G, 1e-18 * max(aw, pk_g))
                t = tn
                if on_grid:
                    if n_hist > 0 and kgrid % n_sub == 0:
                        o = kgrid // n_sub
                        if o < n_hist:
                            hist_w[i, o] = wnow
                            hist_tilt[i, o] = tilt
                            hist_v[i, o] = v
                            hist_s[i, o] = S
                            if want_cm:
                                for n in range(N_LIN_MOMENTS):
                                    hist_m[i, o - 1, n] = acc[n]
                                    acc[n] = 0.0
                    kgrid += 1
        if n_hist > 0 and abs(duration - (n_hist - 1) * h * n_sub) > 1e-9 * duration:
            hist_w[i, n_hist - 1] = wnow
            hist_tilt[i, n_hist - 1] = tilt
            hist_v[i, n_hist - 1] = v
            hist_s[i, n_hist - 1] = S
            if want_cm:
                for n in range(N_LIN_MOMENTS):
                    hist_m[i, n_hist - 2, n] = acc[n]
        metrics[i, 0] = pk_g
        metrics[i, 1] = pk_t
        metrics[i, 2] = pk_v
        metrics[i, 3] = pk_s
        metrics[i, 4] = abs(S)


def propagate(model, rate_mode, loop_closed, steady, tp, lev, ra_vib, rw_vib, nvib,
              mxB, mzB, lam, omega, b, inv_gain, fpole, fres, cpole, cres, cvc, cvk,
              gravity, radius, tilt0, bias, h, n_sub, duration,
              metrics, hist_w, hist_tilt, hist_v, hist_s, hist_m):
    """Run every sample through one mission.

    tp : (ns or 1, n_pieces + 1) piece boundaries [s];  lev : (ns or 1, n_pieces, 6) specific
    force at each piece start and its slope: a_z, a_z', a_x, a_x', a_y, a_y' [m/s^2, m/s^3];
    ra_vib, rw_vib : (ns, nvib) vibration forcing terms (alpha over B [1/s^2], Omega [rad/s]);
    mxB, mzB, lam, omega, b, inv_gain : (ns,) gyro constants (for the conventional model
    mxB, mzB hold m x_c / H, m z_c / H and cvc, cvk its vibration drift terms);
    fpole, fres : (ns, n_f) the demodulator low-pass's poles and residues (gyro.demod);
    loop_closed : the platform servoed to null the pick-off (gyro.loop), cpole, cres (ns, N)
    the closed loop's poles and residues (N = 0 open loop); W is then the platform's drift
    [rad/s], integrated by the platform, and a displacement gyro's metric is its integral;
    tilt0, bias : (ns,) initial tilt [rad] and accelerometer bias [m/s^2];
    h : internal step [s], n_sub internal steps per output step; duration [s].
    Writes metrics (ns, 5) in metrics.ENGINE_COLUMNS order and, when their second axis is not
    empty, the histories at the output times (indicated error W, tilt, v, S); when hist_m
    (ns, n_out - 1, N_LIN_MOMENTS) is not empty, the moments of W over each output interval
    about its end (the input of the INS layer, ins.linear).
    """
    over_threads(_propagate_range, metrics.shape[0], model, rate_mode, loop_closed, steady, tp, lev, ra_vib,
                 rw_vib, nvib, mxB, mzB, lam, omega, b, inv_gain, fpole, fres, cpole, cres, cvc, cvk, gravity,
                 radius, tilt0, bias, h, n_sub, duration, metrics, hist_w, hist_tilt, hist_v,
                 hist_s, hist_m)
