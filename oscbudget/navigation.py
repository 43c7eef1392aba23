"""The navigation layer of a run: the platform error model (ins.linear) driven by the gyro
tier's output, and Kalman aiding (ins.kalman), for a block of samples at once.

`plan` is made once per run (the filter's covariance and gain are shared by every sample);
`fly` takes one block of samples' gyro outputs through it. Sample i's measurement and
accelerometer noise come from its own stream, SeedSequence(seed, spawn_key=(i, 2)), drawn
for every scheduled fix (also those an outage drops), so no sample's numbers depend on the
block it is in or on another fix's schedule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oscbudget.config.profile import Dist, MissionProfile
from oscbudget.ins.kalman import Covariance, FilterDesign, Fix, augmented_design, covariance, nees_bounds
from oscbudget.ins.linear import (
    LinearIns,
    Step,
    discretise,
    gyro_inputs,
    noise_factor,
    single_axis_model,
    two_axis_model,
)
from oscbudget.sampling import SampleSet

#: moments of the gyro's output per output interval the platform step takes (m_0 .. m_4)
N_MOMENTS = 5
#: confidence of the NEES bounds
NEES_CONFIDENCE = 0.95

#: the gyro tier on given inputs: SampleSet -> (W at the output times (r, K + 1), its
#: moments over each output interval (r, K, N_MOMENTS)), complex
GyroRun = Callable[[SampleSet], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class NavPlan:
    """What every block shares: the models and steps, the filter and its covariance.

    t : (K + 1,) output times;  which : (K,) the step of each interval;  roots : per step,
    the square root (d, r) of its accelerometer-noise covariance (r = its rank: 4 of the 9
    two-axis states are driven, position and velocity);  params : the
    dispersed inputs the filter carries as random constants, with their means;  assess :
    output indices where consistency is assessed (the fix schedule from the first fix on,
    outages included);  nees_states : indices into the augmented state that NEES uses."""

    model: LinearIns
    model_cv: LinearIns
    steps: list[Step]
    steps_cv: list[Step]
    which: np.ndarray
    t: np.ndarray
    mount: str
    roots: list[np.ndarray]
    design: FilterDesign | None
    cov: Covariance | None
    params: tuple[str, ...]
    param_mean: np.ndarray
    assess: np.ndarray
    nees_states: np.ndarray
    nees_bounds: tuple[float, float] | None = None


@dataclass(frozen=True)
class NavBlock:
    """One block's results: metrics (n,) each; nees (n, E) per assessed epoch; nse, nse_free
    (n, E, s) the squared errors over the covariance's variance per assessed state (aided, and
    unaided against the mean-input solution); histories when asked for."""

    metrics: dict[str, np.ndarray]
    nees: np.ndarray | None
    nse: np.ndarray | None
    nse_free: np.ndarray | None
    histories: dict[str, np.ndarray] | None


def _model(profile: MissionProfile, rate_mode: bool) -> LinearIns:
    ins = profile.ins
    if ins.model == "two_axis":
        return two_axis_model(ins.gravity, ins.earth_radius, ins.latitude, rate_mode)
    return single_axis_model(ins.gravity, ins.earth_radius, rate_mode)


def _steps(model: LinearIns, t: np.ndarray, psd: float) -> tuple[list[Step], np.ndarray]:
    dt = np.diff(t)
    lengths = [dt[0]] + ([dt[-1]] if abs(dt[-1] - dt[0]) > 1e-12 * dt[0] else [])
    which = np.zeros(dt.size, dtype=np.int64)
    if len(lengths) == 2:
        which[-1] = 1
    return [discretise(model, float(L), psd, N_MOMENTS) for L in lengths], which


def _prior_rows(profile: MissionProfile, model: LinearIns) -> list[tuple[int, float, object]]:
    """(state, sign, parameter) of the initial tilt and accelerometer bias per channel: in
    two_axis psi_E and b_N belong to the north channel (v_N' = g psi_E + b_N), -psi_N and b_E
    to the east channel (v_E' = -g psi_N + b_E)."""
    ins = profile.ins
    if len(model.channels) == 1:
        return [(2, 1.0, ins.initial_tilt), (3, 1.0, ins.accelerometer_bias)]
    return [(5, 1.0, ins.initial_tilt), (4, -1.0, ins.initial_tilt_east),
            (7, 1.0, ins.accelerometer_bias), (8, 1.0, ins.accelerometer_bias_east)]


def _mean_sd(p: object) -> tuple[float, float]:
    return p.mean_sd() if isinstance(p, Dist) else (float(p), 0.0)


def plan(profile: MissionProfile, t: np.ndarray, gyro_run: GyroRun) -> NavPlan:
    """The models, the steps and, with aiding, the filter and its covariance history."""
    ins = profile.ins
    rate_mode = profile.gyro.mode == "rate"
    model = _model(profile, rate_mode)
    model_cv = _model(profile, True)
    psd = ins.accelerometer_noise**2
    steps, which = _steps(model, t, psd)
    steps_cv, _ = _steps(model_cv, t, psd)
    rank = noise_factor(steps[0].Qd, 0).shape[1] if psd > 0 else 0
    roots = [noise_factor(st.Qd, rank) for st in steps]
    base = dict(model=model, model_cv=model_cv, steps=steps, steps_cv=steps_cv, which=which, t=t,
                mount=ins.gyro_x_axis, roots=roots)
    empty = np.zeros(0, dtype=np.int64)
    if ins.aiding is None:
        return NavPlan(**base, design=None, cov=None, params=(), param_mean=np.zeros(0), assess=empty,
                       nees_states=empty)

    # the gyro's output at the mean inputs and its secant slopes over mean -/+ sd
    dists = profile.dispersed()
    mean = {d.path: d.mean_sd()[0] for d in dists}
    carried = [d for d in dists if not d.path.startswith("ins.") and d.mean_sd()[1] > 0]
    rows = [dict(mean)]
    span = []
    for d in carried:
        m, sd = d.mean_sd()
        lo, hi = m - sd, m + sd
        if d.prob_below(lo) <= 0.0:  # the lower point is outside the support: a forward secant
            lo = m
        rows += [{**mean, d.path: lo}, {**mean, d.path: hi}]
        span.append(hi - lo)
    values = {k: np.array([r[k] for r in rows]) for k in mean}
    w_out, w_mom = gyro_run(SampleSet(index=np.zeros(len(rows), dtype=np.int64), values=values))
    nc = len(model.channels)
    u_mom = gyro_inputs(w_mom, nc, ins.gyro_x_axis)
    u0 = gyro_inputs(w_out[:, :1], nc, ins.gyro_x_axis)[:, 0]  # (rows, n_u) at t = 0
    n_p = len(carried)
    sl = np.array(span)[:, None, None, None] if n_p else np.ones((0, 1, 1, 1))
    shapes = (u_mom[2::2] - u_mom[1::2]) / sl
    s0 = (u0[2::2] - u0[1::2]) / sl[:, :, 0, 0]

    # prior of the augmented state: the tilts and biases from their distributions, the
    # carried inputs' deviations; a displacement gyro in steady start is aligned to its
    # error at t = 0, so psi starts at the tilt less the error (a cross-covariance with dp)
    d = model.dim
    D = d + n_p
    x0 = np.zeros(D)
    P0 = np.zeros((D, D))
    for state, sign, par in _prior_rows(profile, model):
        m, sd = _mean_sd(par)
        x0[state] = sign * m
        P0[state, state] = sd * sd
    var_p = np.array([dd.mean_sd()[1] ** 2 for dd in carried])
    A = np.zeros((D, n_p))
    A[d:, :] = np.eye(n_p)
    if profile.motion.start == "steady" and not rate_mode:
        x0[list(model.psi)] -= u0[0]
        A[list(model.psi), :] -= s0.T
    P0 += A @ np.diag(var_p) @ A.T if n_p else 0.0

    fixes = _fixes(profile, model, t)
    design = augmented_design(model, steps, which, u_mom[0], shapes, x0, P0, fixes)
    cov = covariance(design)
    sched = fixes[0].epochs
    assess = np.flatnonzero(sched)
    nav = [*model.pos, *model.vel, *model.psi]
    keep = [s for s in nav if np.all(cov.P[assess, s, s] > 0)] if assess.size else []
    # with nothing dispersed that the fixes observe there is no error to assess: no NEES
    states = np.array(keep, dtype=np.int64)
    return NavPlan(**base, design=design, cov=cov, params=tuple(dd.path for dd in carried),
                   param_mean=np.array([dd.mean_sd()[0] for dd in carried]), assess=assess,
                   nees_states=states,
                   nees_bounds=nees_bounds(states.size, profile.run.samples, NEES_CONFIDENCE) if keep else None)


def _fixes(profile: MissionProfile, model: LinearIns, t: np.ndarray) -> tuple[Fix, ...]:
    aid = profile.ins.aiding
    out = []
    for name, spec, rows in (("position", aid.position_fix, model.pos), ("velocity", aid.velocity_fix, model.vel)):
        if spec is None:
            continue
        q = t / spec.every
        sched = (np.abs(q - np.round(q)) <= 1e-9 * np.maximum(1.0, q)) & (t > 0)
        out_ = np.zeros_like(sched)
        for a, b in aid.outages:
            out_ |= (t >= a - 1e-9) & (t <= b + 1e-9)
        out.append(Fix(name, tuple(rows), spec.sigma, sched, sched & ~out_))
    return tuple(out)


def bytes_per_step(p: NavPlan) -> int:
    """Memory a block holds per sample and output step (engine histories of both tiers,
    inputs, noise, truth and estimate) [bytes], for sizing blocks."""
    D = p.design.dim if p.design is not None else 0
    return 400 + 16 * p.model.dim + 8 * D + 8 * p.roots[0].shape[1]


def _draws(profile: MissionProfile, samples: SampleSet, p: NavPlan) -> tuple[np.ndarray | None, list[np.ndarray]]:
    """Accelerometer noise (K, n, r) and, per fix kind, (n, n_scheduled, m) standard normals."""
    n = len(samples)
    K = p.which.size
    r = p.roots[0].shape[1]
    fixes = p.design.fixes if p.design is not None else ()
    acc = np.empty((K, n, r)) if r else None
    fz = [np.empty((n, int(f.epochs.sum()), len(f.rows))) for f in fixes]
    for row, i in enumerate(samples.index):
        rng = np.random.default_rng(np.random.SeedSequence(profile.run.seed, spawn_key=(int(i), 2)))
        if acc is not None:
            acc[:, row] = rng.standard_normal((K, r))
        for z in fz:
            z[row] = rng.standard_normal(z.shape[1:])
    return acc, fz


def fly(profile: MissionProfile, samples: SampleSet, p: NavPlan, w_out: np.ndarray, w_mom: np.ndarray,
        cv_mom: np.ndarray, keep: bool = False) -> NavBlock:
    """Every sample of the block through the platform (and the filter): metrics per sample.

    w_out (n, K + 1), w_mom (n, K, N_MOMENTS): the oscillogyro's indicated error at the
    output times and its moments per interval; cv_mom the same moments for the conventional
    gyro's drift, which flies the same platform unaided for the contrast."""
    n = len(samples)
    model = p.model
    nc = len(model.channels)
    u = gyro_inputs(w_mom.transpose(1, 0, 2), nc, p.mount)  # time first: (K, n, n_mom, n_u)
    u_out = gyro_inputs(w_out.T[..., None], nc, p.mount)[..., 0, :]
    x0 = np.zeros((n, model.dim))
    for state, sign, par in _prior_rows(profile, model):
        x0[:, state] = sign * samples.get(par)
    x0_cv = x0.copy()
    if profile.motion.start == "steady" and profile.gyro.mode == "displacement":
        x0[:, list(model.psi)] -= u_out[0]
    acc, fz = _draws(profile, samples, p)
    metrics, x = fly_truth(model, p.steps, p.which, x0, u, u_out, acc, p.roots)
    m_cv, _ = fly_truth(p.model_cv, p.steps_cv, p.which, x0_cv, gyro_inputs(cv_mom.transpose(1, 0, 2), nc, p.mount),
                        None, acc, p.roots, "conventional")
    metrics.update({k: v for k, v in m_cv.items() if not k.endswith(model.channels)})
    hist = {"t": p.t, "x": x.transpose(1, 0, 2), "u_out": u_out.transpose(1, 0, 2)} if keep else None
    if p.design is None:
        return NavBlock(metrics, None, None, None, hist)
    dp = np.stack([samples.values[k] for k in p.params], axis=1) - p.param_mean if p.params else np.zeros((n, 0))
    m_aid, nees, nse, nse_free, xhat = _fly_filter(p, x, dp, fz, keep)
    metrics.update(m_aid)
    if hist is not None:
        hist["xhat"] = xhat.transpose(1, 0, 2)
    return NavBlock(metrics, nees, nse, nse_free, hist)


def fly_truth(model: LinearIns, steps: list[Step], which: np.ndarray, x0: np.ndarray, u: np.ndarray,
              u_out: np.ndarray | None = None, acc: np.ndarray | None = None, roots: list[np.ndarray] | None = None,
              prefix: str = "ins") -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The platform's error states over the mission and their peaks over the output times
    (horizontal magnitudes, and per channel where there are two).

    steps, which : the distinct steps and the step of each of the K intervals;  x0 : (n, d);
    u : (K, n, n_mom, n_u) the gyro's input moments per interval;  u_out : (K + 1, n, n_u)
    its indicated error at the output times (a displacement gyro's offset of the tilt);
    acc : (K, n, r) standard normals for the accelerometer noise, roots[j] (d, r) its
    factor on step j.  Returns the metrics (named prefix.*) and the states (K + 1, n, d),
    time first (each step then reads and writes contiguous memory)."""
    n, d = x0.shape
    K = which.size
    pos, vel = list(model.pos), list(model.vel)
    phi_t = [s.Phi.T.copy() for s in steps]
    gam = [s.Gam.transpose(0, 2, 1).reshape(-1, d) for s in steps]  # (n_mom * n_u, d)
    noise_t = [r.T.copy() for r in roots] if acc is not None else None
    uf = u.reshape(K, n, -1)
    x = np.empty((K + 1, n, d))
    x[0] = x0
    for k in range(K):
        j = which[k]
        xk = np.matmul(x[k], phi_t[j], out=x[k + 1])
        xk += uf[k] @ gam[j]
        if acc is not None:
            xk += acc[k] @ noise_t[j]
    tilt = x @ model.tilt.T
    if u_out is not None:
        tilt += u_out @ model.tilt_gyro.T
    r, v = x[:, :, pos], x[:, :, vel]
    out = {
        f"{prefix}.tilt_peak": np.sqrt(np.max(np.sum(tilt * tilt, axis=2), axis=0)),
        f"{prefix}.velocity_error_peak": np.sqrt(np.max(np.sum(v * v, axis=2), axis=0)),
        f"{prefix}.position_error_peak": np.sqrt(np.max(np.sum(r * r, axis=2), axis=0)),
        f"{prefix}.position_error_final": np.sqrt(np.sum(r[-1] ** 2, axis=1)),
    }
    if len(model.channels) == 2:
        for c, name in enumerate(model.channels):
            out[f"{prefix}.velocity_error_peak_{name}"] = np.max(np.abs(v[:, :, c]), axis=0)
            out[f"{prefix}.position_error_peak_{name}"] = np.max(np.abs(r[:, :, c]), axis=0)
            out[f"{prefix}.position_error_final_{name}"] = np.abs(r[-1, :, c])
    return out, x


def _fly_filter(p: NavPlan, x_truth: np.ndarray, dp: np.ndarray, fz: list[np.ndarray], keep: bool):
    """The filter's estimate of every sample (vectorised over samples: the gain is shared),
    the aided error (truth less estimate) and the consistency statistics at the assessed
    epochs: NEES, and the squared errors over the variances, aided and unaided (the
    unaided estimate, the prediction without fixes, is the mean-input solution: the same
    for every sample)."""
    design, cov, model = p.design, p.cov, p.model
    K1, n, d = x_truth.shape
    pos = list(model.pos)
    st = p.nees_states
    draw = [np.cumsum(f.epochs) - 1 for f in design.fixes]  # each epoch's row of the draws
    phi_t = design.Phi.transpose(0, 2, 1).copy()
    xh = np.empty((K1, n, design.dim))
    xh[0] = design.x0
    free = np.empty((K1, design.dim))
    free[0] = design.x0
    for k in range(1, K1):
        free[k] = phi_t[k - 1].T @ free[k - 1] + design.c[k - 1]
        xk = np.matmul(xh[k - 1], phi_t[k - 1], out=xh[k])
        xk += design.c[k - 1]
        if k in cov.gains:
            gain, H = cov.gains[k]
            z = [x_truth[k][:, list(f.rows)] + f.sigma * fzf[:, row[k]]
                 for f, fzf, row in zip(design.fixes, fz, draw, strict=True) if f.taken[k]]
            xk += (np.concatenate(z, axis=1) - xk @ H.T) @ gain.T
    e_pos = x_truth[:, :, pos] - xh[:, :, pos]
    out = {
        "nav.aided_position_error_peak": np.sqrt(np.max(np.sum(e_pos * e_pos, axis=2), axis=0)),
        "nav.aided_position_error_final": np.sqrt(np.sum(e_pos[-1] ** 2, axis=1)),
    }
    if len(model.channels) == 2:
        for c, name in enumerate(model.channels):
            out[f"nav.aided_position_error_peak_{name}"] = np.max(np.abs(e_pos[:, :, c]), axis=0)
            out[f"nav.aided_position_error_final_{name}"] = np.abs(e_pos[-1, :, c])
    nees = nse = nse_free = None
    if st.size:
        ep = p.assess
        truth = np.concatenate([x_truth[ep].transpose(1, 0, 2),
                                np.broadcast_to(dp[:, None, :], (n, ep.size, dp.shape[1]))], axis=2)
        P_a = cov.P[ep][:, st[:, None], st[None, :]]
        err = truth[:, :, st] - xh[ep].transpose(1, 0, 2)[:, :, st]
        nees = np.einsum("nei,eij,nej->ne", err, np.linalg.inv(P_a), err)
        nse = err * err / np.diagonal(P_a, axis1=1, axis2=2)
        var_free = np.diagonal(cov.P_free[ep][:, st[:, None], st[None, :]], axis1=1, axis2=2)
        err_free = truth[:, :, st] - free[ep][:, st]
        with np.errstate(divide="ignore", invalid="ignore"):
            nse_free = np.where(var_free > 0, err_free * err_free / var_free, np.nan)
        out["nav.nees_mean"] = nees.mean(axis=1)
    return out, nees, nse, nse_free, (xh if keep else None)


def consistency(p: NavPlan, nees: np.ndarray, nse: np.ndarray, nse_free: np.ndarray) -> dict:
    """The filter's consistency over the whole run, for summary.json.

    NEES: its ensemble mean at each assessed epoch and over all of them, against the
    two-sided NEES_CONFIDENCE bounds of one epoch's ensemble mean, chi^2(N s) / N (the mean over
    epochs of correlated epochs spreads less, so the bounds are conservative for it). Per
    state: the Monte-Carlo RMS error over the covariance's sigma, aided and unaided (1 for a
    consistent filter; above 1 an optimistic one)."""
    N, _, s = nse.shape
    lo, hi = nees_bounds(s, N, NEES_CONFIDENCE)
    per_epoch = nees.mean(axis=0)
    mean = float(per_epoch.mean())
    names = [p.model.names[i] for i in p.nees_states]

    def ratio(a: np.ndarray) -> dict:
        a = a.reshape(-1, s)
        fin = np.isfinite(a)
        cnt = fin.sum(axis=0)
        tot = np.where(fin, a, 0.0).sum(axis=0)
        return {nm: (float(np.sqrt(t / c)) if c else None) for nm, t, c in zip(names, tot, cnt, strict=True)}

    return {
        "assessed": True,
        "states": names,
        "dof": s,
        "samples": N,
        "epochs": int(per_epoch.size),
        "confidence": NEES_CONFIDENCE,
        "nees_mean": mean,
        "nees_bounds": [lo, hi],
        "epochs_inside_bounds": float(np.mean((per_epoch >= lo) & (per_epoch <= hi))),
        "consistent": bool(lo <= mean <= hi),
        "mc_rms_over_sigma": ratio(nse),
        "unaided_mc_rms_over_sigma": ratio(nse_free),
        "filter": {"states": list(p.model.names) + [f"d[{k}]" for k in p.params],
                   "process_noise": "accelerometer velocity random walk (Van Loan); the gyro's "
                                    "dispersed inputs are random-constant states, prior from their distributions"},
    }
