"""The ODE tier's compiled kernel: eq. (2), the demodulator and the Schuler loop.

State per sample: theta, theta' (the hinge), the demodulator low-pass's modes and the
platform's S, v, b_c (and phi, the integral of a rate gyro's indicated rate).

**The hinge.** Eq. (2) is written theta'' = -p^2 theta - 2 zeta p theta' + g(t, theta, theta'),
where g holds everything else: the unbalance forcing, the turn terms and every nonlinear and
parametric term (gyro.ode.hinge_acceleration less the linear part). It is integrated by the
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

**The platform.** Over one step the Schuler loop moves by parts in 1e-7, so it takes the
analytic tier's exact step (ins.schuler) with the moments of its input from the cubic Hermite
interpolant of W (W and W' are known exactly at both ends of every step). The same
interpolant finds the peak of |W| and of the tilt between step ends.

**Steps and lanes.** The mission is cut at every piece boundary (a segment, a ramp's end, a
CSV row) and every output time; each interval takes a whole number of equal steps no longer
than the sample's target step, so events land on step boundaries. Samples run in blocks of
LANES with the sample index innermost in every loop, which the compiler vectorises; threads
take blocks. Samples whose intervals differ (dispersed event times) keep their own step
lengths inside the block. Only the output-step histories are stored: memory does not grow
with the mission.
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
from oscbudget.expoly import append_moments
from oscbudget.gyro.ode import SMALL_ANGLE, hinge_acceleration, small_angle_trig
from oscbudget.ins.schuler import N_INS_MOMENTS, schuler_step, schuler_trig
from oscbudget.threads import over_threads

#: samples integrated in lockstep (a multiple of the SIMD width)
LANES = 64
#: the tableau: 12 stages, order 8
RK_A = np.ascontiguousarray(DOP853.A, dtype=np.float64)
RK_B = np.ascontiguousarray(DOP853.B, dtype=np.float64)
RK_C = np.ascontiguousarray(DOP853.C, dtype=np.float64)
N_STAGES = RK_B.size
#: the stages with a nonzero weight in the update
_BNZ = np.flatnonzero(RK_B).astype(np.int64)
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
#: longest step, in radians of the fastest of p, omega and the vibration frequencies
STEP_PHASE = 1.3


def step_for(p: np.ndarray, omega: np.ndarray, nu: np.ndarray, duration: float) -> np.ndarray:
    """The step per sample: STEP_PHASE radians of the fastest of p, omega and the
    vibration frequencies. Its accuracy is measured in tests/test_ode.py.

    Parameters
    ----------
    p : numpy.ndarray
        The natural frequency (n,) [rad/s].
    omega : numpy.ndarray
        The spin rate (n,) [rad/s].
    nu : numpy.ndarray
        The vibration frequencies (n, nv) [rad/s].
    duration : float
        The mission's length [s].

    Returns
    -------
    numpy.ndarray
        (n,) [s].
    """
    fastest = np.maximum(p, omega)
    if nu.size:
        fastest = np.maximum(fastest, nu.max(axis=1))
    return np.ascontiguousarray(STEP_PHASE / fastest)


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
def _reading(nf, zr, zi, pre, pim, qre, qim, th, cw, sw, gre, gim, ln):
    """The reading W = e^{-i psi} sum zeta_k / G and its rate W' = e^{-i psi} sum (s_k zeta_k
    + 2 r_k theta) / G of lane ln, as (Re W, Im W, Re W', Im W')."""
    sr_ = 0.0
    si_ = 0.0
    dr_ = 0.0
    di_ = 0.0
    for j in range(nf):
        sr_ += zr[j, ln]
        si_ += zi[j, ln]
        dr_ += pre[j, ln] * zr[j, ln] - pim[j, ln] * zi[j, ln] + 2.0 * qre[j, ln] * th[ln]
        di_ += pre[j, ln] * zi[j, ln] + pim[j, ln] * zr[j, ln] + 2.0 * qim[j, ln] * th[ln]
    ar = sr_ * cw[ln] + si_ * sw[ln]
    ai = si_ * cw[ln] - sr_ * sw[ln]
    br = dr_ * cw[ln] + di_ * sw[ln]
    bi = di_ * cw[ln] - dr_ * sw[ln]
    return (ar * gre[ln] - ai * gim[ln], ar * gim[ln] + ai * gre[ln],
            br * gre[ln] - bi * gim[ln], br * gim[ln] + bi * gre[ln])


@njit(cache=True, inline="always")
def _hermite(f0, d0, f1, d1, h, x):
    """The cubic Hermite interpolant at x in [0, 1] of a step of length h."""
    x2 = x * x
    x3 = x2 * x
    return ((2 * x3 - 3 * x2 + 1) * f0 + (x3 - 2 * x2 + x) * h * d0 + (3 * x2 - 2 * x3) * f1
            + (x3 - x2) * h * d1)


@njit(cache=True, nogil=True, fastmath={"contract"})
def _integrate_range(lo, hi, lanes, rate_mode, loop_closed, turning, tp, lev, rates, vaxis, vamp, vnu, vph, B,
                     CmA, k, cdamp, mxc, mzc, omega, p, zeta, inv_gain, fpole, fres, y0, gravity,
                     radius, bias, h_target, t_out, metrics, hist_w, hist_tilt, hist_v, hist_s,
                     hist_m):
    """Iterations lo .. hi - 1 of integrate's loop over blocks of `lanes` samples, run by threads.over_threads on
    one part of them per call, without the GIL."""
    ns = metrics.shape[0]
    nf = fpole.shape[1]
    nv = vaxis.size
    nb = _BNZ.size
    n_pieces = tp.shape[1] - 1
    n_out = t_out.size
    n_hist = hist_w.shape[1]
    nhm = N_INS_MOMENTS + 1  # Hermite moments kept: the INS layer takes N_LIN_MOMENTS
    want_cm = hist_m.shape[1] > 0
    ws = math.sqrt(gravity / radius)
    sp = np.int64(1 if tp.shape[0] > 1 else 0)
    sl = np.int64(1 if lev.shape[0] > 1 else 0)
    sr = np.int64(1 if rates.shape[0] > 1 else 0)
    # loop closed: the case turns at the servo's W = kappa e^{-i psi} sum zeta_k (inv_gain holds
    # kappa, so the output W is that drift); the platform integrates it, and a displacement
    # gyro's metric is its integral (the platform angle)
    drift = rate_mode or loop_closed
    angle_of_drift = loop_closed and not rate_mode
    ncl = nf if loop_closed else 0
    for blk in range(lo, hi):
        l0 = np.int64(blk) * lanes
        nl = min(lanes, ns - l0)
        # the hinge state and its stages
        th = np.zeros(lanes)
        dth = np.zeros(lanes)
        Xs = np.zeros((N_STAGES, lanes))
        Vs = np.zeros((N_STAGES, lanes))
        G = np.zeros((N_STAGES, lanes))
        # the low-pass modes (case frame)
        zr = np.zeros((nf, lanes))
        zi = np.zeros((nf, lanes))
        # the platform
        S = np.zeros(lanes)
        v = np.zeros(lanes)
        bc = np.zeros(lanes)
        phi = np.zeros(lanes)
        # per lane and interval: propagators of the linear parts for the step's stages
        Ec = np.zeros((N_STAGES, 4, lanes))
        Ac = np.zeros((N_STAGES, N_STAGES, 2, lanes))
        Eb = np.zeros((N_STAGES, 2, lanes))
        Eh = np.zeros((4, lanes))
        ezr = np.zeros((nf, lanes))
        ezi = np.zeros((nf, lanes))
        gzr = np.zeros((nf, nb, lanes))
        gzi = np.zeros((nf, nb, lanes))
        # loop closed: the modes at every stage (Lawson: e^{mu c h} zeta and the stages' theta)
        szr = np.zeros((N_STAGES, ncl, lanes))
        szi = np.zeros((N_STAGES, ncl, lanes))
        ezsr = np.zeros((N_STAGES, ncl, lanes))
        ezsi = np.zeros((N_STAGES, ncl, lanes))
        gar = np.zeros((N_STAGES, N_STAGES, ncl, lanes))
        gai = np.zeros((N_STAGES, N_STAGES, ncl, lanes))
        eg_r = np.zeros(lanes)
        eg_i = np.zeros(lanes)
        hm = np.zeros((nhm, 4, lanes))
        fac = np.zeros((nhm, lanes))
        macc = np.zeros((lanes, N_LIN_MOMENTS), np.complex128)
        cm = np.zeros(N_LIN_MOMENTS, np.complex128)
        trc = np.zeros(lanes)
        trs = np.zeros(lanes)
        trm = np.zeros(lanes)
        t = np.zeros(lanes)
        h = np.zeros(lanes)
        h_set = np.zeros(lanes)  # the step the propagators were made for
        left = np.zeros(lanes, np.int64)
        ip = np.zeros(lanes, np.int64)
        io = np.ones(lanes, np.int64)
        tend = np.zeros(lanes)
        # spin phasor at t and its rotation over each stage offset and over a step
        cw = np.zeros(lanes)
        sw = np.zeros(lanes)
        rc = np.zeros((N_STAGES, lanes))
        rs = np.zeros((N_STAGES, lanes))
        ec = np.ones(lanes)
        es = np.zeros(lanes)
        vc = np.zeros((nv, lanes))
        vs = np.zeros((nv, lanes))
        vrc = np.zeros((N_STAGES, nv, lanes))
        vrs = np.zeros((N_STAGES, nv, lanes))
        vec = np.ones((nv, lanes))
        ves = np.zeros((nv, lanes))
        amp = np.zeros((nv, lanes))
        # the piece: force and rate at its start, slopes, start time
        f0 = np.zeros((5, lanes))
        f1 = np.zeros((5, lanes))
        tps = np.zeros(lanes)
        # constants
        cB = np.ones(lanes)
        iB = np.ones(lanes)
        cA = np.zeros(lanes)
        ck = np.zeros(lanes)
        cc = np.zeros(lanes)
        cx = np.zeros(lanes)
        cz = np.zeros(lanes)
        cwr = np.zeros(lanes)
        p2 = np.ones(lanes)
        tzp = np.zeros(lanes)
        gre = np.zeros(lanes)
        gim = np.zeros(lanes)
        eps = np.zeros(lanes)
        pre = np.zeros((nf, lanes))
        pim = np.zeros((nf, lanes))
        qre = np.zeros((nf, lanes))
        qim = np.zeros((nf, lanes))
        fx = np.zeros(lanes)
        fy = np.zeros(lanes)
        fz = np.zeros(lanes)
        Sn = np.zeros(lanes)
        Cs = np.ones(lanes)
        # W and W' (re, im) at the step's start; the peaks
        w0r = np.zeros(lanes)
        w0i = np.zeros(lanes)
        d0r = np.zeros(lanes)
        d0i = np.zeros(lanes)
        pk = np.zeros((4, lanes))
        # the true turn angle since t = 0 (re, im of Phi_X - i Phi_Y), for the indicated error
        tar = np.zeros(lanes)
        tai = np.zeros(lanes)
        active = np.zeros(lanes, np.bool_)
        need_setup = np.zeros(lanes, np.bool_)
        mw = np.zeros(N_INS_MOMENTS)
        for ln in range(nl):
            i = l0 + ln
            th[ln] = y0[i, 0]
            dth[ln] = y0[i, 1]
            S[ln] = y0[i, 2]
            v[ln] = y0[i, 3]
            bc[ln] = y0[i, 4]
            phi[ln] = y0[i, 5]
            for j in range(nf):
                zr[j, ln] = y0[i, 6 + 2 * j]
                zi[j, ln] = y0[i, 7 + 2 * j]
            cB[ln] = B[i]
            iB[ln] = 1.0 / B[i]
            cA[ln] = CmA[i]
            ck[ln] = k[i]
            cc[ln] = cdamp[i]
            cx[ln] = mxc[i]
            cz[ln] = mzc[i]
            cwr[ln] = omega[i]
            p2[ln] = p[i] * p[i]
            tzp[ln] = 2.0 * zeta[i] * p[i]
            gre[ln] = inv_gain[i].real
            gim[ln] = inv_gain[i].imag
            eps[ln] = bias[i]
            for j in range(nf):
                pre[j, ln] = fpole[i, j].real
                pim[j, ln] = fpole[i, j].imag
                qre[j, ln] = fres[i, j].real
                qim[j, ln] = fres[i, j].imag
            for m in range(nv):
                amp[m, ln] = vamp[i, m]
            active[ln] = True
            need_setup[ln] = True
            t[ln] = t_out[0]
            cw[ln] = math.cos(cwr[ln] * t[ln])
            sw[ln] = math.sin(cwr[ln] * t[ln])
        # W, W' at the start and the initial outputs
        for ln in range(nl):
            i = l0 + ln
            w0r[ln], w0i[ln], d0r[ln], d0i[ln] = _reading(nf, zr, zi, pre, pim, qre, qim, th, cw, sw, gre, gim, ln)
            # the indicated error: less the true rate (rate gyros) or angle (displacement)
            ir = i * sr
            if rate_mode:
                w0r[ln] -= rates[ir, 0, 0]
                w0i[ln] += rates[ir, 0, 2]
                d0r[ln] -= rates[ir, 0, 1]
                d0i[ln] += rates[ir, 0, 3]
            else:
                d0r[ln] -= rates[ir, 0, 0]
                d0i[ln] += rates[ir, 0, 2]
            tilt = bc[ln] + (phi[ln] if drift else -w0i[ln])
            pk[0, ln] = 0.0 if angle_of_drift else math.sqrt(w0r[ln] ** 2 + w0i[ln] ** 2)
            pk[1, ln] = abs(tilt)
            if n_hist > 0:
                hist_w[i, 0] = complex(w0r[ln], w0i[ln])
                hist_tilt[i, 0] = tilt
                hist_v[i, 0] = v[ln]
                hist_s[i, 0] = S[ln]
        n_active = nl
        while n_active > 0:
            # lanes at the start of an interval: the piece's inputs, the step, the propagators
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
                f0[0, ln] = lev[il, j, 2]
                f1[0, ln] = lev[il, j, 3]
                f0[1, ln] = lev[il, j, 4]
                f1[1, ln] = lev[il, j, 5]
                f0[2, ln] = lev[il, j, 0]
                f1[2, ln] = lev[il, j, 1]
                f0[3, ln] = rates[ir, j, 0]
                f1[3, ln] = rates[ir, j, 1]
                f0[4, ln] = rates[ir, j, 2]
                f1[4, ln] = rates[ir, j, 3]
                wl = cwr[ln]
                cw[ln] = math.cos(wl * tl)
                sw[ln] = math.sin(wl * tl)
                for m in range(nv):
                    ph = vnu[i, m] * tl + vph[i, m]
                    vc[m, ln] = math.cos(ph)
                    vs[m, ln] = math.sin(ph)
                if abs(hl - h_set[ln]) <= 1e-12 * hl:
                    h[ln] = h_set[ln]  # the same step as before: its propagators stand
                    continue
                h_set[ln] = hl
                ec[ln] = math.cos(wl * hl)
                es[ln] = math.sin(wl * hl)
                for st in range(N_STAGES):
                    rc[st, ln] = math.cos(wl * RK_C[st] * hl)
                    rs[st, ln] = math.sin(wl * RK_C[st] * hl)
                for m in range(nv):
                    nu = vnu[i, m]
                    vec[m, ln] = math.cos(nu * hl)
                    ves[m, ln] = math.sin(nu * hl)
                    for st in range(N_STAGES):
                        vrc[st, m, ln] = math.cos(nu * RK_C[st] * hl)
                        vrs[st, m, ln] = math.sin(nu * RK_C[st] * hl)
                # the hinge's linear propagators
                al = 0.5 * tzp[ln]
                be = math.sqrt(p2[ln] - al * al)
                for st in range(N_STAGES):
                    Ec[st, 0, ln], Ec[st, 1, ln], Ec[st, 2, ln], Ec[st, 3, ln] = _propagator(
                        al, be, p2[ln], RK_C[st] * hl)
                    for q in range(st):
                        a = RK_A[st, q]
                        if a != 0.0:
                            _, c0_, _, c1_ = _propagator(al, be, p2[ln], (RK_C[st] - RK_C[q]) * hl)
                            Ac[st, q, 0, ln] = hl * a * c0_
                            Ac[st, q, 1, ln] = hl * a * c1_
                    _, c0_, _, c1_ = _propagator(al, be, p2[ln], (1.0 - RK_C[st]) * hl)
                    Eb[st, 0, ln] = hl * RK_B[st] * c0_
                    Eb[st, 1, ln] = hl * RK_B[st] * c1_
                Eh[0, ln], Eh[1, ln], Eh[2, ln], Eh[3, ln] = _propagator(al, be, p2[ln], hl)
                # the low-pass modes: mu = s + i omega
                for jf in range(nf):
                    mr = pre[jf, ln]
                    mi = pim[jf, ln] + wl
                    ex = math.exp(mr * hl)
                    ezr[jf, ln] = ex * math.cos(mi * hl)
                    ezi[jf, ln] = ex * math.sin(mi * hl)
                    for st in range(N_STAGES if loop_closed else 0):
                        d = RK_C[st] * hl
                        ex = math.exp(mr * d)
                        ezsr[st, jf, ln] = ex * math.cos(mi * d)
                        ezsi[st, jf, ln] = ex * math.sin(mi * d)
                        for q in range(st):
                            a = RK_A[st, q]
                            d = (RK_C[st] - RK_C[q]) * hl
                            ex = 2.0 * hl * a * math.exp(mr * d)
                            er = ex * math.cos(mi * d)
                            ei = ex * math.sin(mi * d)
                            gar[st, q, jf, ln] = qre[jf, ln] * er - qim[jf, ln] * ei
                            gai[st, q, jf, ln] = qre[jf, ln] * ei + qim[jf, ln] * er
                    for kb in range(nb):
                        st = _BNZ[kb]
                        d = (1.0 - RK_C[st]) * hl
                        ex = 2.0 * hl * RK_B[st] * math.exp(mr * d)
                        er = ex * math.cos(mi * d)
                        ei = ex * math.sin(mi * d)
                        gzr[jf, kb, ln] = qre[jf, ln] * er - qim[jf, ln] * ei
                        gzi[jf, kb, ln] = qre[jf, ln] * ei + qim[jf, ln] * er
                # the platform's step
                trc[ln], trs[ln], trm[ln] = schuler_trig(hl, ws)
                f = hl
                for nn in range(nhm):
                    fac[nn, ln] = f
                    f *= hl / (nn + 2)
                    sc = hl ** (nn + 1)
                    hm[nn, 0, ln] = sc * HERMITE_MOMENTS[nn, 0]
                    hm[nn, 1, ln] = sc * hl * HERMITE_MOMENTS[nn, 1]
                    hm[nn, 2, ln] = sc * HERMITE_MOMENTS[nn, 2]
                    hm[nn, 3, ln] = sc * hl * HERMITE_MOMENTS[nn, 3]
            # the series for sin and cos holds while the oscillation's amplitude
            # sqrt(theta^2 + theta'^2 / p^2) stays within half of SMALL_ANGLE (a factor 2 for
            # what the forcing adds within a step); each lane's choice is its own and the
            # series comes from one loop for all lanes, so no sample's numbers depend on
            # which samples share its block
            big = False
            for ln in range(lanes):
                if th[ln] * th[ln] + dth[ln] * dth[ln] / p2[ln] > 0.25 * SMALL_ANGLE * SMALL_ANGLE:
                    big = True
            # one step of every lane (inactive lanes have h = 0 and stay put)
            for st in range(N_STAGES):
                for ln in range(lanes):
                    x = Ec[st, 0, ln] * th[ln] + Ec[st, 1, ln] * dth[ln]
                    y = Ec[st, 2, ln] * th[ln] + Ec[st, 3, ln] * dth[ln]
                    Xs[st, ln] = x
                    Vs[st, ln] = y
                for q in range(st):
                    if RK_A[st, q] != 0.0:
                        for ln in range(lanes):
                            Xs[st, ln] += Ac[st, q, 0, ln] * G[q, ln]
                            Vs[st, ln] += Ac[st, q, 1, ln] * G[q, ln]
                cst = RK_C[st]
                for ln in range(lanes):
                    ds = t[ln] + cst * h[ln] - tps[ln]
                    fx[ln] = f0[0, ln] + f1[0, ln] * ds
                    fy[ln] = f0[1, ln] + f1[1, ln] * ds
                    fz[ln] = f0[2, ln] + f1[2, ln] * ds
                for m in range(nv):
                    ax = vaxis[m]
                    for ln in range(lanes):
                        val = amp[m, ln] * (vs[m, ln] * vrc[st, m, ln] + vc[m, ln] * vrs[st, m, ln])
                        if ax == 0:
                            fx[ln] += val
                        elif ax == 1:
                            fy[ln] += val
                        else:
                            fz[ln] += val
                for ln in range(lanes):
                    s_th, c_th = small_angle_trig(Xs[st, ln])
                    Sn[ln] = s_th
                    Cs[ln] = c_th
                if big:  # the library for the lanes that need it (the loop above is the same for all)
                    for ln in range(lanes):
                        if th[ln] * th[ln] + dth[ln] * dth[ln] / p2[ln] > 0.25 * SMALL_ANGLE * SMALL_ANGLE:
                            Sn[ln] = math.sin(Xs[st, ln])
                            Cs[ln] = math.cos(Xs[st, ln])
                for jf in range(ncl):
                    for ln in range(lanes):
                        a = zr[jf, ln]
                        b = zi[jf, ln]
                        szr[st, jf, ln] = ezsr[st, jf, ln] * a - ezsi[st, jf, ln] * b
                        szi[st, jf, ln] = ezsr[st, jf, ln] * b + ezsi[st, jf, ln] * a
                    for q in range(st):
                        if RK_A[st, q] != 0.0:
                            for ln in range(lanes):
                                szr[st, jf, ln] += gar[st, q, jf, ln] * Xs[q, ln]
                                szi[st, jf, ln] += gai[st, q, jf, ln] * Xs[q, ln]
                for ln in range(lanes):
                    x = Xs[st, ln]
                    y = Vs[st, ln]
                    cps = cw[ln] * rc[st, ln] - sw[ln] * rs[st, ln]
                    sps = sw[ln] * rc[st, ln] + cw[ln] * rs[st, ln]
                    ds = t[ln] + cst * h[ln] - tps[ln]
                    ox = f0[3, ln] + f1[3, ln] * ds
                    oy = f0[4, ln] + f1[4, ln] * ds
                    dox = f1[3, ln]
                    doy = f1[4, ln]
                    if loop_closed:  # the servo's rate W = kappa e^{-i psi} sum zeta and its W'
                        sr_ = 0.0
                        si_ = 0.0
                        dr_ = 0.0
                        di_ = 0.0
                        for jf in range(ncl):
                            a = szr[st, jf, ln]
                            b = szi[st, jf, ln]
                            sr_ += a
                            si_ += b
                            dr_ += pre[jf, ln] * a - pim[jf, ln] * b + 2.0 * qre[jf, ln] * x
                            di_ += pre[jf, ln] * b + pim[jf, ln] * a + 2.0 * qim[jf, ln] * x
                        ar = sr_ * cps + si_ * sps
                        ai = si_ * cps - sr_ * sps
                        br = dr_ * cps + di_ * sps
                        bi = di_ * cps - dr_ * sps
                        ox += ar * gre[ln] - ai * gim[ln]
                        oy -= ar * gim[ln] + ai * gre[ln]
                        dox += br * gre[ln] - bi * gim[ln]
                        doy -= br * gim[ln] + bi * gre[ln]
                    acc = hinge_acceleration(x, y, Sn[ln], Cs[ln], cps, sps, fx[ln], fy[ln], fz[ln],
                                             ox, oy, dox, doy, cB[ln], iB[ln], cA[ln], ck[ln], cc[ln],
                                             cx[ln], cz[ln], cwr[ln])
                    G[st, ln] = acc + p2[ln] * x + tzp[ln] * y
            # the low-pass modes from the stages' theta, then the hinge
            for jf in range(nf):
                for ln in range(lanes):
                    a = zr[jf, ln]
                    b = zi[jf, ln]
                    zr[jf, ln] = ezr[jf, ln] * a - ezi[jf, ln] * b
                    zi[jf, ln] = ezr[jf, ln] * b + ezi[jf, ln] * a
                for kb in range(nb):
                    st = _BNZ[kb]
                    for ln in range(lanes):
                        zr[jf, ln] += gzr[jf, kb, ln] * Xs[st, ln]
                        zi[jf, ln] += gzi[jf, kb, ln] * Xs[st, ln]
            for ln in range(lanes):
                x = Eh[0, ln] * th[ln] + Eh[1, ln] * dth[ln]
                y = Eh[2, ln] * th[ln] + Eh[3, ln] * dth[ln]
                th[ln] = x
                dth[ln] = y
            for st in range(N_STAGES):
                if RK_B[st] != 0.0:
                    for ln in range(lanes):
                        th[ln] += Eb[st, 0, ln] * G[st, ln]
                        dth[ln] += Eb[st, 1, ln] * G[st, ln]
            # advance time and phasors
            for ln in range(lanes):
                t[ln] += h[ln]
                c_ = cw[ln] * ec[ln] - sw[ln] * es[ln]
                sw[ln] = sw[ln] * ec[ln] + cw[ln] * es[ln]
                cw[ln] = c_
            for m in range(nv):
                for ln in range(lanes):
                    c_ = vc[m, ln] * vec[m, ln] - vs[m, ln] * ves[m, ln]
                    vs[m, ln] = vs[m, ln] * vec[m, ln] + vc[m, ln] * ves[m, ln]
                    vc[m, ln] = c_
            # W, W' at the step's end; the platform; the peaks
            for ln in range(nl):
                if not active[ln]:
                    continue
                w1r, w1i, d1r, d1i = _reading(nf, zr, zi, pre, pim, qre, qim, th, cw, sw, gre, gim, ln)
                hl = h[ln]
                if turning:
                    # the true rate at both ends of the step (linear within it) and the angle
                    ds = t[ln] - tps[ln]
                    oxb = f0[3, ln] + f1[3, ln] * ds
                    oyb = f0[4, ln] + f1[4, ln] * ds
                    oxa = oxb - f1[3, ln] * hl
                    oya = oyb - f1[4, ln] * hl
                    tar[ln] += 0.5 * hl * (oxa + oxb)
                    tai[ln] -= 0.5 * hl * (oya + oyb)
                    if rate_mode:
                        w1r -= oxb
                        w1i += oyb
                        d1r -= f1[3, ln]
                        d1i += f1[4, ln]
                    else:
                        w1r -= tar[ln]
                        w1i -= tai[ln]
                        d1r -= oxb
                        d1i += oyb
                # the platform's input over the step: phi_e = -Im W (or its integral phi)
                u0 = -w0i[ln]
                u0d = -d0i[ln]
                u1 = -w1i
                u1d = -d1i
                tilt_a = bc[ln] + (phi[ln] if drift else u0)
                bc_a = bc[ln]
                if angle_of_drift:  # the platform angle, by the interpolant's integral
                    eg_r[ln] += hm[0, 0, ln] * w0r[ln] + hm[0, 1, ln] * d0r[ln] + hm[0, 2, ln] * w1r + hm[0, 3, ln] * d1r
                    eg_i[ln] += hm[0, 0, ln] * w0i[ln] + hm[0, 1, ln] * d0i[ln] + hm[0, 2, ln] * w1i + hm[0, 3, ln] * d1i
                if drift:
                    m0 = 0.0
                    for nn in range(N_INS_MOMENTS + 1):
                        mo = hm[nn, 0, ln] * u0 + hm[nn, 1, ln] * u0d + hm[nn, 2, ln] * u1 + hm[nn, 3, ln] * u1d
                        if nn == 0:
                            m0 = mo
                        else:
                            mw[nn - 1] = gravity * (phi[ln] * fac[nn - 1, ln] + mo) + eps[ln] * fac[nn - 1, ln]
                    phi[ln] += m0
                else:
                    for nn in range(N_INS_MOMENTS):
                        mo = hm[nn, 0, ln] * u0 + hm[nn, 1, ln] * u0d + hm[nn, 2, ln] * u1 + hm[nn, 3, ln] * u1d
                        mw[nn] = gravity * mo + eps[ln] * fac[nn, ln]
                S[ln], v[ln], bc[ln] = schuler_step(S[ln], v[ln], bc[ln], hl, ws, radius, mw,
                                                    trc[ln], trs[ln], trm[ln])
                if want_cm:
                    for nn in range(N_LIN_MOMENTS):
                        cm[nn] = complex(
                            hm[nn, 0, ln] * w0r[ln] + hm[nn, 1, ln] * d0r[ln] + hm[nn, 2, ln] * w1r + hm[nn, 3, ln] * d1r,
                            hm[nn, 0, ln] * w0i[ln] + hm[nn, 1, ln] * d0i[ln] + hm[nn, 2, ln] * w1i + hm[nn, 3, ln] * d1i)
                    append_moments(macc[ln], cm, hl)
                tilt = bc[ln] + (phi[ln] if drift else u1)
                aw = math.sqrt(w1r * w1r + w1i * w1i)
                # between the step's ends, where the interpolant could hold a new peak
                a0 = math.sqrt(w0r[ln] ** 2 + w0i[ln] ** 2)
                slope = (4.0 / 27.0) * hl * (math.sqrt(d0r[ln] ** 2 + d0i[ln] ** 2) + math.sqrt(d1r * d1r + d1i * d1i))
                if angle_of_drift:  # |eps| at the step ends: it moves by parts in 1e-2 of itself a step
                    aw = math.sqrt(eg_r[ln] ** 2 + eg_i[ln] ** 2)
                elif max(a0, aw) + slope > pk[0, ln]:
                    for x in _PEAK_POINTS:
                        xr = _hermite(w0r[ln], d0r[ln], w1r, d1r, hl, x)
                        xi = _hermite(w0i[ln], d0i[ln], w1i, d1i, hl, x)
                        am = math.sqrt(xr * xr + xi * xi)
                        if am > pk[0, ln]:
                            pk[0, ln] = am
                tslope = (4.0 / 27.0) * hl * (abs(u0d) + abs(u1d)) if not drift else 0.0
                if not drift and max(abs(tilt_a), abs(tilt)) + tslope > pk[1, ln]:
                    for x in _PEAK_POINTS:
                        tx = bc_a + (bc[ln] - bc_a) * x + _hermite(u0, u0d, u1, u1d, hl, x)
                        if abs(tx) > pk[1, ln]:
                            pk[1, ln] = abs(tx)
                if aw > pk[0, ln]:
                    pk[0, ln] = aw
                if abs(tilt) > pk[1, ln]:
                    pk[1, ln] = abs(tilt)
                if abs(v[ln]) > pk[2, ln]:
                    pk[2, ln] = abs(v[ln])
                if abs(S[ln]) > pk[3, ln]:
                    pk[3, ln] = abs(S[ln])
                w0r[ln] = w1r
                w0i[ln] = w1i
                d0r[ln] = d1r
                d0i[ln] = d1i
                left[ln] -= 1
                if left[ln] > 0:
                    continue
                # the interval's end: exact time, an output if it is one, the next interval
                t[ln] = tend[ln]
                need_setup[ln] = True
                i = l0 + ln
                o = io[ln]
                if tend[ln] >= t_out[o] * (1.0 - 1e-15):
                    if n_hist > 0:
                        hist_w[i, o] = complex(w1r, w1i)
                        hist_tilt[i, o] = tilt
                        hist_v[i, o] = v[ln]
                        hist_s[i, o] = S[ln]
                    if want_cm:
                        for nn in range(N_LIN_MOMENTS):
                            hist_m[i, o - 1, nn] = macc[ln, nn]
                            macc[ln, nn] = 0.0
                    io[ln] = o + 1
                    if o + 1 >= n_out:
                        active[ln] = False
                        h[ln] = 0.0
                        n_active -= 1
                        metrics[i, 0] = pk[0, ln]
                        metrics[i, 1] = pk[1, ln]
                        metrics[i, 2] = pk[2, ln]
                        metrics[i, 3] = pk[3, ln]
                        metrics[i, 4] = abs(S[ln])


class Setting(NamedTuple):
    """lanes: samples a block integrates in lockstep (LANES; passed at run time, not as a
    constant, so that the compiler vectorises the loops over samples instead of unrolling
    them); rate_mode: the gyro reads a rate; loop_closed: the case servoed to null the
    pick-off (gyro.loop), W is then the platform's drift, which the platform integrates;
    turning: whether mission.rates holds any turn (the indicated error is then the reading
    less the true rate, or for a displacement gyro the true angle turned since t = 0)."""

    lanes: int
    rate_mode: bool
    loop_closed: bool
    turning: bool


class Gyro(NamedTuple):
    """The gyro per sample (ns,): B, CmA, k, cdamp, mxc, mzc, omega as
    gyro.ode.hinge_acceleration takes them; p, zeta the natural frequency and damping ratio
    of the linear part; inv_gain 1 / the calibrated scale factor, or with loop_closed the
    servo's kappa = -beta / G_d (gyro.loop), so that W is the platform's drift; fpole, fres
    (ns, nf) the low-pass."""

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


class Start(NamedTuple):
    """y0 (ns, 6 + 2 nf) the initial theta, theta', S, v, b_c, phi, then the modes zeta_k
    (re, im); h_target (ns,) the longest step [s]; t_out (n_out,) the output times, the last
    the mission's end."""

    y0: np.ndarray
    h_target: np.ndarray
    t_out: np.ndarray


def integrate(setting: Setting, gyro: Gyro, mission: Mission, platform: Platform, start: Start,
              out: Outputs) -> None:
    """Integrate every sample over the mission, setting.lanes samples at a time; writes
    out, the moments of W over each output interval about its end from the same cubic Hermite
    interpolant as the platform's input.

    The kernel takes the arrays one by one, not the bundles: its lane arrays must stay
    separate allocations in one function for the compiler to vectorise the loops over lanes
    (bundled, it ran 2.0 - 2.4 times slower, measured in benchmarks/ode.py).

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
    m = mission
    over_threads(_integrate_range, (out.metrics.shape[0] + setting.lanes - 1) // setting.lanes, *setting, m.tp,
                 m.lev, m.rates, m.vaxis, m.vamp, m.vnu, m.vph, *gyro, start.y0, platform.gravity, platform.radius,
                 platform.bias, start.h_target, start.t_out, *out)
