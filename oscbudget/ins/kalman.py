"""Aiding: a Kalman filter on the platform's error state, run once for its covariance and
gain, applied to every Monte-Carlo sample at once.

The filter's state is the platform model's (ins.linear) augmented with random constants that
carry the gyro's error: its model is u_mean(t) + sum_k c_k phi_k(t), the mean and leading
principal components of the gyro's error over a pilot ensemble of the profile's own
distributions (navigation.plan.pilot_model), each c_k of unit variance. That is a statistical
linearisation of the error in all the dispersed inputs at once, their products included. So
the prior covariance of every gyro error comes from the sampled distributions; the process
noise Q is what is truly white: the accelerometers' velocity random walk (exact, by Van
Loan). Modelling a random-constant error as white noise instead would make the filter
inconsistent by construction.

Everything the filter computes that does not depend on the measurements (covariance, gain)
is shared by all samples, so filterpy's KalmanFilter runs once over the schedule; the
estimates of all samples then follow with matrix products.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy import stats

from oscbudget.ins.linear import LinearIns, Step


@dataclass(frozen=True)
class Fix:
    """A measurement kind: H (m, d_model) picks states of the platform model; sigma [SI]."""

    name: str
    rows: tuple[int, ...]
    sigma: float
    epochs: np.ndarray  # (K + 1,) bool: scheduled at this output time
    taken: np.ndarray   # (K + 1,) bool: scheduled and not inside an outage


@dataclass(frozen=True)
class FilterDesign:
    """Everything the filter knows, as arrays over the K output intervals.

    Phi : (K, D, D) augmented transitions;  c : (K, D) the known input (the gyro's mean
    error);  Q : (K, D, D);  x0, P0 : (D,), (D, D) prior;  fixes : measurement kinds;
    d : the platform model's dimension (the augmented states follow it)."""

    Phi: np.ndarray
    c: np.ndarray
    Q: np.ndarray
    x0: np.ndarray
    P0: np.ndarray
    fixes: tuple[Fix, ...]
    d: int
    n_params: int

    @property
    def dim(self) -> int:
        return self.Phi.shape[1]


def augmented_design(model: LinearIns, steps: list[Step], which: np.ndarray, u_nominal: np.ndarray,  # noqa: PLR0913  (the platform model and its inputs, then the filter's prior, fixes and accelerometer terms; a candidate for one dataclass)
                     u_shapes: np.ndarray, x0: np.ndarray, P0: np.ndarray, fixes: tuple[Fix, ...],
                     accel: tuple[list[np.ndarray], np.ndarray, np.ndarray] | None = None) -> FilterDesign:
    """The filter's model: the platform model plus the gyro-input constants, then the
    accelerometers' error constants.

    Parameters
    ----------
    model : LinearIns
        The platform model.
    steps : list of Step
        Its distinct exact steps.
    which : numpy.ndarray
        The step of each interval [-].
    u_nominal : numpy.ndarray
        The gyro's mean input moments (K, n_mom, n_u) [rad s^k].
    u_shapes : numpy.ndarray
        Per unit of each carried constant (n_p, K, n_mom, n_u) [rad s^k].
    x0, P0 : numpy.ndarray
        The prior of the augmented state (D,), (D, D), D = d + n_p [SI, SI^2].
    fixes : tuple of Fix
        The measurement kinds.
    accel : (list of numpy.ndarray, numpy.ndarray, numpy.ndarray), optional
        The accelerometers' error input: per step its map F^n G_a (n_mom, d, n_c), the mean
        input moments (K, n_mom, n_c), and per unit of each carried constant (n_q, K, n_mom,
        n_c) [SI]; the constants follow the gyro's in the state.

    Returns
    -------
    FilterDesign
    """
    d = model.dim
    n_g = u_shapes.shape[0]
    n_p = n_g + (accel[2].shape[0] if accel is not None else 0)
    K = which.size
    D = d + n_p
    Phi = np.zeros((K, D, D))
    Q = np.zeros((K, D, D))
    c = np.zeros((K, D))
    for k in range(K):
        s = steps[which[k]]
        Phi[k, :d, :d] = s.Phi
        Phi[k, :d, d:d + n_g] = np.einsum("mdu,pmu->dp", s.Gam, u_shapes[:, k]) if n_g else 0.0
        Phi[k, d:, d:] = np.eye(n_p)
        c[k, :d] = np.einsum("mdu,mu->d", s.Gam, u_nominal[k])
        if accel is not None:
            gam, a_nom, a_shapes = accel
            Phi[k, :d, d + n_g:] = np.einsum("mdc,qmc->dq", gam[which[k]], a_shapes[:, k])
            c[k, :d] += np.einsum("mdc,mc->d", gam[which[k]], a_nom[k])
        Q[k, :d, :d] = s.Qd
    return FilterDesign(Phi, c, Q, x0, P0, fixes, d, n_p)


@dataclass(frozen=True)
class Covariance:
    """The covariance history at the output times (posterior where a fix was taken) and the
    gains: P (K + 1, D, D), P_free (K + 1, D, D) without aiding, gains {epoch: (K_gain, H,
    rows)}."""

    P: np.ndarray
    P_free: np.ndarray
    gains: dict[int, tuple[np.ndarray, np.ndarray]]


def covariance(design: FilterDesign) -> Covariance:
    """Run filterpy's KalmanFilter once over the schedule (predict every output
    interval, update where fixes were taken); the same loop without updates gives the
    unaided covariance. Neither depends on the measurements.

    Parameters
    ----------
    design : FilterDesign
        The filter's model.

    Returns
    -------
    Covariance
        P and P_free (K + 1, D, D) [SI^2] and the gains.
    """
    D = design.dim
    K = design.Phi.shape[0]
    m = sum(len(f.rows) for f in design.fixes) or 1
    kf = KalmanFilter(dim_x=D, dim_z=m)
    kf.x = np.zeros((D, 1))
    kf.P = design.P0.copy()
    P = np.empty((K + 1, D, D))
    P_free = np.empty((K + 1, D, D))
    P[0] = P_free[0] = design.P0
    gains: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for k in range(K):
        kf.predict(F=design.Phi[k], Q=design.Q[k])
        P_free[k + 1] = design.Phi[k] @ P_free[k] @ design.Phi[k].T + design.Q[k]
        rows = [(r, f.sigma) for f in design.fixes if f.taken[k + 1] for r in f.rows]
        if rows:
            H = np.zeros((len(rows), D))
            for i, (r, _) in enumerate(rows):
                H[i, r] = 1.0
            R = np.diag([s * s for _, s in rows])
            kf.update(np.zeros((len(rows), 1)), R=R, H=H)
            gains[k + 1] = (kf.K.copy(), H)
        P[k + 1] = kf.P
    return Covariance(P, 0.5 * (P_free + P_free.transpose(0, 2, 1)), gains)


def nees_bounds(dof: int, n_samples: int, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided bounds on the ensemble mean of n_samples NEES values of a consistent
    filter at one epoch: n * mean ~ chi^2(n * dof).

    Parameters
    ----------
    dof : int
        The assessed states [-].
    n_samples : int
        [-].
    confidence : float
        [-].

    Returns
    -------
    low, high : float
        [-].
    """
    a = 0.5 * (1.0 - confidence)
    nd = dof * n_samples
    return float(stats.chi2.ppf(a, nd) / n_samples), float(stats.chi2.ppf(1.0 - a, nd) / n_samples)
