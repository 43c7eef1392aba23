"""The compiled pass of the navigation layer: every sample's platform (ins.linear) and its
Kalman-filter estimate (ins.kalman), one sample per thread, one output step at a time.

The filter's gain is shared by all samples (it does not depend on the measurements), so a
sample's estimate is a few small matrix-vector products per step; nothing here allocates
per step, and no history is kept unless asked for: memory is O(1) per sample beyond the
gyro's own outputs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from oscbudget.threads import over_threads


@njit(cache=True, inline="always")
def _matvec(A, x, out):
    for r in range(A.shape[0]):
        s = 0.0
        for c in range(A.shape[1]):
            s += A[r, c] * x[c]
        out[r] = s


@njit(cache=True, nogil=True)
def _fly_range(lo, hi, which, Phi, Bre, Bim, Root, T, Tre, Tim, pos, vel, x0, w_mom, w_out, acc,
               aided, PhiA, cA, xh0, gain, grow, gsig, gdraw, ngain, fz, slot, st, Pinv, var, free,
               var_free, dp, metrics, aid, nees, nse, nse_free, hist_x, hist_xh):
    """Iterations lo .. hi - 1 of fly's loop over samples, run by threads.over_threads on
    one part of them per call, without the GIL."""
    n, d = x0.shape
    K = which.size
    nc = pos.size
    nm = w_mom.shape[2]
    r = Root.shape[2]
    D = xh0.size
    s = st.size
    keep_x = hist_x.shape[1] > 0
    keep_h = hist_xh.shape[1] > 0
    per_channel = nc == 2
    for i in range(lo, hi):
        x = x0[i].copy()
        xn = np.zeros(d)
        xh = xh0.copy()
        xhn = np.zeros(D)
        innov = np.zeros(gain.shape[2])
        err = np.zeros(s)
        pk = np.zeros(3 + 2 * nc)  # tilt, velocity, position, then per channel velocity, position
        pka = np.zeros(1 + nc)
        for k in range(K + 1):
            if k > 0:
                j = which[k - 1]
                _matvec(Phi[j], x, xn)
                for m in range(nm):
                    a = w_mom[i, k - 1, m].real
                    b = w_mom[i, k - 1, m].imag
                    for q in range(d):
                        xn[q] += a * Bre[j, m, q] + b * Bim[j, m, q]
                for c in range(r):
                    e = acc[i, k - 1, c]
                    for q in range(d):
                        xn[q] += Root[j, q, c] * e
                for q in range(d):
                    x[q] = xn[q]
            # the truth's peaks
            wr = w_out[i, k].real
            wi = w_out[i, k].imag
            t2 = 0.0
            v2 = 0.0
            r2 = 0.0
            for c in range(nc):
                tc = Tre[c] * wr + Tim[c] * wi
                for q in range(d):
                    tc += T[c, q] * x[q]
                t2 += tc * tc
                vc = x[vel[c]]
                rc = x[pos[c]]
                v2 += vc * vc
                r2 += rc * rc
                if per_channel:
                    if abs(vc) > pk[3 + c]:
                        pk[3 + c] = abs(vc)
                    if abs(rc) > pk[3 + nc + c]:
                        pk[3 + nc + c] = abs(rc)
            if t2 > pk[0]:
                pk[0] = t2
            if v2 > pk[1]:
                pk[1] = v2
            if r2 > pk[2]:
                pk[2] = r2
            if keep_x:
                for q in range(d):
                    hist_x[i, k, q] = x[q]
            if not aided:
                continue
            # the filter: predict, and update where a fix was taken
            if k > 0:
                _matvec(PhiA[k - 1], xh, xhn)
                for q in range(D):
                    xh[q] = xhn[q] + cA[k - 1, q]
                m_k = ngain[k]
                for m in range(m_k):
                    row = grow[k, m]
                    innov[m] = x[row] + gsig[k, m] * fz[i, gdraw[k, m]] - xh[row]
                for q in range(D):
                    acc_q = 0.0
                    for m in range(m_k):
                        acc_q += gain[k, q, m] * innov[m]
                    xh[q] += acc_q
            e2 = 0.0
            for c in range(nc):
                ec = x[pos[c]] - xh[pos[c]]
                e2 += ec * ec
                if per_channel and abs(ec) > pka[1 + c]:
                    pka[1 + c] = abs(ec)
            if e2 > pka[0]:
                pka[0] = e2
            if keep_h:
                for q in range(D):
                    hist_xh[i, k, q] = xh[q]
            e = slot[k]
            if e >= 0 and s > 0:
                for a in range(s):
                    q = st[a]
                    truth = x[q] if q < d else dp[i, q - d]
                    err[a] = truth - xh[q]
                    nse[i, e, a] = err[a] * err[a] / var[e, a]
                    ef = truth - free[e, a]
                    nse_free[i, e, a] = ef * ef / var_free[e, a] if var_free[e, a] > 0 else math.nan
                tot = 0.0
                for a in range(s):
                    row_sum = 0.0
                    for b in range(s):
                        row_sum += Pinv[e, a, b] * err[b]
                    tot += err[a] * row_sum
                nees[i, e] = tot
        # the mission's end
        metrics[i, 0] = math.sqrt(pk[0])
        metrics[i, 1] = math.sqrt(pk[1])
        metrics[i, 2] = math.sqrt(pk[2])
        rf = 0.0
        for c in range(nc):
            rf += x[pos[c]] * x[pos[c]]
        metrics[i, 3] = math.sqrt(rf)
        if per_channel:
            for c in range(nc):
                metrics[i, 4 + c] = pk[3 + c]
                metrics[i, 4 + nc + c] = pk[3 + nc + c]
                metrics[i, 4 + 2 * nc + c] = abs(x[pos[c]])
        if aided:
            aid[i, 0] = math.sqrt(pka[0])
            ef2 = 0.0
            for c in range(nc):
                ec = x[pos[c]] - xh[pos[c]]
                ef2 += ec * ec
                if per_channel:
                    aid[i, 2 + c] = pka[1 + c]
                    aid[i, 2 + nc + c] = abs(ec)
            aid[i, 1] = math.sqrt(ef2)


def fly(which, Phi, Bre, Bim, Root, T, Tre, Tim, pos, vel, x0, w_mom, w_out, acc,
        aided, PhiA, cA, xh0, gain, grow, gsig, gdraw, ngain, fz, slot, st, Pinv, var, free, var_free, dp,
        metrics, aid, nees, nse, nse_free, hist_x, hist_xh):
    """Fly every sample.

    which : (K,) step of each output interval;  Phi : (S, d, d);  Bre, Bim : (S, n_mom, d)
    the state increment per unit real and imaginary part of each moment of W (the gyro's
    indicated error, mapped to the platform's axes);  Root : (S, d, r) the accelerometer
    noise's factor;  T : (n_c, d), Tre, Tim : (n_c,) the tilt per channel from the state and
    from W at the output time;  pos, vel : (n_c,) state indices;  x0 : (n, d);
    w_mom : (n, K, n_mom), w_out : (n, K + 1) complex;  acc : (n, K, r) standard normals.
    Filter (when aided): PhiA : (K, D, D), cA : (K, D), xh0 : (D,);  per output index k with
    a fix: ngain[k] rows, gain[k] (D, m), grow[k] measured state, gsig[k] its sigma, gdraw[k]
    the column of fz (n, n_draws) holding its standard normal;  slot : (K + 1,) assessed
    epoch index or -1;  st : (s,) assessed states (indices >= d are the carried inputs dp
    (n, n_p));  Pinv, var, free, var_free : (E, s, s), (E, s), (E, s), (E, s) the filter's
    inverse covariance, variances, the unaided estimate and its variances there.
    Writes metrics (n, 4 [+ 3 n_c]) tilt, velocity, position peaks and final position (then
    per channel velocity and position peaks and final position); aid (n, 2 [+ 2 n_c]) aided
    position peak and final (then per channel); nees (n, E); nse, nse_free (n, E, s); and,
    when their second axis is not empty, the histories of the state and the estimate.
    """
    over_threads(_fly_range, x0.shape[0], which, Phi, Bre, Bim, Root, T, Tre, Tim, pos, vel, x0,
                 w_mom, w_out, acc, aided, PhiA, cA, xh0, gain, grow, gsig, gdraw, ngain, fz, slot,
                 st, Pinv, var, free, var_free, dp, metrics, aid, nees, nse, nse_free, hist_x,
                 hist_xh)
