"""The navigation plan, made once per run: the platform error model (ins.linear) with the
gyro's error states (ins.errors), its exact steps and noise factors, the accelerometers'
model, the drawn tilts' and biases' priors, and with aiding the Kalman filter (ins.kalman):
its model of the gyro from a pilot ensemble (pilot_samples, pilot_model), its covariance and
gain, shared by every sample. It is made from NavInputs, what the profile says of the
platform and of the gyro's error terms, resolved once per run (montecarlo.run.nav_plan);
the flight (navigation.flight) takes the plan and a block's arrays. Nothing here reads the
profile.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from oscbudget.config.profile import fix_epochs
from oscbudget.config.schema import Dist, GyroErrors, InsSpec, Param
from oscbudget.engine import platform
from oscbudget.engine.analytic import N_LIN_MOMENTS
from oscbudget.engine.temperature import error_moments
from oscbudget.ins import errors as gyro_errors
from oscbudget.ins.kalman import Covariance, FilterDesign, Fix, augmented_design, covariance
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
from oscbudget.sampling import SampleSet, streams

#: moments of the gyro's output per output interval the platform step takes (m_0 .. m_4)
N_MOMENTS = N_LIN_MOMENTS


#: the filter's pilot ensemble (pilot_model): its components down to this fraction of the
#: largest's variance (the Gram matrix's rounding is near 1e-16), at most this many, and the
#: ensemble's size and memory
PILOT_RANK_RTOL = 1e-13


PILOT_COMPONENTS = 24


PILOT_MIN, PILOT_MAX = 64, 512


PILOT_BYTES = 200e6


@dataclass(frozen=True)
class NavInputs:
    """What the navigation plan reads of a profile, resolved once per run.

    Attributes
    ----------
    ins : InsSpec
        The platform section (ins).
    errors : GyroErrors or None
        The gyro's datasheet error terms (gyro.errors).
    rate_mode : bool
        The gyro tier hands the platform a drift, which it integrates (MissionProfile.drift_output);
        otherwise an angle, which offsets the tilt.
    aligned : bool
        The platform starts aligned to a displacement gyro's error at t = 0 (a steady start, open loop).
    seed : int
        The run's seed (run.seed).
    dispersed : tuple of Dist
        Every dispersed input, in the sampling order (MissionProfile.dispersed).
    """

    ins: InsSpec
    errors: GyroErrors | None
    rate_mode: bool
    aligned: bool
    seed: int
    dispersed: tuple[Dist, ...]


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
    filter_arrays: platform.Filter | None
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


def _model(ins: InsSpec, rate_mode: bool) -> LinearIns:
    if ins.model == "two_axis":
        return two_axis_model(ins.gravity, ins.earth_radius, ins.latitude, rate_mode)
    return single_axis_model(ins.gravity, ins.earth_radius, rate_mode)


def _with_errors(e: GyroErrors | None, mount: str, model: LinearIns,
                 rate_mode: bool) -> tuple[LinearIns, gyro_errors.ErrorStates | None, list[tuple[str, Param, np.ndarray]]]:
    """The model with the gyro's error states, and each noise source's (name, coefficient,
    unit intensity)."""
    if e is None:
        return model, None, []
    walk = isinstance(e.rrw, Dist) or e.rrw > 0
    tau = e.correlation_time if (isinstance(e.bias_instability, Dist) or e.bias_instability > 0) else 0.0
    aug, states = gyro_errors.augment(model, rate_mode, mount, e.axes, tau, walk)
    return aug, states, [(name, c, gyro_errors.unit_intensity(aug, states, name, rate_mode, mount))
                         for name, c in e.noises.items()]


def _accelerometers(ins: InsSpec, model: LinearIns) -> tuple[tuple[np.ndarray, Param, Param], ...]:
    """Per channel: the weights of a_x and a_y in the force along its accelerometer (the
    single channel's along the case's X axis; two_axis north and east as the case is
    mounted), its scale factor and its tilt toward the vertical; empty without either."""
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


def _prior_rows(ins: InsSpec, model: LinearIns, errors: GyroErrors | None = None,
                states: gyro_errors.ErrorStates | None = None) -> list[tuple[int, float, Param]]:
    """(state, coefficient, parameter) of the initial tilt and accelerometer bias per
    channel and, with gyro.errors, of each axis's constant error: in two_axis psi_E and b_N
    belong to the north channel (v_N' = g psi_E + b_N), -psi_N and b_E to the east channel
    (v_E' = -g psi_N + b_E). A state's value is the sum of its rows'."""
    if len(model.channels) == 1:
        rows = [(2, 1.0, ins.initial_tilt), (3, 1.0, ins.accelerometer_bias)]
    else:
        rows = [(5, 1.0, ins.initial_tilt), (4, -1.0, ins.initial_tilt_east),
                (7, 1.0, ins.accelerometer_bias), (8, 1.0, ins.accelerometer_bias_east)]
    return rows + (_constant_rows(ins, errors, states) if errors is not None and states is not None else [])


def _constant_rows(ins: InsSpec, e: GyroErrors, states: gyro_errors.ErrorStates) -> list[tuple[int, float, Param]]:
    """Each axis's constant drift: bias + turn-on bias + (scale factor + asymmetry sign w) w
    + its misalignments times the cross rates, w the platform's steady rate about the case
    axes (Earth rate on a two_axis platform; none on the single_axis one, which does not
    turn)."""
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


def temperature_drift(ins: InsSpec, rate_mode: bool, pieces: tuple[np.ndarray, np.ndarray, np.ndarray],
                      t: np.ndarray, q: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """The platform's drift from a reading whose scale factor moves with the temperature,
    1 + q(dT(t)), on the platform's steady rate w (the Earth's, on a two_axis platform, about
    the case axes: _constant_rows' w): the reading's error q(dT(t)) W_w, W_w = w_x - i w_y,
    which the platform takes as it takes the tiers' W (navigation.flight.platform_sign: it
    turns at minus the indicated error), W_P = -q W_w as a drift, or, for a displacement gyro
    read open loop, minus its integral from t = 0 as an angle (docs/equations.md,
    "Temperature"). None on a single_axis platform, which does not turn.

    Parameters
    ----------
    ins : InsSpec
        The platform section.
    rate_mode : bool
        The platform integrates the gyro's output (MissionProfile.drift_output).
    pieces : tuple of numpy.ndarray
        sampling.mission.temperature_pieces.
    t : numpy.ndarray
        The output times (K + 1,) [s].
    q : callable
        dT (P,) [K] -> (n, P) the reading's change of scale factor [-], complex or real.

    Returns
    -------
    (w_out, w_mom) or None
        What to add to fly's w_out (n, K + 1) [rad/s; as an angle rad] and w_mom
        (n, K, N_MOMENTS) [rad s^k; as an angle rad s^(k+1)], complex.
    """
    if ins.model != "two_axis":
        return None
    rate = gyro_errors.platform_rates(ins.latitude, ins.gyro_x_axis, EARTH_RATE)
    w = rate["x"] - 1j * rate["y"]
    at, mom = error_moments(q, pieces, t, N_MOMENTS, integrate=not rate_mode)
    return -w * at, -w * mom


def _mean_sd(p: Param) -> tuple[float, float]:
    return p.mean_sd() if isinstance(p, Dist) else (float(p), 0.0)


def plan(inputs: NavInputs, t: np.ndarray, pilot_output: tuple[np.ndarray, np.ndarray] | None,
         force: np.ndarray | None = None) -> NavPlan:
    """The models, the steps and, with aiding, the filter and its covariance history.

    Parameters
    ----------
    inputs : NavInputs
        What the profile says of the platform and the gyro's error terms.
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
    ins, e = inputs.ins, inputs.errors
    model, err, sources = _with_errors(e, ins.gyro_x_axis, _model(ins, inputs.rate_mode), inputs.rate_mode)
    model_cv = _model(ins, True)
    psd = ins.accelerometer_noise**2
    steps, which, per_source = _steps(model, t, psd, sources)
    steps_cv, _, _ = _steps(model_cv, t, psd)
    roots, roots_cv, drawn = _roots(steps_cv, per_source, sources, model.dim)
    accel = _accelerometers(ins, model)
    gam_a = _accel_maps(model, steps, len(model.channels)) if accel else []
    accel_B = [g.transpose(0, 2, 1).reshape(-1, model.dim) for g in gam_a] if accel else None
    base: dict[str, Any] = dict(model=model, model_cv=model_cv, steps=steps, steps_cv=steps_cv, which=which, t=t,
                                mount=ins.gyro_x_axis, roots=roots, seed=inputs.seed,
                                priors=tuple(_prior_rows(ins, model, e, err)),
                                priors_cv=tuple(_prior_rows(ins, model_cv)),
                                aligned=inputs.aligned,
                                sources=drawn, roots_cv=roots_cv, errors=err,
                                markov_start=e.bias_instability if e is not None and err and err.markov else 0.0,
                                quantum=e.quantisation if e is not None else 0.0, accel=accel, accel_B=accel_B)
    empty = np.zeros(0, dtype=np.int64)
    if ins.aiding is None:
        return NavPlan(**base, design=None, cov=None, filter_arrays=None, components=0, pilot={},
                       assess=empty, nees_states=empty)

    if pilot_output is None:
        raise ValueError("an aided plan needs the gyro's output for the pilot ensemble (pilot_samples)")
    u_mean, u0_mean, shapes, s0, pilot = pilot_model(inputs.dispersed, ins.gyro_x_axis, model, t, *pilot_output)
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

    x0, P0 = _prior(base, n_p, u0_mean, s0)
    fixes = _fixes(ins, model, t)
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


def _prior(base: dict[str, Any], n_p: int, u0_mean: np.ndarray, s0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    if base["aligned"]:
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


def _carried(dists: tuple[Dist, ...]) -> list[Dist]:
    """The dispersed inputs that drive the gyro (the filter's model): not the platform's,
    nor the gyro's error terms, which the platform takes as its own states."""
    return [d for d in dists if not d.path.startswith(("ins.", "gyro.errors.")) and d.mean_sd()[1] > 0]


def pilot_samples(dispersed: tuple[Dist, ...], seed: int, t: np.ndarray) -> SampleSet:
    """The pilot ensemble the filter's model of the gyro is drawn from (pilot_model): a
    scrambled Sobol' sequence of the profile's own distributions, from its own stream
    (streams.pilot), the inputs that do not drive the gyro at their means; or, with nothing
    dispersed that drives the gyro, the one nominal gyro.

    Parameters
    ----------
    dispersed : tuple of Dist
        Every dispersed input, in the sampling order.
    seed : int
        The run's seed.
    t : numpy.ndarray
        The output times [s].

    Returns
    -------
    SampleSet
    """
    dists, carried = dispersed, _carried(dispersed)
    if not carried:
        return SampleSet(index=np.zeros(1, dtype=np.int64), values={d.path: np.array([d.mean_sd()[0]]) for d in dists})
    m = pilot_size(t.size)
    rng = streams.pilot(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        uni = qmc.Sobol(d=len(carried), scramble=True, seed=rng).random(m)
    values = {d.path: np.full(m, d.mean_sd()[0]) for d in dists}
    for j, d in enumerate(carried):
        values[d.path] = np.asarray(d.ppf(np.clip(uni[:, j], 2.0**-54, 1 - 2.0**-54)), dtype=float)
    return SampleSet(index=np.arange(m), values=values)


def pilot_model(dispersed: tuple[Dist, ...], mount: str, model: LinearIns, t: np.ndarray, w_out: np.ndarray,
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
    dispersed : tuple of Dist
        Every dispersed input, in the sampling order (those that drive the gyro were the
        pilot's; pilot_samples).
    mount : str
        The case axis along north (ins.gyro_x_axis).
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
    carried = _carried(dispersed)
    m = w_out.shape[0]
    nc = len(model.channels)
    u_shape = (t.size - 1, N_MOMENTS, nc)
    if not carried:  # nothing dispersed drives the gyro: its error is known
        u = gyro_inputs(w_mom, nc, mount)[0]
        u0 = gyro_inputs(w_out[:, :1], nc, mount)[0, 0]
        return u, u0, np.zeros((0, *u_shape)), np.zeros((0, nc)), {"samples": 0, "components": 0}
    u_mom = gyro_inputs(w_mom, nc, mount)  # (m, K, n_mom, n_u)
    u0 = gyro_inputs(w_out[:, :1], nc, mount)[:, 0]  # (m, n_u)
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


def _fixes(ins: InsSpec, model: LinearIns, t: np.ndarray) -> tuple[Fix, ...]:
    aid = ins.aiding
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


def _filter_arrays(design: FilterDesign, cov: Covariance, assess: np.ndarray, st: np.ndarray) -> platform.Filter:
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
    return platform.Filter(  # fz and dp are each block's (_fly)
        aided=True, fz=np.zeros((1, 1)), dp=np.zeros((1, 0)), PhiA=design.Phi, cA=design.c, xh0=design.x0, gain=gain, grow=grow, gsig=gsig, gdraw=gdraw, ngain=ngain,
        slot=slot, st=st, Pinv=np.linalg.inv(P_a) if st.size else P_a,
        var=np.diagonal(P_a, axis1=1, axis2=2).copy(), free=free[assess][:, st].copy(),
        var_free=np.diagonal(cov.P_free[assess][:, st[:, None], st[None, :]], axis1=1, axis2=2).copy())
