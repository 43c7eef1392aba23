"""The navigation layer of a run: the platform error model (ins.linear) driven by the gyro
tier's output, and Kalman aiding (ins.kalman), for a block of samples at once.

`plan` is made once per run (the filter's covariance and gain are shared by every sample);
`fly` takes one block of samples' gyro outputs through it. Sample i's measurement and
accelerometer noise come from its own stream, SeedSequence(seed, spawn_key=(i, 2)), drawn
for every scheduled fix (also those an outage drops), so no sample's numbers depend on the
block it is in or on another fix's schedule.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize, stats
from scipy.stats import qmc

from oscbudget import streams
from oscbudget.config.profile import fix_epochs
from oscbudget.config.schema import Dist, MissionProfile, Param
from oscbudget.engine.analytic import N_LIN_MOMENTS
from oscbudget.ins import errors as gyro_errors
from oscbudget.ins import kernel
from oscbudget.ins.kalman import Covariance, FilterDesign, Fix, augmented_design, covariance, nees_bounds
from oscbudget.ins.linear import (
    EARTH_RATE,
    LinearIns,
    Step,
    discretise,
    gyro_inputs,
    noise_factor,
    single_axis_model,
    two_axis_model,
    van_loan,
)
from oscbudget.metrics import engine_metric_names
from oscbudget.sampling import SampleSet

#: moments of the gyro's output per output interval the platform step takes (m_0 .. m_4)
N_MOMENTS = N_LIN_MOMENTS
#: confidence of the NEES bounds
NEES_CONFIDENCE = 0.95
#: how far the mean NEES may lie from the number of assessed states, relatively, before the
#: filter is inconsistent: its sigma right to about 5 %. A filter whose model of the gyro comes
#: from a pilot ensemble (pilot_model) is right to a few per cent, and a test of exactness would
#: fail it at enough samples (transport-aided: 3 % at 1,000, p = 0.003)
NEES_TOLERANCE = 0.10
#: check_sums' entries the run keeps the largest of over its samples, not the sum
LARGEST = ("nees_avg_max",)
#: the filter's pilot ensemble (pilot_model): its components down to this fraction of the
#: largest's variance (the Gram matrix's rounding is near 1e-16), at most this many, and the
#: ensemble's size and memory
PILOT_RANK_RTOL = 1e-13
PILOT_COMPONENTS = 24
PILOT_MIN, PILOT_MAX = 64, 512
PILOT_BYTES = 200e6


@dataclass(frozen=True)
class NavPlan:
    """What every block shares: the models and steps, the filter and its covariance.

    t : (K + 1,) output times;  which : (K,) the step of each interval;  roots : per step,
    the square root (d, r) of its accelerometer-noise covariance (r = its rank: 4 of the 9
    two-axis states are driven, position and velocity);  components : how many principal
    components of the gyro's error the filter carries as random constants (pilot_model);
    pilot : what its pilot ensemble was and kept;  gyro_model : the filter's model of the
    gyro's input moments, (mean (K, n_mom, n_u), components (n_c, K, n_mom, n_u));  assess :
    output indices where consistency is assessed (the fix schedule from the first fix on,
    outages included);  nees_states : indices into the augmented state that NEES uses;
    seed : the run's, for each sample's noise (streams.navigation_noise);  priors, priors_cv :
    (state, coefficient, parameter) of the drawn tilts, biases and the gyro's constant error
    terms in each model;  aligned : the platform starts aligned to a displacement gyro's
    error (steady start, open loop);  sources : (name, coefficient, its RMS, rank) of each
    noise source the truth draws, in the order of roots' columns;  roots_cv : the
    accelerometer noise's factor on the conventional contrast's states;  errors : where the
    gyro's error terms sit (ins.errors), None without gyro.errors;  markov_start : the
    Gauss-Markov states' stationary sigma (a Param), drawn at t = 0;  quantum : the reading's
    angle quantum [rad];  accel : per channel (the weights of a_x, a_y in its horizontal
    force, its scale factor, its misalignment), empty without them;  accel_B : per step the
    state increment per unit of each accelerometer error moment (M, d), M = n_mom n_c;
    accel_names : the filter's accelerometer constants (they follow the gyro's components).
    With these the flight (fly) needs nothing more of the profile."""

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
    filter_arrays: kernel.Filter | None
    components: int
    pilot: dict
    assess: np.ndarray
    nees_states: np.ndarray
    seed: int
    priors: tuple[tuple[int, float, Param], ...]
    priors_cv: tuple[tuple[int, float, Param], ...]
    aligned: bool
    sources: tuple[tuple[str, Param, float, int], ...] = ()
    roots_cv: list[np.ndarray] | None = None
    errors: gyro_errors.ErrorStates | None = None
    markov_start: Param = 0.0
    quantum: float = 0.0
    accel: tuple[tuple[np.ndarray, Param, Param], ...] = ()
    accel_B: list[np.ndarray] | None = None
    accel_names: tuple[str, ...] = ()
    gyro_model: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class NavBlock:
    """One block's results: metrics (n,) each; nees (n, E) per assessed epoch; nse, nse_free
    (n, E, s) the squared errors over the covariance's variance per assessed state (aided, and
    unaided against the mean-input solution); histories when asked for; reading, when asked
    for, the gyro's indicated angle per carried case axis at the output times (n, K + 1,
    n_axes, 2): [..., 0] the error terms' alone, with the quantisation, as a static test
    reads them; [..., 1] with the tier's error in the mission added."""

    metrics: dict[str, np.ndarray]
    nees: np.ndarray | None
    nse: np.ndarray | None
    nse_free: np.ndarray | None
    histories: dict[str, np.ndarray | None] | None
    reading: np.ndarray | None = None


def _model(profile: MissionProfile, rate_mode: bool) -> LinearIns:
    ins = profile.ins
    if ins.model == "two_axis":
        return two_axis_model(ins.gravity, ins.earth_radius, ins.latitude, rate_mode)
    return single_axis_model(ins.gravity, ins.earth_radius, rate_mode)


def _with_errors(profile: MissionProfile, model: LinearIns,
                 rate_mode: bool) -> tuple[LinearIns, gyro_errors.ErrorStates | None, list[tuple[str, Param, np.ndarray]]]:
    """The model with the gyro's error states, and each noise source's (name, coefficient,
    unit intensity)."""
    e = profile.gyro.errors
    if e is None:
        return model, None, []
    walk = isinstance(e.rrw, Dist) or e.rrw > 0
    tau = e.correlation_time if (isinstance(e.bias_instability, Dist) or e.bias_instability > 0) else 0.0
    aug, states = gyro_errors.augment(model, rate_mode, profile.ins.gyro_x_axis, e.axes, tau, walk)
    return aug, states, [(name, c, gyro_errors.unit_intensity(aug, states, name, rate_mode, profile.ins.gyro_x_axis))
                         for name, c in e.noises.items()]


def _accelerometers(profile: MissionProfile, model: LinearIns) -> tuple[tuple[np.ndarray, Param, Param], ...]:
    """Per channel: the weights of a_x and a_y in the force along its accelerometer (the
    single channel's along the case's X axis; two_axis north and east as the case is
    mounted), its scale factor and its tilt toward the vertical; empty without either."""
    ins = profile.ins
    if not ins.accelerometer_terms:
        return ()
    if len(model.channels) == 1:
        return ((np.array([1.0, 0.0]), ins.accelerometer_scale_factor, ins.accelerometer_misalignment),)
    M = gyro_errors.axis_map(2, ins.gyro_x_axis, ("x", "y"))  # (north, east) = M (x, y), a rotation
    return ((M[0], ins.accelerometer_scale_factor, ins.accelerometer_misalignment),
            (M[1], ins.accelerometer_scale_factor_east, ins.accelerometer_misalignment_east))


def _accel_maps(model: LinearIns, steps: list[Step], n_c: int) -> list[np.ndarray]:
    """Per step F^n G_a (n_mom, d, n_c): how a unit accelerometer error moment on each
    channel's velocity moves the state (Step.Gam's rule)."""
    maps = []
    Ga = np.zeros((model.dim, n_c))
    for c in range(n_c):
        Ga[model.vel[c], c] = 1.0
    for _ in steps:
        gam = np.empty((N_MOMENTS, model.dim, n_c))
        g = Ga
        for n in range(N_MOMENTS):
            gam[n] = g
            g = model.F @ g
        maps.append(gam)
    return maps


def accel_moments(accel: tuple[tuple[np.ndarray, Param, Param], ...], samples: SampleSet | None,
                  force: np.ndarray) -> np.ndarray:
    """The accelerometers' error moments per interval: scale factor times the horizontal
    force along each, plus misalignment times the vertical force.

    Parameters
    ----------
    accel : tuple
        NavPlan.accel.
    samples : SampleSet or None
        The drawn samples (None: every term at its mean).
    force : numpy.ndarray
        mission.force_moments (rows, K, n_mom, 3) [m/s^2 s^(n+1)].

    Returns
    -------
    numpy.ndarray
        (n or rows, K, n_mom, n_c) [m/s^2 s^(n+1)].
    """
    def value(p: Param) -> np.ndarray:
        return (samples.get(p) if samples is not None else np.array([_mean_sd(p)[0]]))[:, None, None]

    chans = [value(sf) * (force[..., :2] @ w) + value(mis) * force[..., 2] for w, sf, mis in accel]
    return np.stack(chans, axis=-1)


def _accel_filter(accel: tuple[tuple[np.ndarray, Param, Param], ...], force: np.ndarray,
                  gam: list[np.ndarray]) -> tuple[tuple[list[np.ndarray], np.ndarray, np.ndarray], tuple[str, ...]]:
    """The filter's model of the accelerometer errors: the mean input, and a unit random
    constant for each dispersed scale factor and misalignment with its sd times the
    nominal mission's force as its shape."""
    nominal = accel_moments(accel, None, force)[0]
    shapes, names = [], []
    for c, (w, sf, mis) in enumerate(accel):
        for name, p, f in (("scale_factor", sf, force[0, ..., :2] @ w), ("misalignment", mis, force[0, ..., 2])):
            sd = _mean_sd(p)[1]
            if sd > 0:
                s = np.zeros(nominal.shape)
                s[..., c] = sd * f
                shapes.append(s)
                names.append(f"accelerometer_{name}_{c}")
    return (gam, nominal, np.array(shapes).reshape(len(shapes), *nominal.shape)), tuple(names)


def _rms(p: Param) -> float:
    m, sd = _mean_sd(p)
    return float(np.hypot(m, sd))


def _steps(model: LinearIns, t: np.ndarray, psd: float,
           sources: list[tuple[str, Param, np.ndarray]] | None = None) -> tuple[list[Step], np.ndarray, list[list[np.ndarray]]]:
    """The steps (their Qd the sum of every source's) and each step's Qd per gyro source."""
    dt = np.diff(t)
    lengths = [dt[0]] + ([dt[-1]] if abs(dt[-1] - dt[0]) > 1e-12 * dt[0] else [])
    which = np.zeros(dt.size, dtype=np.int64)
    if len(lengths) == 2:
        which[-1] = 1
    steps, per = [], []
    for L in lengths:
        st = discretise(model, float(L), psd, N_MOMENTS)
        qd = [van_loan(model.F, _rms(c) ** 2 * unit, float(L)) for _, c, unit in sources or ()]
        steps.append(dataclasses.replace(st, Qd=st.Qd + sum(qd, np.zeros_like(st.Qd))))
        per.append(qd)
    return steps, which, per


def _prior_rows(profile: MissionProfile, model: LinearIns,
                states: gyro_errors.ErrorStates | None = None) -> list[tuple[int, float, Param]]:
    """(state, coefficient, parameter) of the initial tilt and accelerometer bias per
    channel and, with gyro.errors, of each axis's constant error: in two_axis psi_E and b_N
    belong to the north channel (v_N' = g psi_E + b_N), -psi_N and b_E to the east channel
    (v_E' = -g psi_N + b_E). A state's value is the sum of its rows'."""
    ins = profile.ins
    if len(model.channels) == 1:
        rows = [(2, 1.0, ins.initial_tilt), (3, 1.0, ins.accelerometer_bias)]
    else:
        rows = [(5, 1.0, ins.initial_tilt), (4, -1.0, ins.initial_tilt_east),
                (7, 1.0, ins.accelerometer_bias), (8, 1.0, ins.accelerometer_bias_east)]
    return rows + (_constant_rows(profile, states) if states is not None else [])


def _constant_rows(profile: MissionProfile, states: gyro_errors.ErrorStates) -> list[tuple[int, float, Param]]:
    """Each axis's constant drift: bias + turn-on bias + (scale factor + asymmetry sign w) w
    + its misalignments times the cross rates, w the platform's steady rate about the case
    axes (Earth rate on a two_axis platform; none on the single_axis one, which does not
    turn)."""
    e = profile.gyro.errors
    assert e is not None
    ins = profile.ins
    rate = (gyro_errors.platform_rates(ins.latitude, ins.gyro_x_axis, EARTH_RATE) if ins.model == "two_axis"
            else {"x": 0.0, "y": 0.0, "z": 0.0})
    rows: list[tuple[int, float, Param]] = []
    for j, (ax, c) in enumerate(zip(e.axes, states.const, strict=True)):
        other = "y" if ax == "x" else "x"
        w = rate[ax]
        rows += [(c, 1.0, e.bias[j]), (c, 1.0, e.turn_on_bias[j]), (c, w, e.scale_factor[j]),
                 (c, abs(w), e.scale_factor_asymmetry[j]), (c, rate[other], e.misalignment[2 * j]),
                 (c, rate["z"], e.misalignment[2 * j + 1])]
    return rows


def _mean_sd(p: Param) -> tuple[float, float]:
    return p.mean_sd() if isinstance(p, Dist) else (float(p), 0.0)


def plan(profile: MissionProfile, t: np.ndarray, pilot_output: tuple[np.ndarray, np.ndarray] | None,
         force: np.ndarray | None = None) -> NavPlan:
    """The models, the steps and, with aiding, the filter and its covariance history.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    t : numpy.ndarray
        The output times (K + 1,) [s].
    pilot_output : (numpy.ndarray, numpy.ndarray) or None
        The gyro's output for pilot_samples (W at t, its moments per interval), which the
        filter's model of the gyro is drawn from; needed with aiding only [rad, rad/s].
    force : numpy.ndarray, optional
        The nominal mission's force moments (mission.force_moments, one row), the filter's
        model of the accelerometers' errors; needed with their scale factor or misalignment
        and aiding [m/s^2 s^(n+1)].

    Returns
    -------
    NavPlan
    """
    ins = profile.ins
    rate_mode = profile.drift_output
    model, err, sources = _with_errors(profile, _model(profile, rate_mode), rate_mode)
    model_cv = _model(profile, True)
    psd = ins.accelerometer_noise**2
    steps, which, per_source = _steps(model, t, psd, sources)
    steps_cv, _, _ = _steps(model_cv, t, psd)
    roots, roots_cv, drawn = _roots(steps_cv, per_source, sources, model.dim)
    e = profile.gyro.errors
    accel = _accelerometers(profile, model)
    gam_a = _accel_maps(model, steps, len(model.channels)) if accel else []
    accel_B = [g.transpose(0, 2, 1).reshape(-1, model.dim) for g in gam_a] if accel else None
    base: dict[str, Any] = dict(model=model, model_cv=model_cv, steps=steps, steps_cv=steps_cv, which=which, t=t,
                                mount=ins.gyro_x_axis, roots=roots, seed=profile.run.seed,
                                priors=tuple(_prior_rows(profile, model, err)),
                                priors_cv=tuple(_prior_rows(profile, model_cv)),
                                aligned=profile.motion.start == "steady" and not profile.drift_output,
                                sources=drawn, roots_cv=roots_cv, errors=err,
                                markov_start=e.bias_instability if e is not None and err and err.markov else 0.0,
                                quantum=e.quantisation if e is not None else 0.0, accel=accel, accel_B=accel_B)
    empty = np.zeros(0, dtype=np.int64)
    if ins.aiding is None:
        return NavPlan(**base, design=None, cov=None, filter_arrays=None, components=0, pilot={},
                       assess=empty, nees_states=empty)

    if pilot_output is None:
        raise ValueError("an aided plan needs the gyro's output for the pilot ensemble (pilot_samples)")
    u_mean, u0_mean, shapes, s0, pilot = pilot_model(profile, model, t, *pilot_output)
    a_model: tuple[list[np.ndarray], np.ndarray, np.ndarray] | None = None
    a_names: tuple[str, ...] = ()
    if accel:
        if force is None:
            raise ValueError("an aided plan with accelerometer scale factor or misalignment needs the force's moments")
        a_model, a_names = _accel_filter(accel, force, gam_a)
        base["accel_names"] = a_names
    n_g = shapes.shape[0]
    n_p = n_g + len(a_names)
    s0 = np.concatenate([s0, np.zeros((len(a_names), s0.shape[1]))])

    x0, P0 = _prior(profile, base, n_p, u0_mean, s0)
    fixes = _fixes(profile, model, t)
    design = augmented_design(model, steps, which, u_mean, shapes, x0, P0, fixes, a_model)
    cov = covariance(design)
    sched = fixes[0].epochs
    assess = np.flatnonzero(sched)
    nav = [*model.pos, *model.vel, *model.psi]
    keep = [s for s in nav if np.all(cov.P[assess, s, s] > 0)] if assess.size else []
    # with nothing dispersed that the fixes observe there is no error to assess: no NEES
    states = np.array(keep, dtype=np.int64)
    return NavPlan(**base, design=design, cov=cov, filter_arrays=_filter_arrays(design, cov, assess, states),
                   components=n_p, pilot=pilot, assess=assess, nees_states=states, gyro_model=(u_mean, shapes))


def _prior(profile: MissionProfile, base: dict[str, Any], n_p: int, u0_mean: np.ndarray,
           s0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The prior of the filter's augmented state: the tilts, biases and the gyro's constant
    error terms from their distributions, the Gauss-Markov states stationary, the carried
    constants with unit variance; a displacement gyro read open loop in steady start is
    aligned to its error at t = 0, so psi starts at the tilt less the error (a
    cross-covariance with the gyro's components)."""
    model, err = base["model"], base["errors"]
    d = model.dim
    D = d + n_p
    x0 = np.zeros(D)
    P0 = np.zeros((D, D))
    for state, sign, par in base["priors"]:
        m, sd = _mean_sd(par)
        x0[state] += sign * m
        P0[state, state] += sign * sign * sd * sd
    for g in err.markov if err is not None else ():
        P0[g, g] += _rms(base["markov_start"]) ** 2
    A = np.zeros((D, n_p))
    A[d:, :] = np.eye(n_p)
    if profile.motion.start == "steady" and not profile.drift_output:
        x0[list(model.psi)] -= u0_mean
        A[list(model.psi), :] -= s0.T
    P0 += A @ A.T if n_p else 0.0
    return x0, P0


def _roots(steps_cv: list[Step], per_source: list[list[np.ndarray]], sources: list[tuple[str, Param, np.ndarray]],
           d: int) -> tuple[list[np.ndarray], list[np.ndarray], tuple[tuple[str, Param, float, int], ...]]:
    """Per step the noise factor of every source side by side, the accelerometer's first
    (on the base states, where it alone acts; the gyro's error states follow), the
    accelerometer's alone for the contrast, and (name, coefficient, RMS, rank) per column
    group."""
    rank_a = noise_factor(steps_cv[0].Qd, 0).shape[1] if np.any(steps_cv[0].Qd) else 0
    ranks = [noise_factor(q, 0).shape[1] for q in per_source[0]]
    roots, roots_cv = [], []
    for k, st in enumerate(steps_cv):
        acc = noise_factor(st.Qd, rank_a)
        roots_cv.append(acc)
        full = [np.vstack([acc, np.zeros((d - acc.shape[0], rank_a))])]
        full += [noise_factor(q, r) for q, r in zip(per_source[k], ranks, strict=True)]
        roots.append(np.hstack(full))
    drawn: tuple[tuple[str, Param, float, int], ...] = (("accelerometer_noise", 1.0, 1.0, rank_a),) if rank_a else ()
    drawn += tuple((name, c, _rms(c), r) for (name, c, _), r in zip(sources, ranks, strict=True))
    return roots, roots_cv, drawn


def _carried(profile: MissionProfile) -> tuple[list[Dist], list[Dist]]:
    """The dispersed inputs, and those of them that drive the gyro (the filter's model): not
    the platform's, nor the gyro's error terms, which the platform takes as its own states."""
    dists = profile.dispersed()
    return dists, [d for d in dists if not d.path.startswith(("ins.", "gyro.errors.")) and d.mean_sd()[1] > 0]


def pilot_samples(profile: MissionProfile, t: np.ndarray) -> SampleSet:
    """The pilot ensemble the filter's model of the gyro is drawn from (pilot_model): a
    scrambled Sobol' sequence of the profile's own distributions, from its own stream
    (streams.pilot), the inputs that do not drive the gyro at their means; or, with nothing
    dispersed that drives the gyro, the one nominal gyro.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    t : numpy.ndarray
        The output times [s].

    Returns
    -------
    SampleSet
    """
    dists, carried = _carried(profile)
    if not carried:
        return SampleSet(index=np.zeros(1, dtype=np.int64), values={d.path: np.array([d.mean_sd()[0]]) for d in dists})
    m = pilot_size(t.size)
    rng = streams.pilot(profile.run.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        uni = qmc.Sobol(d=len(carried), scramble=True, seed=rng).random(m)
    values = {d.path: np.full(m, d.mean_sd()[0]) for d in dists}
    for j, d in enumerate(carried):
        values[d.path] = np.asarray(d.ppf(np.clip(uni[:, j], 2.0**-54, 1 - 2.0**-54)), dtype=float)
    return SampleSet(index=np.arange(m), values=values)


def pilot_model(profile: MissionProfile, model: LinearIns, t: np.ndarray, w_out: np.ndarray,
                w_mom: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
    """The filter's model of the gyro's error, by statistical linearisation over a pilot
    ensemble: its mean and its principal components.

    The gyro's error is a nonlinear function of the dispersed inputs: linear in x_c and z_c,
    but their products with the damping, the inertias, the spin rate, a segment's level or
    timing are not. A slope per input taken at the others' means (a secant) gives every input
    that multiplies x_c a zero slope when E[x_c] = 0, so its whole effect goes unmodelled.
    Instead the gyro tier runs on a pilot ensemble of the profile's own distributions (a
    scrambled Sobol' sequence from its own stream, SeedSequence(seed, spawn_key=(0, 3)), not
    the Monte-Carlo samples), and the filter carries the ensemble's mean error and its
    leading principal components: u = u_mean + sum_k c_k phi_k with the c_k uncorrelated, of
    unit variance. That matches the ensemble's first and second moments of the whole error
    history, products included, in all the directions the ensemble has (its numerical rank,
    PILOT_RANK_RTOL; at most PILOT_COMPONENTS, the smallest then left out).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    model : LinearIns
        The platform model.
    t : numpy.ndarray
        The output times (K + 1,) [s].
    w_out, w_mom : numpy.ndarray
        The gyro's output for pilot_samples: W at t (m, K + 1) and its moments per interval
        (m, K, n_mom), times platform_sign [rad s^k], complex.

    Returns
    -------
    u_mean : numpy.ndarray
        (K, n_mom, n_u) the mean input moments [rad s^k].
    u0_mean : numpy.ndarray
        (n_u,) the mean input at t = 0 [rad].
    shapes : numpy.ndarray
        (n_c, K, n_mom, n_u) per unit of each component [rad s^k].
    s0 : numpy.ndarray
        (n_c, n_u) each component at t = 0 [rad].
    summary : dict
        What the pilot was and kept, for summary.json.
    """
    _, carried = _carried(profile)
    m = w_out.shape[0]
    nc = len(model.channels)
    u_shape = (t.size - 1, N_MOMENTS, nc)
    if not carried:  # nothing dispersed drives the gyro: its error is known
        u = gyro_inputs(w_mom, nc, profile.ins.gyro_x_axis)[0]
        u0 = gyro_inputs(w_out[:, :1], nc, profile.ins.gyro_x_axis)[0, 0]
        return u, u0, np.zeros((0, *u_shape)), np.zeros((0, nc)), {"samples": 0, "components": 0}
    u_mom = gyro_inputs(w_mom, nc, profile.ins.gyro_x_axis)  # (m, K, n_mom, n_u)
    u0 = gyro_inputs(w_out[:, :1], nc, profile.ins.gyro_x_axis)[:, 0]  # (m, n_u)
    X = np.concatenate([u0, u_mom.reshape(m, -1)], axis=1)
    mean = X.mean(axis=0)
    dev = X - mean
    gram = dev @ dev.T / (m - 1)
    lam, vec = np.linalg.eigh(gram)
    lam, vec = lam[::-1], vec[:, ::-1]
    total = max(float(lam.sum()), 0.0)
    # every component above the Gram matrix's rounding: a small share of the variance can be
    # a drift that lasts (z_c's, against x_c's transient) and matter most to the platform
    keep = int(min(PILOT_COMPONENTS, np.sum(lam > PILOT_RANK_RTOL * lam[0]))) if total > 0 else 0
    comp = (dev.T @ vec[:, :keep]).T / np.sqrt(m - 1)  # (keep, P): each of unit coefficient variance
    kept = float(lam[:keep].sum() / total) if total > 0 else 1.0
    summary = {"samples": m, "design": "sobol", "inputs": [d.path for d in carried], "components": keep,
               "variance_kept": kept}
    return (mean[nc:].reshape(u_shape), mean[:nc], comp[:, nc:].reshape(keep, *u_shape), comp[:, :nc], summary)


def pilot_size(n_times: int) -> int:
    """The pilot ensemble's size: a power of 2 (the Sobol' sequence's balance) within
    PILOT_MIN..PILOT_MAX whose histories fit in PILOT_BYTES.

    Parameters
    ----------
    n_times : int
        The output times [-].

    Returns
    -------
    int
        [-].
    """
    per = n_times * (16 + 2 * 16 * N_MOMENTS + 24)
    m = 2 ** int(np.floor(np.log2(max(PILOT_BYTES / per, 1.0))))
    return int(min(PILOT_MAX, max(PILOT_MIN, m)))


def _fixes(profile: MissionProfile, model: LinearIns, t: np.ndarray) -> tuple[Fix, ...]:
    aid = profile.ins.aiding
    if aid is None:
        return ()
    out = []
    for name, spec, rows in (("position", aid.position_fix, model.pos), ("velocity", aid.velocity_fix, model.vel)):
        if spec is None:
            continue
        out.append(Fix(name, tuple(rows), spec.sigma, *fix_epochs(t, spec.every, aid.outages)))
    return tuple(out)


def bytes_per_step(p: NavPlan) -> int:
    """Memory a block holds per sample and output step, for sizing blocks: the gyro
    tiers' histories (W, its moments, the single-axis loop's states; for the oscillogyro and
    the conventional gyro), the noises' draws, and the accelerometers' error moments.

    Parameters
    ----------
    p : NavPlan
        The run's navigation plan.

    Returns
    -------
    int
        [bytes].
    """
    accel = 8 * N_MOMENTS * (len(p.accel) + 3) if p.accel else 0  # their moments, and the force's
    return 16 + 24 + 2 * 16 * N_MOMENTS + 8 * p.roots[0].shape[1] + accel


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


def platform_sign(profile: MissionProfile) -> float:
    """What the gyro tier's W is to the platform: +1 with the loop closed (the platform's
    own drift: the case follows the rotor), -1 open loop (the indicated error, and the
    platform turns at minus it: IEEE Std 1431's output = input rate + drift). fly and the
    pilot take the tier's W times this, the platform's drift.

    Parameters
    ----------
    profile : MissionProfile
        The run's profile.

    Returns
    -------
    float
        [-].
    """
    return 1.0 if profile.ins.closed else -1.0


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


def fly(samples: SampleSet, p: NavPlan, w_out: np.ndarray, w_mom: np.ndarray, cv_mom: np.ndarray,  # noqa: PLR0913  (a block's inputs, then four options with their defaults)
        keep: bool = False, noise: frozenset[str] | None = None, reading: bool = False,
        force: np.ndarray | None = None) -> NavBlock:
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

    Returns
    -------
    NavBlock
        The metrics [SI], the NEES terms and the histories.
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
    f = _fly(model, p.steps, p.which, x0, w_mom, w_out, p.mount, (acc, p.roots), keep, "ins", filt, accel)
    r_a = p.roots_cv[0].shape[1] if p.roots_cv else 0
    cv_accel = (accel[0], [B[:, :p.model_cv.dim] for B in accel[1]]) if accel is not None else None
    cv = _fly(p.model_cv, p.steps_cv, p.which, initial_state(samples, p.priors_cv, p.model_cv, None, p.mount), cv_mom,
              None, p.mount, (acc[:, :, :r_a] if acc is not None and r_a else None, p.roots_cv), False,
              "conventional", accel=cv_accel)
    metrics = dict(f.metrics)
    metrics.update({k: v for k, v in cv.metrics.items() if not k.endswith(model.channels)})
    hist = {"t": p.t, "x": f.x, "xhat": f.xhat} if keep else None
    angle = _reading(p, x0, acc, w_out, w_mom, qz) if reading and p.errors is not None else None
    return NavBlock(metrics, f.nees, f.nse, f.nse_free, hist, angle)


def _kernel_model(model: LinearIns, steps: list[Step], mount: str) -> tuple[np.ndarray, ...]:
    """The platform's arrays for ins.kernel.fly: Phi, Bre, Bim (from the moments of W), T,
    Tre, Tim (the tilt), pos, vel."""
    nc = len(model.channels)
    ux, uy = gyro_inputs(np.array([1.0, -1.0j]), nc, mount)  # the input of a unit X, a unit Y
    Phi = np.stack([st.Phi for st in steps])
    Bre = np.stack([st.Gam @ ux for st in steps])
    Bim = np.stack([-(st.Gam @ uy) for st in steps])
    return (Phi, Bre, Bim, model.tilt, model.tilt_gyro @ ux, -(model.tilt_gyro @ uy),
            np.array(model.pos, dtype=np.int64), np.array(model.vel, dtype=np.int64))


def _metric_names(model: LinearIns, prefix: str) -> list[str]:
    names = list(engine_metric_names("", prefix)[1:])
    if len(model.channels) == 2:
        for what in ("velocity_error_peak", "position_error_peak", "position_error_final"):
            names += [f"{prefix}.{what}_{c}" for c in model.channels]
    return names


def _aided_names(model: LinearIns) -> list[str]:
    names = ["nav.aided_position_error_peak", "nav.aided_position_error_final"]
    if len(model.channels) == 2:
        for what in ("peak", "final"):
            names += [f"nav.aided_position_error_{what}_{c}" for c in model.channels]
    return names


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


def _filter_arrays(design: FilterDesign, cov: Covariance, assess: np.ndarray, st: np.ndarray) -> kernel.Filter:
    K1 = cov.P.shape[0]
    D = design.dim
    mmax = max((g.shape[1] for g, _ in cov.gains.values()), default=1)
    gain = np.zeros((K1, D, mmax))
    grow = np.zeros((K1, mmax), dtype=np.int64)
    gsig = np.zeros((K1, mmax))
    gdraw = np.zeros((K1, mmax), dtype=np.int64)
    ngain = np.zeros(K1, dtype=np.int64)
    # the draws of sample i, flattened: fix kind after fix kind, epoch after epoch, row after row
    offset, rows_of = 0, []
    for f in design.fixes:
        rows_of.append((offset, np.cumsum(f.epochs) - 1))
        offset += int(f.epochs.sum()) * len(f.rows)
    for k, (g, _) in cov.gains.items():
        m = 0
        for f, (off, row) in zip(design.fixes, rows_of, strict=True):
            if f.taken[k]:
                for a, state in enumerate(f.rows):
                    grow[k, m], gsig[k, m] = state, f.sigma
                    gdraw[k, m] = off + row[k] * len(f.rows) + a
                    m += 1
        gain[k, :, :m] = g
        ngain[k] = m
    slot = np.full(K1, -1, dtype=np.int64)
    slot[assess] = np.arange(assess.size)
    free = np.empty((K1, D))
    free[0] = design.x0
    for k in range(1, K1):
        free[k] = design.Phi[k - 1] @ free[k - 1] + design.c[k - 1]
    P_a = cov.P[assess][:, st[:, None], st[None, :]]
    return kernel.Filter(  # fz and dp are each block's (_fly)
        aided=True, fz=np.zeros((1, 1)), dp=np.zeros((1, 0)), PhiA=design.Phi, cA=design.c, xh0=design.x0, gain=gain, grow=grow, gsig=gsig, gdraw=gdraw, ngain=ngain,
        slot=slot, st=st, Pinv=np.linalg.inv(P_a) if st.size else P_a,
        var=np.diagonal(P_a, axis1=1, axis2=2).copy(), free=free[assess][:, st].copy(),
        var_free=np.diagonal(cov.P_free[assess][:, st[:, None], st[None, :]], axis1=1, axis2=2).copy())


@dataclass(frozen=True)
class _Flight:
    metrics: dict[str, np.ndarray]
    x: np.ndarray | None
    xhat: np.ndarray | None = None
    nees: np.ndarray | None = None
    nse: np.ndarray | None = None
    nse_free: np.ndarray | None = None


def _fly(model: LinearIns, steps: list[Step], which: np.ndarray, x0: np.ndarray, w_mom: np.ndarray,  # noqa: PLR0913  (one call of the compiled ins.kernel.fly: the arrays it packs into the kernel's tuples)
         w_out: np.ndarray | None, mount: str, noise: tuple[np.ndarray | None, list[np.ndarray] | None], keep: bool,
         prefix: str = "ins", filt: tuple[kernel.Filter, np.ndarray, np.ndarray] | None = None,
         accel: tuple[np.ndarray, list[np.ndarray]] | None = None) -> _Flight:
    """One call of ins.kernel.fly; noise = (the noises' standard normals (n, K, r), their
    factor on each step (d, r)); filt = (the filter, dp (n, n_p), the fix draws (n, n_draws));
    accel = (the accelerometers' error moments (n, K, M), their state increments per step (M, d))."""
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
    kernel.fly(kernel.Platform(which, Phi, Bre, Bim, root, T, Tre, Tim, pos, vel, np.ascontiguousarray(Bacc)),
               kernel.Truth(*(np.ascontiguousarray(a) for a in (x0, w_mom, w_out, acc, a_mom))),
               fa._replace(aided=filt is not None, fz=fz, dp=dp),
               kernel.Outputs(metrics, aid, nees, nse, nse_free, hist_x, hist_xh))
    out = dict(zip(names, metrics.T, strict=True))
    x = hist_x if keep else None
    if filt is None:
        return _Flight(out, x)
    out.update(zip(_aided_names(model), aid.T, strict=True))
    xh = hist_xh if keep else None
    if not s:
        return _Flight(out, x, xh)
    out["nav.nees_mean"] = nees.mean(axis=1)
    return _Flight(out, x, xh, nees, nse, nse_free)


_NO_FILTER = kernel.Filter(
    aided=False, fz=np.zeros((1, 1)), dp=np.zeros((1, 0)), PhiA=np.zeros((1, 1, 1)), cA=np.zeros((1, 1)), xh0=np.zeros(1), gain=np.zeros((1, 1, 1)),
    grow=np.zeros((1, 1), dtype=np.int64), gsig=np.zeros((1, 1)), gdraw=np.zeros((1, 1), dtype=np.int64),
    ngain=np.zeros(1, dtype=np.int64), slot=np.full(1, -1, dtype=np.int64), st=np.zeros(0, dtype=np.int64),
    Pinv=np.zeros((0, 0, 0)), var=np.zeros((0, 0)), free=np.zeros((0, 0)), var_free=np.zeros((0, 0)))


def epoch_band(per_epoch: np.ndarray, confidence: float) -> tuple[list[float], float]:
    """The band the fraction of epochs inside their bounds keeps for a consistent filter:
    the central `confidence` interval of a binomial proportion over E_eff epochs, each inside
    with probability `confidence`. Successive epochs' ensemble NEES are correlated (the same
    samples, errors that change slowly), so the epochs count as E_eff = E (1 - rho) / (1 +
    rho) independent ones, rho the lag-1 autocorrelation of the per-epoch NEES (an AR(1)
    series' effective size; rho clipped to [0, 0.98]). E_eff is not a whole number, so the
    proportion is taken as the Beta distribution with the binomial's mean and variance,
    Beta(c (E_eff - 1), (1 - c) (E_eff - 1)), which it approaches for large E_eff without
    its steps.

    Parameters
    ----------
    per_epoch : numpy.ndarray
        The ensemble mean NEES at each assessed epoch (E,) [-].
    confidence : float
        Each epoch's probability of lying inside its bounds [-].

    Returns
    -------
    band : list of float
        [low, high] of the fraction [-].
    e_eff : float
        The effective number of epochs [-].
    """
    e = per_epoch.size
    rho = 0.0
    if e > 2 and np.std(per_epoch) > 0:
        x = per_epoch - per_epoch.mean()
        rho = float(np.clip(np.dot(x[1:], x[:-1]) / np.dot(x, x), 0.0, 0.98))
    e_eff = max(1.0, e * (1.0 - rho) / (1.0 + rho))
    if e_eff <= 1.0 + 1e-9:
        return [0.0, 1.0], e_eff
    a = 0.5 * (1.0 - confidence)
    dist = stats.beta(confidence * (e_eff - 1.0), (1.0 - confidence) * (e_eff - 1.0))
    return [float(dist.ppf(a)), float(dist.ppf(1.0 - a))], e_eff


def windows(p: NavPlan) -> np.ndarray:
    """The stretches of the assessed epochs the consistency test judges apart: the whole
    run, then each outage (a run of scheduled fixes not taken), where a filter that is right
    on average may be optimistic.

    Parameters
    ----------
    p : NavPlan
        The run's navigation plan.

    Returns
    -------
    numpy.ndarray
        (W, E) bool, row 0 every assessed epoch [-].
    """
    e = p.assess.size
    rows = [np.ones(e, dtype=bool)]
    if p.design is not None and p.design.fixes and e:
        gap = ~p.design.fixes[0].taken[p.assess]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], gap.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            row = np.zeros(e, dtype=bool)
            row[a:b] = True
            rows.append(row)
    return np.array(rows)


def check_sums(nees: np.ndarray, nse: np.ndarray, nse_free: np.ndarray,
               stretches: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per sample, what the run's consistency adds up over samples. A sample's sums depend
    on its own values only, so the run's totals do not depend on how it is cut into chunks.

    Parameters
    ----------
    nees : numpy.ndarray
        (n, E) per assessed epoch [-].
    nse, nse_free : numpy.ndarray
        (n, E, s) the squared errors over the variance per assessed state, aided and
        unaided [-].
    stretches : numpy.ndarray, optional
        (W, E) bool, the stretches the test judges (windows); the whole run if not given [-].

    Returns
    -------
    dict
        nees (n, E); nees_avg, nees_avg_sq (n, W) each sample's NEES averaged over each
        stretch, and its square (the test over samples), and nees_avg_max the same, whose
        largest the run keeps (LARGEST); se, se_free (n, s) the finite ones
        summed over epochs; se_n, se_free_n (n, s) how many there were [-].
    """
    if stretches is None:
        stretches = np.ones((1, nees.shape[1]), dtype=bool)
    avg = (nees @ stretches.T) / np.maximum(stretches.sum(axis=1), 1)
    out = {"nees": nees, "nees_avg": avg, "nees_avg_sq": avg * avg, "nees_avg_max": avg}
    for key, a in (("se", nse), ("se_free", nse_free)):
        fin = np.isfinite(a)
        out[key] = np.where(fin, a, 0.0).sum(axis=1)
        out[f"{key}_n"] = fin.sum(axis=1).astype(float)
    return out


def mean_test(total: float, total_sq: float, n: int, expected: float, level: float) -> dict:
    """Student's t test of a mean over n independent samples from the sums of their values
    and squares: is the mean `expected`? With its two-sided (1 - level) interval.

    Parameters
    ----------
    total, total_sq : float
        Sum of the values and of their squares [-].
    n : int
        Samples, at least 2 [-].
    expected : float
        The mean under the hypothesis [-].
    level : float
        The test's size [-].

    Returns
    -------
    dict
        mean, ci [low, high], p_value [-].
    """
    mean = total / n
    var = max(0.0, (total_sq - n * mean * mean) / (n - 1))
    se = math.sqrt(var / n)
    if se == 0.0:
        return {"mean": mean, "ci": [mean, mean], "p_value": 1.0 if mean == expected else 0.0}
    half = float(stats.t.ppf(1.0 - level / 2.0, n - 1)) * se
    p = 2.0 * float(stats.t.sf(abs(mean - expected) / se, n - 1))
    return {"mean": mean, "ci": [mean - half, mean + half], "p_value": p}


def largest_nees(n: int, s: int, level: float) -> float:
    """The value c that no sample's NEES averaged over epochs exceeds, for a consistent filter
    with Gaussian errors, but with probability at most `level` over n samples, whatever the
    errors' correlation from epoch to epoch. Each epoch's NEES is chi^2(s), so their average a
    lies below chi^2(s) in convex order (Jensen), and for every x < c
    P(a > c) <= E[(a - x)+] / (c - x) <= E[(chi^2_s - x)+] / (c - x), with
    E[(chi^2_s - x)+] = s Q_{s+2}(x) - x Q_s(x) (Q the chi^2 survival function); c solves
    n min_x of that = level.

    Parameters
    ----------
    n, s : int
        Samples and assessed states [-].
    level : float
        The chance a consistent filter's largest average passes c [-].

    Returns
    -------
    float
        c [-].
    """
    def excess(c: float) -> float:
        x = np.linspace(0.0, c, 2000, endpoint=False)
        stop = s * stats.chi2.sf(x, s + 2) - x * stats.chi2.sf(x, s)
        return math.log(n * float(np.min(stop / (c - x)))) - math.log(level)

    hi = 2.0 * s
    while excess(hi) > 0:
        hi *= 2.0
    return float(optimize.brentq(excess, float(s), hi, xtol=1e-6 * s))


def block_totals(sums: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The totals of one block's check_sums over its samples, as a run takes them over its
    chunks: sums, and the largest for LARGEST.

    Parameters
    ----------
    sums : dict
        check_sums' entries [-].

    Returns
    -------
    dict
        [-].
    """
    return {k: (v.max(axis=0) if k in LARGEST else v.sum(axis=0)) for k, v in sums.items()}


def sample_tests(totals: dict[str, np.ndarray], n: int, s: int) -> list[dict]:
    """The tests over the samples of each stretch (windows: the run, then each outage, where
    a filter right on average may be optimistic). Sample i's NEES averaged over a stretch has
    the mean s (the assessed states) for a consistent filter, whatever the correlation of its
    errors from epoch to epoch (white, slowly varying, or a constant per sample), so Student's
    t interval of the samples' mean (scipy.stats.t) holds its size without a model of that
    correlation; a stretch fails when it lies wholly outside s (1 +- NEES_TOLERANCE),
    significantly and by more than the tolerance, or when one sample's average passes
    largest_nees (a few samples far off their covariance, as an unmodelled vibration rectifies
    in some, widen the t interval until it cannot fail). The 2W tests share 1 -
    NEES_CONFIDENCE (Bonferroni); p_value is the test of exactly s, a figure.

    Parameters
    ----------
    totals : dict
        check_sums' entries over the run's samples (nees_avg, nees_avg_sq, nees_avg_max) [-].
    n, s : int
        Samples (at least 2) and assessed states [-].

    Returns
    -------
    list of dict
        Per stretch: stretch, level, mean, ci, p_value, largest, largest_bound [-].
    """
    avg, avg_sq = np.atleast_1d(totals["nees_avg"]), np.atleast_1d(totals["nees_avg_sq"])
    top = np.atleast_1d(totals["nees_avg_max"])
    level = (1.0 - NEES_CONFIDENCE) / (2 * avg.size)
    cap = largest_nees(n, s, level)
    return [{"stretch": "all epochs" if w == 0 else f"outage {w}", "level": level,
             **mean_test(float(avg[w]), float(avg_sq[w]), n, float(s), level),
             "largest": float(top[w]), "largest_bound": cap} for w in range(avg.size)]


def consistency(p: NavPlan, totals: dict[str, np.ndarray], n: int) -> dict:
    """The filter's consistency over the whole run, for summary.json, from the sums over
    the run's n samples of check_sums. The verdict is sample_tests', over the samples (which
    are independent; the epochs are not): consistent when no stretch fails. The per-epoch
    figures stay: at each epoch the ensemble mean NEES against its chi^2(N s) / N bounds, the
    fraction of epochs inside, and the binomial band that fraction keeps over the effective
    epochs (epoch_band). Per state: the Monte-Carlo RMS error over the covariance's sigma,
    aided and unaided (1 for a consistent filter; above 1 an optimistic one).

    Parameters
    ----------
    p : NavPlan
        The run's navigation plan.
    totals : dict
        check_sums' entries summed over the run's samples [-].
    n : int
        The run's samples [-].

    Returns
    -------
    dict
        The verdict and its figures.
    """
    s = totals["se"].size
    if n < 2:
        return {"assessed": False, "reason": "one sample: the test over samples needs two or more"}
    lo, hi = nees_bounds(s, n, NEES_CONFIDENCE)
    per_epoch = totals["nees"] / n
    mean = float(per_epoch.mean())
    names = [p.model.names[i] for i in p.nees_states]
    inside = float(np.mean((per_epoch >= lo) & (per_epoch <= hi)))
    band, e_eff = epoch_band(per_epoch, NEES_CONFIDENCE)
    tests = sample_tests(totals, n, s)
    cap, level = tests[0]["largest_bound"], tests[0]["level"]

    def ratio(key: str) -> dict:
        return {nm: (float(np.sqrt(t / c)) if c else None)
                for nm, t, c in zip(names, totals[key], totals[f"{key}_n"], strict=True)}

    return {
        "assessed": True,
        "states": names,
        "dof": s,
        "samples": n,
        "epochs": int(per_epoch.size),
        "confidence": NEES_CONFIDENCE,
        "nees_bounds": [lo, hi],
        "epochs_inside_bounds": inside,
        "epochs_inside_band": band,
        "effective_epochs": e_eff,
        "consistent": all(t["ci"][0] <= s * (1 + NEES_TOLERANCE) and t["ci"][1] >= s * (1 - NEES_TOLERANCE)
                          and t["largest"] <= cap for t in tests),
        "test": "Student's t interval over the samples of each sample's NEES averaged over the stretch's epochs, "
                f"the run and each outage sharing {1.0 - NEES_CONFIDENCE:.0%}: inconsistent where one lies wholly "
                f"outside {s} (the assessed states) +- {NEES_TOLERANCE:.0%}, or where one sample's average passes "
                f"{cap:.3g} (a consistent filter's, with Gaussian errors, but with the chance {level:.2g})",
        "tolerance": NEES_TOLERANCE,
        "stretches": tests,
        "epochs_consistent": bool(inside >= band[0]),
        "nees_mean": mean,
        "time_average_inside": bool(lo <= mean <= hi),
        "mc_rms_over_sigma": ratio("se"),
        "unaided_mc_rms_over_sigma": ratio("se_free"),
        "filter": {"states": list(p.model.names) + [f"gyro_error_pc{k + 1}"
                                                    for k in range(p.components - len(p.accel_names))]
                   + list(p.accel_names),
                   "process_noise": "accelerometer velocity random walk (Van Loan); the gyro's error is its pilot "
                                    "ensemble's mean plus principal components as random constants of unit variance"
                                    + ("; the gyro's error terms as states (gyro_*): random constants, Gauss-Markov, "
                                       "random walk and white noise, each noise through its Van Loan covariance"
                                       if p.errors is not None else ""),
                   "pilot": p.pilot},
    }
