"""The compiled pass of the navigation layer: every sample's platform (ins.linear) and its
Kalman-filter estimate (ins.kalman), one sample per thread, one output step at a time.

The filter's gain is shared by all samples (it does not depend on the measurements), so a
sample's estimate is a few small matrix-vector products per step; nothing here allocates
per step, and no history is kept unless asked for: memory is O(1) per sample beyond the
gyro's own outputs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from oscbudget.engine.threads import over_threads


@njit(cache=True, inline="always")
def _matvec(A, x, out):
    for r in range(A.shape[0]):
        s = 0.0
        for c in range(A.shape[1]):
            s += A[r, c] * x[c]
        out[r] = s


class Platform(NamedTuple):
    """The platform model (ins.linear) as the kernel takes it, per step kind j.

    which : (K,) step kind of each output interval;  Phi : (S, d, d);  Bre, Bim : (S, n_mom, d)
    the state increment per unit real and imaginary part of each moment of W (the gyro's
    indicated error, mapped to the platform's axes);  Root : (S, d, r) the accelerometer
    noise's factor;  T : (n_c, d), Tre, Tim : (n_c,) the tilt per channel from the state and
    from W at the output time;  pos, vel : (n_c,) state indices;  Bacc : (S, M, d) the state
    increment per unit of each of the accelerometers' error moments (M = n_mom n_c; M = 0
    without accelerometer scale factor or misalignment)."""

    which: np.ndarray
    Phi: np.ndarray
    Bre: np.ndarray
    Bim: np.ndarray
    Root: np.ndarray
    T: np.ndarray
    Tre: np.ndarray
    Tim: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    Bacc: np.ndarray


class Truth(NamedTuple):
    """Each sample's truth: x0 : (n, d) the state at t = 0;  w_mom : (n, K, n_mom) complex
    moments of W over each interval;  w_out : (n, K + 1) complex W at the output times;
    acc : (n, K, r) standard normals of the accelerometer noise;  a_mom : (n, K, M) the
    moments of the accelerometers' scale-factor and misalignment error over each interval."""

    x0: np.ndarray
    w_mom: np.ndarray
    w_out: np.ndarray
    acc: np.ndarray
    a_mom: np.ndarray


class Filter(NamedTuple):
    """The Kalman filter (ins.kalman) as the kernel takes it; aided False runs none.

    PhiA : (K, D, D), cA : (K, D), xh0 : (D,);  per output index k with a fix: ngain[k] rows,
    gain[k] (D, m), grow[k] the measured state, gsig[k] its sigma, gdraw[k] the column of fz
    (n, n_draws) holding its standard normal;  slot : (K + 1,) assessed epoch index or -1;
    st : (s,) assessed states (indices >= d are the carried inputs dp (n, n_p));  Pinv, var,
    free, var_free : (E, s, s), (E, s), (E, s), (E, s) the filter's inverse covariance,
    variances, the unaided estimate and its variances there."""

    aided: bool
    PhiA: np.ndarray
    cA: np.ndarray
    xh0: np.ndarray
    gain: np.ndarray
    grow: np.ndarray
    gsig: np.ndarray
    gdraw: np.ndarray
    ngain: np.ndarray
    fz: np.ndarray
    slot: np.ndarray
    st: np.ndarray
    Pinv: np.ndarray
    var: np.ndarray
    free: np.ndarray
    var_free: np.ndarray
    dp: np.ndarray


class Outputs(NamedTuple):
    """What the kernel writes: metrics (n, 4 [+ 4 n_c]) tilt, velocity, position peaks and
    final position (then per channel velocity and position peaks, final position's
    magnitude, and the final position signed); aid (n, 2 [+ 3 n_c]) aided position peak and
    final (then per channel the peak, the final's magnitude and the final signed); nees (n,
    E); nse, nse_free (n, E, s); radial, radial_aid (n, G) the horizontal radial position
    error of the truth and of the aided solution (truth less estimate) at the output indices
    k with at[k] = g >= 0 (at (K + 1,), -1 elsewhere), each where its second axis is not
    empty; and, when their second axis is not empty, the histories of the state hist_x (n,
    K + 1, d) and of the estimate hist_xh (n, K + 1, D)."""

    metrics: np.ndarray
    aid: np.ndarray
    nees: np.ndarray
    nse: np.ndarray
    nse_free: np.ndarray
    hist_x: np.ndarray
    hist_xh: np.ndarray
    at: np.ndarray
    radial: np.ndarray
    radial_aid: np.ndarray


@njit(cache=True, inline="always")
def _advance(P, tr, i, k, x, xn):
    """The truth over output interval k - 1 -> k: the platform's step, the gyro's moments,
    the accelerometer noise and the accelerometers' scale-factor and misalignment error."""
    d = x.size
    j = P.which[k - 1]
    _matvec(P.Phi[j], x, xn)
    for m in range(tr.w_mom.shape[2]):
        a = tr.w_mom[i, k - 1, m].real
        b = tr.w_mom[i, k - 1, m].imag
        for q in range(d):
            xn[q] += a * P.Bre[j, m, q] + b * P.Bim[j, m, q]
    for c in range(P.Root.shape[2]):
        e = tr.acc[i, k - 1, c]
        for q in range(d):
            xn[q] += P.Root[j, q, c] * e
    for c in range(P.Bacc.shape[1]):
        e = tr.a_mom[i, k - 1, c]
        for q in range(d):
            xn[q] += P.Bacc[j, c, q] * e
    for q in range(d):
        x[q] = xn[q]


@njit(cache=True, inline="always")
def _truth_peaks(P, tr, i, k, x, pk):
    """The truth's squared tilt, velocity and position at output k into the peaks pk (and
    each channel's velocity and position with two channels); returns the squared
    horizontal position error."""
    nc = P.pos.size
    wr = tr.w_out[i, k].real
    wi = tr.w_out[i, k].imag
    t2 = 0.0
    v2 = 0.0
    r2 = 0.0
    for c in range(nc):
        tc = P.Tre[c] * wr + P.Tim[c] * wi
        for q in range(x.size):
            tc += P.T[c, q] * x[q]
        t2 += tc * tc
        vc = x[P.vel[c]]
        rc = x[P.pos[c]]
        v2 += vc * vc
        r2 += rc * rc
        if nc == 2:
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
    return r2


@njit(cache=True)
def _assess(F, out, i, k, x, xh, err):
    """At an assessed epoch: each assessed state's normalised squared error, aided and unaided,
    and the NEES."""
    e = F.slot[k]
    s = F.st.size
    if e < 0 or s == 0:
        return
    d = x.size
    for a in range(s):
        q = F.st[a]
        truth = x[q] if q < d else F.dp[i, q - d]
        err[a] = truth - xh[q]
        out.nse[i, e, a] = err[a] * err[a] / F.var[e, a]
        ef = truth - F.free[e, a]
        out.nse_free[i, e, a] = ef * ef / F.var_free[e, a] if F.var_free[e, a] > 0 else math.nan
    tot = 0.0
    for a in range(s):
        row_sum = 0.0
        for b in range(s):
            row_sum += F.Pinv[e, a, b] * err[b]
        tot += err[a] * row_sum
    out.nees[i, e] = tot


@njit(cache=True, inline="always")
def _finish(P, F, out, i, x, xh, pk, pka):
    """The mission's end: the metrics of sample i from its peaks and final state."""
    nc = P.pos.size
    out.metrics[i, 0] = math.sqrt(pk[0])
    out.metrics[i, 1] = math.sqrt(pk[1])
    out.metrics[i, 2] = math.sqrt(pk[2])
    rf = 0.0
    for c in range(nc):
        rf += x[P.pos[c]] * x[P.pos[c]]
    out.metrics[i, 3] = math.sqrt(rf)
    if nc == 2:
        for c in range(nc):
            out.metrics[i, 4 + c] = pk[3 + c]
            out.metrics[i, 4 + nc + c] = pk[3 + nc + c]
            out.metrics[i, 4 + 2 * nc + c] = abs(x[P.pos[c]])
            out.metrics[i, 4 + 3 * nc + c] = x[P.pos[c]]
    if F.aided:
        out.aid[i, 0] = math.sqrt(pka[0])
        ef2 = 0.0
        for c in range(nc):
            ec = x[P.pos[c]] - xh[P.pos[c]]
            ef2 += ec * ec
            if nc == 2:
                out.aid[i, 2 + c] = pka[1 + c]
                out.aid[i, 2 + nc + c] = abs(ec)
                out.aid[i, 2 + 2 * nc + c] = ec
        out.aid[i, 1] = math.sqrt(ef2)


@njit(cache=True, nogil=True)
def _fly_range(lo, hi, P, tr, F, out):
    """Samples lo .. hi - 1 of fly, run by threads.over_threads on one part of them per
    call, without the GIL. The filter's step is written out here, its arrays bound once: a
    helper taking the Filter bundle costs its reference counts at every output step."""
    d = tr.x0.shape[1]
    K = P.which.size
    D = F.xh0.size
    keep_x = out.hist_x.shape[1] > 0
    keep_h = out.hist_xh.shape[1] > 0
    keep_r = out.radial.shape[1] > 0
    keep_ra = out.radial_aid.shape[1] > 0
    nc = P.pos.size
    pos = P.pos
    PhiA, cA, gain, grow, gsig, gdraw, ngain, fz = F.PhiA, F.cA, F.gain, F.grow, F.gsig, F.gdraw, F.ngain, F.fz
    for i in range(lo, hi):
        x = tr.x0[i].copy()
        xn = np.zeros(d)
        xh = F.xh0.copy()
        xhn = np.zeros(D)
        innov = np.zeros(gain.shape[2])
        err = np.zeros(F.st.size)
        pk = np.zeros(3 + 2 * nc)  # tilt, velocity, position, then per channel velocity, position
        pka = np.zeros(1 + nc)  # aided position, then per channel
        for k in range(K + 1):
            if k > 0:
                _advance(P, tr, i, k, x, xn)
            r2 = _truth_peaks(P, tr, i, k, x, pk)
            g = out.at[k]
            if keep_r and g >= 0:
                out.radial[i, g] = math.sqrt(r2)
            if keep_x:
                for q in range(d):
                    out.hist_x[i, k, q] = x[q]
            if not F.aided:
                continue
            if k > 0:  # the filter: predict, and update where a fix was taken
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
                if nc == 2 and abs(ec) > pka[1 + c]:
                    pka[1 + c] = abs(ec)
            if e2 > pka[0]:
                pka[0] = e2
            if keep_ra and g >= 0:
                out.radial_aid[i, g] = math.sqrt(e2)
            if keep_h:
                for q in range(D):
                    out.hist_xh[i, k, q] = xh[q]
            if F.slot[k] >= 0:
                _assess(F, out, i, k, x, xh, err)
        _finish(P, F, out, i, x, xh, pk, pka)


def fly(platform: Platform, truth: Truth, filt: Filter, out: Outputs) -> None:
    """Fly every sample through the platform and, when filt.aided, the filter; writes out.

    Parameters
    ----------
    platform : Platform
        The platform model per step kind.
    truth : Truth
        Each sample's initial state, the gyro's moments and output, the noise.
    filt : Filter
        The Kalman filter as the kernel takes it.
    out : Outputs
        Metrics, aided metrics, NEES terms, radial errors at the CEP epochs and histories,
        written [SI].
    """
    over_threads(_fly_range, truth.x0.shape[0], platform, truth, filt, out)
