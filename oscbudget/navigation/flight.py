"""The flight of a block of samples: the gyro tier's output through the plan's platform (and
its filter) in the compiled pass (engine.platform), for every sample at once.

Sample i's measurement and accelerometer noise come from its own stream,
SeedSequence(seed, spawn_key=(i, 2)), drawn for every scheduled fix (also those an outage
drops), so no sample's numbers depend on the block it is in or on another fix's schedule.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from oscbudget.config.metrics import engine_metric_names, radial_epochs
from oscbudget.config.schema import Dist, Param
from oscbudget.engine import platform
from oscbudget.ins import errors as gyro_errors
from oscbudget.ins.linear import LinearIns, Step, gyro_inputs
from oscbudget.navigation.plan import NavPlan, accel_moments
from oscbudget.sampling import SampleSet, streams


@dataclass(frozen=True)
class NavBlock:
    """One block's results: metrics (n,) each; nees (n, E) per assessed epoch; nse, nse_free
    (n, E, s) the squared errors over the covariance's variance per assessed state (aided, and
    unaided against the mean-input solution); histories when asked for; reading, when asked
    for, the gyro's indicated angle per carried case axis at the output times (n, K + 1,
    n_axes, 2): [..., 0] the error terms' alone, with the quantisation, as a static test
    reads them; [..., 1] with the tier's error in the mission added; radial, when asked for,
    each radial metric's (config.metrics.RADIAL) horizontal error at the CEP epochs
    (config.metrics.radial_epochs), (n, G) [m]."""

    metrics: dict[str, np.ndarray]
    nees: np.ndarray | None
    nse: np.ndarray | None
    nse_free: np.ndarray | None
    histories: dict[str, np.ndarray | None] | None
    reading: np.ndarray | None = None
    radial: dict[str, np.ndarray] | None = None


#: every random source the truth draws; fly(noise=...) keeps a subset of them on
NOISES = ("accelerometer_noise", "fix_noise", *gyro_errors.SOURCES)


def _draws(samples: SampleSet, p: NavPlan) -> tuple[np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
    """Per sample, in this order from its stream: standard normals of the accelerometer
    noise, the fixes' noise (n, n_draws; fix kind after fix kind, scheduled epoch after
    epoch, row after row), each gyro noise source, the Gauss-Markov states at t = 0 (n, n_g);
    then the reading's quantisation, uniform on (-1/2, 1/2) (n, K + 1, n_axes). The noises
    are (n, K, r) side by side, as p.roots' columns."""
    n = len(samples)
    K = p.which.size
    r = p.roots[0].shape[1]
    fixes = p.design.fixes if p.design is not None else ()
    acc = np.empty((n, K, r)) if r else None
    fz = np.empty((n, sum(int(f.epochs.sum()) * len(f.rows) for f in fixes)))
    z0 = np.empty((n, len(p.errors.markov) if p.errors is not None else 0))
    qz = np.empty((n, K + 1, len(p.errors.axes) if p.errors is not None and p.quantum > 0 else 0))
    r_a = sum(rank for name, *_, rank in p.sources if name == "accelerometer_noise")
    for row, rng in enumerate(streams.navigation_noise(p.seed, samples.index)):
        if acc is not None:
            acc[row, :, :r_a] = rng.standard_normal((K, r_a))
        fz[row] = rng.standard_normal(fz.shape[1])
        if acc is not None and r > r_a:
            acc[row, :, r_a:] = rng.standard_normal((K, r - r_a))
        z0[row] = rng.standard_normal(z0.shape[1])
        qz[row] = rng.uniform(-0.5, 0.5, qz.shape[1:])
    return acc, fz, z0, qz


def _reading(p: NavPlan, x0: np.ndarray, acc: np.ndarray | None, w_out: np.ndarray, w_mom: np.ndarray,
             qz: np.ndarray) -> np.ndarray:
    """The indicated angle per carried case axis (NavBlock.reading): the error states'
    angle, propagated alone (nothing else drives them) with the truth's own draws, with the
    quantisation; and that plus the tier's error (the integral of a drift, or a
    displacement gyro's angle)."""
    e = p.errors
    assert e is not None
    idx = e.block
    at = [idx.index(a) for a in e.angle]
    Phis = [st.Phi[np.ix_(idx, idx)] for st in p.steps]
    roots = [r[idx] for r in p.roots]
    xe = x0[:, idx].copy()
    K = p.which.size
    out = np.empty((x0.shape[0], K + 1, len(at)))
    out[:, 0] = xe[:, at]
    for k in range(K):
        w = p.which[k]
        xe = _times(xe, Phis[w]) + (_times(acc[:, k], roots[w]) if acc is not None else 0.0)
        out[:, k + 1] = xe[:, at]
    if qz.size:
        out += p.quantum * qz
    if e.rate_mode:
        W = np.concatenate([np.zeros((x0.shape[0], 1), complex), np.cumsum(w_mom[:, :, 0], axis=1)], axis=1)
    else:
        W = w_out
    # W is the platform's drift (platform_sign): the gyro reads minus it
    tier = np.stack([-W.real if ax == "x" else W.imag for ax in e.axes], axis=2)
    return np.stack([out, out + tier], axis=-1)


def platform_sign(closed: bool) -> float:
    """What the gyro tier's W is to the platform: +1 with the loop closed (the platform's
    own drift: the case follows the rotor), -1 open loop (the indicated error, and the
    platform turns at minus it: IEEE Std 1431's output = input rate + drift). fly and the
    pilot take the tier's W times this, the platform's drift.

    Parameters
    ----------
    closed : bool
        Whether the platform's loop is closed on the gyro (ins.loop).

    Returns
    -------
    float
        [-].
    """
    return 1.0 if closed else -1.0


def _times(x: np.ndarray, M: np.ndarray) -> np.ndarray:
    """x @ M.T, (n, b) by (a, b), summed over b in order for each sample alone: a matrix
    product's order depends on how many rows it is given (BLAS blocks them), and a sample's
    reading would depend on the block it was read in."""
    out = np.zeros((x.shape[0], M.shape[0]))
    for j in range(M.shape[1]):
        out = out + x[:, j:j + 1] * M[:, j]
    return out


def _switched(samples: SampleSet, p: NavPlan, acc: np.ndarray | None, noise: frozenset[str]) -> np.ndarray | None:
    """The noises with the sources not in `noise` off, and each dispersed coefficient's
    draw scaling its source (the filter takes the coefficient's RMS)."""
    if acc is None:
        return None
    col = 0
    for name, c, rms, rank in p.sources:
        part = acc[:, :, col:col + rank]
        if name not in noise:
            part[...] = 0.0
        elif isinstance(c, Dist):
            part *= (samples.get(c) / rms)[:, None, None] if rms > 0 else 0.0
        col += rank
    return acc


def fly(samples: SampleSet, p: NavPlan, w_out: np.ndarray, w_mom: np.ndarray, cv_mom: np.ndarray,  # noqa: PLR0913  (a block's inputs, then five options with their defaults)
        keep: bool = False, noise: frozenset[str] | None = None, reading: bool = False,
        force: np.ndarray | None = None, radial: bool = False) -> NavBlock:
    """Every sample of the block through the platform (and the filter): metrics per sample.

    Parameters
    ----------
    samples : SampleSet
        The block's drawn inputs.
    p : NavPlan
        The run's navigation plan.
    w_out : numpy.ndarray
        The platform's drift from the oscillogyro at the output times (n, K + 1): the tier's W
        times platform_sign [rad or rad/s], complex.
    w_mom : numpy.ndarray
        Its moments per interval (n, K, N_MOMENTS) [rad s^k or rad s^(k-1)], complex.
    cv_mom : numpy.ndarray
        The same moments of the conventional gyro's drift, which flies the same platform
        unaided for the contrast [rad s^(k-1)], complex.
    keep : bool
        Keep the truth's and the estimate's histories.
    noise : frozenset of str, optional
        The random sources (NOISES) the truth keeps on; None: all. The filter is the same
        either way; the budget table switches them one at a time.
    reading : bool
        Return the gyro's indicated angle (NavBlock.reading; needs gyro.errors).
    force : numpy.ndarray, optional
        The block's force moments (mission.force_moments; one row, or one per sample),
        needed with the accelerometers' scale factor or misalignment [m/s^2 s^(n+1)].
    radial : bool
        Keep each radial metric's error at the CEP epochs (NavBlock.radial), for CEP(t).

    Returns
    -------
    NavBlock
        The metrics [SI], the NEES terms, the histories and the radial errors.
    """
    model = p.model
    n = len(samples)
    noise = frozenset(NOISES) if noise is None else noise
    acc, fz, z0, qz = _draws(samples, p)
    acc = _switched(samples, p, acc, noise)
    fz = fz if "fix_noise" in noise else np.zeros_like(fz)
    filt = None
    if p.design is not None and p.filter_arrays is not None:
        dp = np.zeros((n, p.components))  # the components' truth is never assessed (nees_states)
        filt = (p.filter_arrays, dp, fz)
    x0 = initial_state(samples, p.priors, model, w_out[:, 0] if p.aligned else None, p.mount)
    if p.errors is not None and p.errors.markov and "gyro_bias_instability" in noise:
        x0[:, list(p.errors.markov)] += samples.get(p.markov_start)[:, None] * z0  # stationary at t = 0
    a_mom = None
    if p.accel:
        if force is None:
            raise ValueError("the accelerometers' scale factor or misalignment need the force's moments")
        a_mom = accel_moments(p.accel, samples, force).reshape(n, p.which.size, -1)
    accel = (a_mom, p.accel_B) if a_mom is not None and p.accel_B is not None else None
    f = _fly(model, p.steps, p.which, x0, w_mom, w_out, p.mount, (acc, p.roots), keep, "ins", filt, accel, radial)
    r_a = p.roots_cv[0].shape[1] if p.roots_cv else 0
    cv_accel = (accel[0], [B[:, :p.model_cv.dim] for B in accel[1]]) if accel is not None else None
    cv = _fly(p.model_cv, p.steps_cv, p.which, initial_state(samples, p.priors_cv, p.model_cv, None, p.mount), cv_mom,
              None, p.mount, (acc[:, :, :r_a] if acc is not None and r_a else None, p.roots_cv), False,
              "conventional", accel=cv_accel, radial=radial)
    metrics = dict(f.metrics)
    # of the conventional gyro's channels only the signed final pair (the peaks per channel are the
    # oscillogyro's); a single channel, named '', has no per-channel metrics
    per_channel = tuple(f"_{c}" for c in model.channels if c)
    metrics.update({k: v for k, v in cv.metrics.items()
                    if not (per_channel and k.endswith(per_channel)) or ".position_final_" in k})
    hist = {"t": p.t, "x": f.x, "xhat": f.xhat} if keep else None
    angle = _reading(p, x0, acc, w_out, w_mom, qz) if reading and p.errors is not None else None
    return NavBlock(metrics, f.nees, f.nse, f.nse_free, hist, angle, {**f.radial, **cv.radial} if radial else None)


def _kernel_model(model: LinearIns, steps: list[Step], mount: str) -> tuple[np.ndarray, ...]:
    """The platform's arrays for engine.platform.fly: Phi, Bre, Bim (from the moments of W), T,
    Tre, Tim (the tilt), pos, vel."""
    nc = len(model.channels)
    ux, uy = gyro_inputs(np.array([1.0, -1.0j]), nc, mount)  # the input of a unit X, a unit Y
    Phi = np.stack([st.Phi for st in steps])
    Bre = np.stack([st.Gam @ ux for st in steps])
    Bim = np.stack([-(st.Gam @ uy) for st in steps])
    return (Phi, Bre, Bim, model.tilt, model.tilt_gyro @ ux, -(model.tilt_gyro @ uy),
            np.array(model.pos, dtype=np.int64), np.array(model.vel, dtype=np.int64))


def _metric_names(model: LinearIns, prefix: str) -> list[str]:
    """The names of engine.platform's metrics columns, in order (Outputs.metrics)."""
    names = list(engine_metric_names("", prefix)[1:])
    if len(model.channels) == 2:
        for what in ("velocity_error_peak", "position_error_peak", "position_error_final", "position_final"):
            names += [f"{prefix}.{what}_{c}" for c in model.channels]
    return names


def _aided_names(model: LinearIns) -> list[str]:
    """The names of engine.platform's aid columns, in order (Outputs.aid)."""
    names = ["nav.aided_position_error_peak", "nav.aided_position_error_final"]
    if len(model.channels) == 2:
        for what in ("error_peak", "error_final", "final"):
            names += [f"nav.aided_position_{what}_{c}" for c in model.channels]
    return names


def radial_slots(n_times: int) -> np.ndarray:
    """engine.platform's Outputs.at: each output index's column among the CEP epochs
    (config.metrics.radial_epochs), -1 where it is none.

    Parameters
    ----------
    n_times : int
        The output times, K + 1 [-].

    Returns
    -------
    numpy.ndarray
        (n_times,) int64 [-].
    """
    at = np.full(n_times, -1, dtype=np.int64)
    epochs = radial_epochs(n_times)
    at[epochs] = np.arange(epochs.size)
    return at


def initial_state(samples: SampleSet, priors: tuple[tuple[int, float, Param], ...], model: LinearIns,
                  w0: np.ndarray | None, mount: str) -> np.ndarray:
    """The platform's state at t = 0: the drawn tilts and biases and, given w0, aligned to
    a displacement gyro's error at t = 0.

    Parameters
    ----------
    samples : SampleSet
        The block's drawn inputs.
    priors : tuple of (int, float, Param)
        (state, sign, parameter) of each tilt and bias.
    model : LinearIns
        The platform model.
    w0 : numpy.ndarray or None
        The gyro's error at t = 0 (n,) [rad], complex.
    mount : str
        Where the case's X axis points.

    Returns
    -------
    numpy.ndarray
        (n, d) [SI].
    """
    x0 = np.zeros((len(samples), model.dim))
    for state, sign, par in priors:
        x0[:, state] += sign * samples.get(par)
    if w0 is not None:
        x0[:, list(model.psi)] -= gyro_inputs(w0[:, None], len(model.channels), mount)[:, 0]
    return x0


def fly_truth(model: LinearIns, steps: list[Step], which: np.ndarray, x0: np.ndarray, w_mom: np.ndarray,  # noqa: PLR0913  (the platform's inputs, then six options with their defaults)
              w_out: np.ndarray | None = None, mount: str = "east", acc: np.ndarray | None = None,
              roots: list[np.ndarray] | None = None, prefix: str = "ins",
              keep: bool = False) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The platform's error states over the mission, unaided, and their peaks over the
    output times (horizontal magnitudes, and per channel where there are two).

    Parameters
    ----------
    model : LinearIns
        The platform model.
    steps : list of Step
        Its distinct exact steps.
    which : numpy.ndarray
        The step of each of the K intervals [-].
    x0 : numpy.ndarray
        The state at t = 0 (n, d) [SI].
    w_mom : numpy.ndarray
        The moments of the gyro's indicated error W = X - i Y per interval (n, K, n_mom)
        [rad s^k], complex.
    w_out : numpy.ndarray, optional
        W at the output times (n, K + 1) (a displacement gyro's offset of the tilt) [rad],
        complex.
    mount : str
        Where the case's X axis points.
    acc : numpy.ndarray, optional
        Standard normals of the accelerometer noise (n, K, r) [-].
    roots : list of numpy.ndarray, optional
        The noise's factor on each step (d, r) [SI].
    prefix : str
        The metrics' prefix (ins, conventional).
    keep : bool
        Keep the states.

    Returns
    -------
    metrics : dict
        prefix.* -> (n,) [SI].
    states : numpy.ndarray or None
        With keep, (n, K + 1, d) [SI].
    """
    f = _fly(model, steps, which, x0, w_mom, w_out, mount, (acc, roots), keep, prefix)
    return f.metrics, f.x


@dataclass(frozen=True)
class _Flight:
    metrics: dict[str, np.ndarray]
    x: np.ndarray | None
    xhat: np.ndarray | None = None
    nees: np.ndarray | None = None
    nse: np.ndarray | None = None
    nse_free: np.ndarray | None = None
    radial: dict[str, np.ndarray] = field(default_factory=dict)


def _fly(model: LinearIns, steps: list[Step], which: np.ndarray, x0: np.ndarray, w_mom: np.ndarray,  # noqa: PLR0913  (one call of the compiled engine.platform.fly: the arrays it packs into the kernel's tuples)
         w_out: np.ndarray | None, mount: str, noise: tuple[np.ndarray | None, list[np.ndarray] | None], keep: bool,
         prefix: str = "ins", filt: tuple[platform.Filter, np.ndarray, np.ndarray] | None = None,
         accel: tuple[np.ndarray, list[np.ndarray]] | None = None, radial: bool = False) -> _Flight:
    """One call of engine.platform.fly; noise = (the noises' standard normals (n, K, r), their
    factor on each step (d, r)); filt = (the filter, dp (n, n_p), the fix draws (n, n_draws));
    accel = (the accelerometers' error moments (n, K, M), their state increments per step (M, d));
    radial: keep the radial errors at the CEP epochs."""
    acc, roots = noise
    n, d = x0.shape
    K = which.size
    if w_out is None:
        w_out = np.zeros((n, K + 1), np.complex128)
    r = roots[0].shape[1] if roots is not None and acc is not None else 0
    root = np.stack(roots) if r and roots is not None else np.zeros((len(steps), d, 0))
    acc = acc if r else np.zeros((n, K, 0))
    Phi, Bre, Bim, T, Tre, Tim, pos, vel = _kernel_model(model, steps, mount)
    names = _metric_names(model, prefix)
    metrics = np.zeros((n, len(names)))
    hist_x = np.zeros((n, K + 1 if keep else 0, d))
    fa, dp, fz = filt if filt is not None else (_NO_FILTER, np.zeros((n, 0)), np.zeros((n, 1)))
    E, s = fa.Pinv.shape[0], fa.st.size
    aid = np.zeros((n, len(_aided_names(model)) if filt is not None else 0))
    nees, nse, nse_free = np.zeros((n, E)), np.zeros((n, E, s)), np.zeros((n, E, s))
    hist_xh = np.zeros((n, K + 1 if keep and filt is not None else 0, fa.xh0.size))
    a_mom, Bacc = (accel[0], np.stack(accel[1])) if accel is not None else (np.zeros((n, K, 0)),
                                                                               np.zeros((len(steps), 0, d)))
    at = radial_slots(K + 1)
    G = int(at.max()) + 1 if radial else 0
    rad = np.zeros((n, G))
    rad_aid = np.zeros((n, G if filt is not None else 0))
    platform.fly(platform.Platform(which, Phi, Bre, Bim, root, T, Tre, Tim, pos, vel, np.ascontiguousarray(Bacc)),
               platform.Truth(*(np.ascontiguousarray(a) for a in (x0, w_mom, w_out, acc, a_mom))),
               fa._replace(aided=filt is not None, fz=fz, dp=dp),
               platform.Outputs(metrics, aid, nees, nse, nse_free, hist_x, hist_xh, at, rad, rad_aid))
    out = dict(zip(names, metrics.T, strict=True))
    kept = {f"{prefix}.position_error_final": rad} if radial else {}
    x = hist_x if keep else None
    if filt is None:
        return _Flight(out, x, radial=kept)
    out.update(zip(_aided_names(model), aid.T, strict=True))
    if radial:
        kept["nav.aided_position_error_final"] = rad_aid
    xh = hist_xh if keep else None
    if not s:
        return _Flight(out, x, xh, radial=kept)
    out["nav.nees_mean"] = nees.mean(axis=1)
    return _Flight(out, x, xh, nees, nse, nse_free, kept)


_NO_FILTER = platform.Filter(
    aided=False, fz=np.zeros((1, 1)), dp=np.zeros((1, 0)), PhiA=np.zeros((1, 1, 1)), cA=np.zeros((1, 1)), xh0=np.zeros(1), gain=np.zeros((1, 1, 1)),
    grow=np.zeros((1, 1), dtype=np.int64), gsig=np.zeros((1, 1)), gdraw=np.zeros((1, 1), dtype=np.int64),
    ngain=np.zeros(1, dtype=np.int64), slot=np.full(1, -1, dtype=np.int64), st=np.zeros(0, dtype=np.int64),
    Pinv=np.zeros((0, 0, 0)), var=np.zeros((0, 0)), free=np.zeros((0, 0)), var_free=np.zeros((0, 0)))
