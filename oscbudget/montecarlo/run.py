"""The Monte-Carlo run: the stages chained, one block of samples at a time, over chunks.

    profile -> drawn inputs (sampling.draw) -> gyro output (tiers.gyro_inputs, gyro_stage)
            -> platform and filter (navigation.flight.fly) -> metrics per sample

`simulate` runs one block of samples (optionally keeping histories); `run_budget` runs the
whole profile in chunks on a backend, so memory stays flat in the number of samples.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from oscbudget.analyses.navigation import Rate, rate_of
from oscbudget.analyses.stats import Largest, OrderedSum
from oscbudget.config.metrics import RADIAL, engine_metric_names, radial_epochs
from oscbudget.config.schema import Dist, Limit, MissionProfile
from oscbudget.engine.temperature import rate_gain_ratio
from oscbudget.engine.vibration import vibration_noise_rms
from oscbudget.errors import NumericalError, Problem, ProfileError
from oscbudget.gyro.params import decay_time
from oscbudget.montecarlo.chunks import Chunk, Store, radial_column
from oscbudget.montecarlo.memory import available as memory_available
from oscbudget.montecarlo.tiers import (
    GyroInputs,
    Histories,
    first_metric,
    gyro_inputs,
    gyro_stage,
    headline_metrics,
    noise_metric,
    output_times,
    resolve_step,
)
from oscbudget.navigation.consistency import LARGEST, check_sums, windows
from oscbudget.navigation.consistency import consistency as filter_consistency
from oscbudget.navigation.flight import NavBlock, fly, platform_sign
from oscbudget.navigation.plan import N_MOMENTS, NavInputs, NavPlan, bytes_per_step, pilot_samples, temperature_drift
from oscbudget.navigation.plan import plan as navigation_plan
from oscbudget.sampling import SampleSet, draw, saltelli_rows, streams
from oscbudget.sampling.mission import force_moments, mission_arrays, temperature_pieces

if TYPE_CHECKING:
    from oscbudget.montecarlo.execution import Backend

#: samples per chunk: bounds memory (the kernel itself needs O(1) per sample)
CHUNK = 20_000
#: memory for one chunk's histories when the navigation layer runs [bytes]
NAV_CHUNK_BYTES = 400e6
#: the engines' histories of both gyros per sample and output step: W (complex), tilt,
#: velocity and position, for the radial errors at the CEP epochs [bytes]
ENGINE_BYTES_PER_STEP = 2 * (16 + 3 * 8)




@dataclass(frozen=True)
class BlockResult:
    """metrics per sample; agreement (ODE runs only): per compared metric and sample,
    |ode - analytic| over the tolerance (at most 1 where the tiers agree)."""

    samples: SampleSet
    metrics: dict[str, np.ndarray]
    histories: Histories | None
    conventional: Histories | None
    agreement: dict[str, np.ndarray] | None = None
    nav: NavBlock | None = None
    radial: dict[str, np.ndarray] | None = None  # radial metric -> (n, G) its error at the CEP epochs [m]


@dataclass(frozen=True)
class BudgetResult:
    """A finished run: its effective profile, inputs and metrics per sample (mappings of
    name -> ndarray (N,), read from the run's chunks when asked for), and chunks: (store,
    its chunks in sample order) for writing the samples a chunk at a time."""

    profile: MissionProfile
    inputs: Mapping[str, np.ndarray]
    metrics: Mapping[str, np.ndarray]
    runtime_s: float
    agreement: Mapping[str, np.ndarray] | None = None
    design: Mapping[str, np.ndarray] | None = None  # the Saltelli design's rows: saltelli_column(row, metric)
    consistency: dict | None = None
    chunks: tuple[Store, list[tuple[int, int]]] | None = None

    @property
    def n(self) -> int:
        return self.profile.run.samples

    @property
    def radial(self) -> RadialHistory | None:
        """Each radial metric's error per sample at the CEP epochs (None: not kept)."""
        return self.metrics.radial if isinstance(self.metrics, Metrics) else None

    def blocks(self) -> Iterator[tuple[dict[str, np.ndarray], dict[str, np.ndarray]]]:
        """(inputs, metrics) of one chunk after the other, in sample order."""
        if self.chunks is None:
            raise ValueError("this result holds no chunks to read")
        store, tasks = self.chunks
        for t in tasks:
            c = store.load(*t)
            yield c["in"], c["m"]










def metric_names(profile: MissionProfile) -> list[str]:
    """The metrics a run of the profile gives, in the order `simulate` writes them, without
    running it (a limit on a metric the run cannot give is refused before the Monte Carlo):
    the gyro's, its decay time, the random vibration's RMS, the platform's and the
    conventional gyro's; with the navigation layer the north and east channels of a
    two_axis platform, and with aiding the aided errors and, where the fixes observe
    something dispersed, the NEES (limit_problems settles that one with the navigation
    plan).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    list of str
    """
    og = engine_metric_names(first_metric(profile))
    names = [og[0], "gyro.decay_time", *([noise_metric(profile)] if profile.motion.random else []), *og[1:],
             *engine_metric_names("conventional.drift_peak", "conventional")]
    if not profile.navigated:
        return names
    two = profile.ins.model == "two_axis"
    if two:
        names += [f"ins.{what}_{c}" for what in ("velocity_error_peak", "position_error_peak", "position_error_final",
                                                 "position_final") for c in ("north", "east")]
    if profile.ins.aiding is not None:
        names += ["nav.aided_position_error_peak", "nav.aided_position_error_final"]
        if two:
            names += [f"nav.aided_position_{what}_{c}" for what in ("error_peak", "error_final", "final")
                      for c in ("north", "east")]
        names.append("nav.nees_mean")
    if two:
        names += [f"conventional.position_final_{c}" for c in ("north", "east")]
    return names


def limit_problems(profile: MissionProfile, limits: tuple[Limit, ...], source: str) -> list[Problem]:
    """The limits that name a metric a run of the profile does not give (metric_names), each
    with its line and why; nav.nees_mean settled by the navigation plan.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    limits : tuple of Limit
        The profile's or a limits file's.
    source : str
        The file they come from, for messages.

    Returns
    -------
    list of Problem
    """
    names = set(metric_names(profile))
    out = []
    for i, lim in enumerate(limits):
        why = None
        if lim.metric not in names:
            why = _why_not_given(profile, lim.metric)
        elif lim.metric == "nav.nees_mean" and not nav_plan(resolve_step(profile)).nees_states.size:
            why = "the fixes observe nothing dispersed, so the filter's consistency has no NEES to give"
        if why:
            out.append(Problem(f"limits[{i}].metric", lim.line, f"{lim.metric} is not in this run's results: {why}"
                               + (f" ({source})" if source else "")))
    return out


def _why_not_given(profile: MissionProfile, metric: str) -> str:
    """Why a run of the profile gives no such metric, in the profile's own terms."""
    if metric in ("gyro.angle_error_peak", "gyro.rate_error_peak"):
        return f"a {profile.gyro.mode} gyro gives {first_metric(profile)}"
    if metric in ("gyro.angle_noise_rms", "gyro.rate_noise_rms"):
        return (f"this run gives {noise_metric(profile)}" if profile.motion.random else
                "it needs random vibration in motion.vibration")
    if metric.endswith(("_north", "_east")):
        return "the north and east channels need ins.model: two_axis"
    if metric.startswith("nav."):
        return "it needs ins.aiding"
    return "not given by this profile"


def nav_plan(profile: MissionProfile) -> NavPlan:
    """The run's navigation plan (navigation.plan.plan), the filter's model of the gyro from
    the analytic tier (the ODE tier for turn rates) without random vibration, whose
    realisation the filter cannot know.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    NavPlan
    """
    table = profile.motion.table
    tier = "ode" if table is not None and table.has_rates else "analytic"
    quiet = dataclasses.replace(profile, motion=dataclasses.replace(profile.motion, random=()),
                                run=dataclasses.replace(profile.run, model=tier))

    inputs = NavInputs(ins=profile.ins, errors=profile.gyro.errors, rate_mode=profile.drift_output,
                       aligned=profile.motion.start == "steady" and not profile.drift_output, seed=profile.run.seed,
                       dispersed=tuple(profile.dispersed()))
    t = output_times(profile.motion.duration, profile.run.output_step)
    pilot, force = None, None
    if profile.ins.aiding is not None:  # the filter's model of the gyro, from a pilot ensemble
        pset = pilot_samples(inputs.dispersed, inputs.seed, t)
        h = simulate(quiet, pset, histories=True, moments=True, navigate=False).histories
        assert h is not None and h.w_moments is not None
        sign = platform_sign(profile.ins.closed)
        pilot = (sign * h.w, sign * h.w_moments)
        if _scale_factor_moves(quiet):  # and the reading's temperature scale factor (simulate)
            extra = _temperature_drift(quiet, gyro_inputs(quiet, pset), t)
            if extra is not None:
                pilot = (pilot[0] + extra[0], pilot[1] + extra[1])
        if profile.ins.accelerometer_terms:  # and of the accelerometers', on the nominal mission
            nominal = SampleSet(index=np.zeros(1, dtype=np.int64),
                                values={d.path: np.array([d.nominal()]) for d in inputs.dispersed})
            force = force_moments(mission_arrays(profile.motion, nominal, profile.source), t, N_MOMENTS)
    return navigation_plan(inputs, t, pilot, force)


def _rotor_reads_w(profile: MissionProfile) -> bool:
    """Whether the rotor's own rate scale factor G_r reads the platform's steady rate: open
    loop in rate mode (docs/equations.md, "Temperature")."""
    return profile.gyro.mode == "rate" and not profile.ins.closed


def _scale_factor_moves(profile: MissionProfile) -> bool:
    """Whether the reading's scale factor moves with the temperature on a platform that turns
    (_temperature_drift): motion.temperature on a two_axis platform, with the direct
    scale_factor coefficient or, where the rotor reads w, the damping's or stiffness's."""
    tc = profile.gyro.temperature_coefficients
    given = [isinstance(v, Dist) or v != 0 for v in (tc.scale_factor, tc.damping, tc.stiffness)]
    return (profile.motion.has_temperature and profile.ins.model == "two_axis"
            and (given[0] or (_rotor_reads_w(profile) and any(given[1:]))))


def _temperature_drift(profile: MissionProfile, inp: GyroInputs,
                       t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The platform's drift from the reading's scale factor 1 + q(dT) on its steady rate
    (navigation.plan.temperature_drift), per sample: q = k_sf dT (the direct coefficient,
    in every mode and loop, as gyro.errors.scale_factor) plus, open loop in rate mode, the
    rotor's own G_r(T) / G_r(0) - 1 (engine.temperature.rate_gain_ratio), which the tiers
    never apply to the Earth's rate (it is no input of theirs). With the loop closed the
    platform's commanded rate reaches it through the torquer, not the rotor; a displacement
    gyro's pick-off reads the error angle, not the rate (docs/equations.md, "Temperature").
    None where nothing moves."""
    if not (_scale_factor_moves(profile) and inp.temperature.active):
        return None
    pieces = temperature_pieces(profile.motion)
    assert pieces is not None
    tt, c = inp.temperature, inp.const
    k_sf = tt.scale_factor
    if _rotor_reads_w(profile) and (np.any(tt.damping) or np.any(tt.stiffness)):
        zp = c.zeta * c.p
        tco = tt.analytic(inp.g, zp)  # d(zeta p)/dT, d(p^2)/dT
        D0 = c.p**2 - c.omega**2 + 2j * zp * c.omega
        dD = tco[:, 1] + 2j * c.omega * tco[:, 0]
        return temperature_drift(profile.ins, profile.drift_output, pieces, t,
                                 lambda dT: k_sf[:, None] * dT[None, :] + rate_gain_ratio(D0, dD, dT))
    return temperature_drift(profile.ins, profile.drift_output, pieces, t, lambda dT: k_sf[:, None] * dT[None, :])


def simulate(profile: MissionProfile, samples: SampleSet, *, histories: bool = False, moments: bool = False,  # noqa: PLR0913  (a block, then its options with their defaults)
             navigate: bool = True, plan: NavPlan | None = None, noise: frozenset[str] | None = None,
             reading: bool = False, radial: bool = False) -> BlockResult:
    """Run one block of samples through the stages: the gyro stage (tiers.gyro_stage:
    the analytic tier, or the ODE tier with the analytic tier beside it as a check, the
    single-axis Schuler loop, and the conventional-gyro contrast); then, when the profile
    asks for it (a two_axis platform, aiding, accelerometer noise), the navigation layer,
    whose metrics replace the single-axis loop's.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    samples : SampleSet
        The block's drawn inputs.
    histories : bool
        Keep the histories at the output times.
    moments : bool
        Keep W's moments over each output interval too.
    navigate : bool
        Run the navigation layer where the profile asks for it.
    plan : NavPlan, optional
        The run's navigation plan (made here when not given).
    noise : frozenset of str, optional
        The navigation truth's random sources kept on (navigation.flight.NOISES); None: all.
    reading : bool
        Keep the gyro's indicated angle (navigation.flight.fly; with gyro.errors).
    radial : bool
        Keep each radial metric's error at the CEP epochs (BlockResult.radial, for CEP(t)):
        from the platform kernel with the navigation layer, else from the engines' histories.

    Returns
    -------
    BlockResult
        The metrics per sample [SI], histories, the tiers' agreement, the navigation's
        block, the radial errors.
    """
    navigate = navigate and profile.navigated
    moments = moments or navigate
    inp = gyro_inputs(profile, samples)
    keep = histories or moments or (radial and not navigate)  # the navigation layer reads the gyro's histories
    out = gyro_stage(inp, keep, moments)
    og = engine_metric_names(first_metric(profile))
    metrics = {
        og[0]: out.metrics[:, 0],
        "gyro.decay_time": decay_time(inp.const.zeta, inp.const.p),
        **({noise_metric(profile): vibration_noise_rms(profile.motion.random, inp.const, *inp.filt, inp.modes,
                                                       inp.beta)} if profile.motion.random else {}),
        **{name: out.metrics[:, j] for j, name in enumerate(og) if j},
        **{name: out.conventional[:, j]
           for j, name in enumerate(engine_metric_names("conventional.drift_peak", "conventional"))},
    }
    nav = None
    if navigate:
        assert out.histories is not None and out.conventional_histories is not None  # moments were asked for
        assert out.histories.w_moments is not None and out.conventional_histories.w_moments is not None
        plan = plan or nav_plan(profile)
        force = force_moments(inp.mission, plan.t, N_MOMENTS) if plan.accel else None
        sign = platform_sign(profile.ins.closed)
        w, w_mom = sign * out.histories.w, sign * out.histories.w_moments
        extra = _temperature_drift(profile, inp, plan.t)
        if extra is not None:  # the reading's temperature scale factor on the platform's steady rate
            w, w_mom = w + extra[0], w_mom + extra[1]
        nav = fly(samples, plan, w, w_mom, out.conventional_histories.w_moments, keep=histories, noise=noise,
                  reading=reading, force=force, radial=radial)
        metrics.update(nav.metrics)
    kept = None
    if radial and nav is not None:
        kept = nav.radial
    elif radial:  # the engines' single-axis loop: |x| at the CEP epochs of its histories
        assert out.histories is not None and out.conventional_histories is not None
        at = radial_epochs(out.histories.position.shape[1])
        kept = {"ins.position_error_final": np.abs(out.histories.position[:, at]),
                "conventional.position_error_final": np.abs(out.conventional_histories.position[:, at])}
    _guard(profile, samples, metrics)
    return BlockResult(samples, metrics, out.histories if histories or moments else None,
                       out.conventional_histories if histories or moments else None, out.agreement, nav, kept)


def _guard(profile: MissionProfile, samples: SampleSet, metrics: dict[str, np.ndarray]) -> None:
    for name, values in metrics.items():
        bad = np.nonzero(~np.isfinite(values))[0]
        if bad.size:
            k = bad[0]
            drawn = ", ".join(f"{p}={v[k]:.6g}" for p, v in samples.values.items()) or "no dispersed inputs"
            raise NumericalError(f"{name} is not finite for {streams.sample_name(samples.index[k])} ({drawn}); "
                                 "the run is stopped and nothing is written")


def with_overrides(profile: MissionProfile, **run: Any) -> MissionProfile:
    """The profile with run-section values replaced (command-line options win).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    **run
        run-section keys and their values; None leaves a key as it is.

    Returns
    -------
    MissionProfile
    """
    changes = {k: v for k, v in run.items() if v is not None}
    return dataclasses.replace(profile, run=dataclasses.replace(profile.run, **changes)) if changes else profile


def _run_chunk(shared: tuple, task: tuple[int, int]) -> Chunk:
    """One chunk of sample indices, for any backend: its columns by kind (oscbudget.montecarlo.chunks).
    shared = (profile, navigation plan)."""
    profile, plan = shared
    start, stop = task
    block = simulate(profile, draw(profile, start, stop), plan=plan, radial=True)
    assert block.radial is not None
    cep = {radial_column(k, g): np.ascontiguousarray(v[:, g]) for k, v in block.radial.items() for g in range(v.shape[1])}
    nav = {}
    if block.nav is not None and block.nav.nees is not None:
        assert block.nav.nse is not None and block.nav.nse_free is not None
        nav = check_sums(block.nav.nees, block.nav.nse, block.nav.nse_free,
                                    windows(plan) if plan is not None else None)
    return {"in": block.samples.values, "m": block.metrics, "ag": block.agreement or {}, "nav": nav,
            "sa": _saltelli_chunk(profile, plan, block.samples) if profile.run.design == "saltelli" else {},
            "cep": cep}


def _saltelli_chunk(profile: MissionProfile, plan: NavPlan | None, samples: SampleSet) -> dict[str, np.ndarray]:
    """The headline metrics of the Saltelli design's rows for these samples
    (sampling.saltelli_rows), as columns saltelli_column(row, metric)."""
    names = headline_metrics(profile)
    out = {}
    for row, s in saltelli_rows(profile, samples):
        m = simulate(profile, s, plan=plan).metrics
        out.update({saltelli_column(row, k): m[k] for k in names if k in m})
    return out


def saltelli_column(row: str, metric: str) -> str:
    """The chunk column of a Saltelli row's metric: row is B or a factor (sampling.saltelli_factors).

    Parameters
    ----------
    row, metric : str
        The row and the metric.

    Returns
    -------
    str
    """
    return f"{row}|{metric}"


class Columns(Mapping):
    """Per-sample columns of one kind over a run's chunks, read from its store one column at
    a time, when asked for: a run of any size holds one column, not all of them."""

    def __init__(self, store: Store, kind: str, names: list[str], tasks: list[tuple[int, int]]) -> None:
        self._store, self._kind, self._names, self._tasks = store, kind, names, tasks

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._names:
            raise KeyError(name)
        return self._store.column(self._kind, name, self._tasks)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class RadialHistory:
    """Each radial metric's error (config.metrics.RADIAL) per sample at the CEP epochs, read
    from a run's chunks an epoch at a time (analyses.navigation.History), and the CEP rate
    made of it.

    Parameters
    ----------
    profile : MissionProfile
        The run's profile.
    store : Store
        Its chunks.
    names : list of str
        The radial metrics kept.
    tasks : list of (int, int)
        The chunks, in sample order.
    """

    def __init__(self, profile: MissionProfile, store: Store, names: list[str], tasks: list[tuple[int, int]]) -> None:
        self._profile, self._store, self._tasks = profile, store, tasks
        self.names = names
        self.t_out = output_times(profile.motion.duration, profile.run.output_step)
        #: the CEP epochs' times [s]
        self.t = self.t_out[radial_epochs(self.t_out.size)]
        #: the samples [-]
        self.n = tasks[-1][1] if tasks else 0

    def epoch(self, metric: str, g: int) -> np.ndarray:
        """The metric's radial error of every sample at epoch g, (n,) [m]."""
        return self._store.column("cep", radial_column(metric, g), self._tasks)

    def head(self, metric: str, m: int) -> np.ndarray:
        """The first m samples' radial errors at every epoch, (m, G) [m]."""
        head = [t for t in self._tasks if t[0] < m]
        return np.column_stack([self._store.column("cep", radial_column(metric, g), head)[:m]
                                for g in range(self.t.size)])

    def rate(self, metric: str) -> Rate | None:
        """The metric's CEP rate (analyses.navigation.rate_of; None where it has none)."""
        if metric not in self.names:
            return None
        p = self._profile
        return rate_of(self, metric, self.t_out, p.ins.aiding, p.run.seed)


class Metrics(Columns):
    """A run's metrics (Columns of kind "m"), with its radial history beside them (kind
    "cep"; None where the chunks hold none), so that a gate given a run's metrics can judge
    a limit on its CEP rate."""

    def __init__(self, store: Store, names: list[str], tasks: list[tuple[int, int]],
                 radial: RadialHistory | None) -> None:
        super().__init__(store, "m", names, tasks)
        self.radial = radial


def chunk_size(profile: MissionProfile, plan: NavPlan | None, chunk: int, workers: int) -> int:
    """The samples a chunk takes: at most chunk; with the navigation layer, which holds
    histories, what NAV_CHUNK_BYTES holds; with several workers, enough chunks to keep each
    busy.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    plan : NavPlan, optional
        The navigation plan, when the profile navigates.
    chunk : int
        Samples per chunk at most [-].
    workers : int
        The backend's workers [-].

    Returns
    -------
    int
        [-].

    Raises
    ------
    ProfileError
        When one sample's navigation histories would not fit in half of the memory this
        process may take (memory.available: the machine's, ulimit's, the cgroup's), said
        before the Monte Carlo, not found by a MemoryError after it.
    """
    if plan is not None:
        per_sample = plan.t.size * bytes_per_step(plan)
        room = 0.5 * memory_available()
        if per_sample > room:
            raise ProfileError([Problem("run.output_step", None, f"one sample's navigation histories need "
                                        f"{per_sample / 1e9:.3g} GB ({plan.t.size} output steps); this process may "
                                        f"take {2 * room / 1e9:.3g} GB (the machine, ulimit -v, the cgroup): use a "
                                        "longer run.output_step (up to 60 s) or a shorter mission")], profile.source)
        chunk = max(1, min(chunk, int(min(NAV_CHUNK_BYTES, room) // per_sample)))
    else:  # the engines keep both gyros' histories for the CEP epochs (simulate's radial)
        per_sample = output_times(profile.motion.duration, profile.run.output_step).size * ENGINE_BYTES_PER_STEP
        chunk = max(1, min(chunk, int(min(NAV_CHUNK_BYTES, 0.5 * memory_available()) // per_sample)))
    if workers > 1:
        chunk = max(1, min(chunk, -(-profile.run.samples // (4 * workers))))
    return chunk


def _tasks(n: int, chunk: int, held: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The chunks of samples 0 .. n - 1: the held ones that run on from 0 (a finished run of
    fewer samples, whose last chunk may be short), then new ones of chunk samples."""
    tasks, start = [], 0
    for a, b in held:
        if a == start and b <= n:
            tasks.append((a, b))
            start = b
    return tasks + [(s, min(n, s + chunk)) for s in range(start, n, chunk)]


def run_budget(profile: MissionProfile, *, chunk: int = CHUNK, progress: Callable[[int], None] | None = None,
               backend: Backend | None = None, store: Store | None = None, resume: bool = False) -> BudgetResult:
    """Run every sample of the profile, in chunks of sample indices, on a backend of
    oscbudget.montecarlo.execution (in this process by default). The numbers do not depend on the
    backend, its worker count or the chunk size.

    Each finished chunk goes to the store as it comes (oscbudget.montecarlo.chunks: a ChunkStore on
    disk, by default a MemoryStore) and is not kept; with resume the chunks already in the
    store are not computed again, and a store of a run with fewer samples is grown (its
    chunks, then new ones from its last sample on). The result reads its columns from the store, so it is
    valid while the store holds the run's chunks.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    chunk : int
        Samples per chunk at most [-].
    progress : callable, optional
        progress(n) after each chunk of n samples.
    backend : Backend, optional
        Where the chunks run.
    store : Store, optional
        Where the finished chunks go.
    resume : bool
        Load the chunks the store holds instead of computing them (and grow a run of fewer
        samples).

    Returns
    -------
    BudgetResult
    """
    from oscbudget.montecarlo.chunks import MemoryStore
    from oscbudget.montecarlo.execution import InProcess

    t0 = time.perf_counter()
    backend = backend or InProcess()
    store = store if store is not None else MemoryStore()
    assert store is not None
    n = profile.run.samples
    profile = resolve_step(profile)
    plan = nav_plan(profile) if profile.navigated else None
    chunk = store.begin(profile, chunk_size(profile, plan, chunk, backend.workers), resume)
    held = store.held() if resume else []
    tasks = _tasks(n, chunk, held)
    done = set(held)
    computed = backend.map(_run_chunk, (profile, plan), [t for t in tasks if t not in done])
    names: dict[str, list[str]] = {}
    checks: dict[str, OrderedSum | Largest] = {}
    for t in tasks:  # in task order, so the consistency sums are taken in sample order
        if t in done:
            r = store.load(*t)
        else:
            r = next(computed)
            store.save(*t, r)
        names = names or {kind: list(cols) for kind, cols in r.items()}
        for k, v in r["nav"].items():
            checks.setdefault(k, Largest() if k in LARGEST else OrderedSum()).add(v)
        if progress:
            progress(t[1] - t[0])
    next(computed, None)  # let the backend finish (a process pool shuts down)
    consistency = None
    if plan is not None and plan.design is not None:
        consistency = filter_consistency(plan, {k: v.total for k, v in checks.items() if v.total is not None},
                                             n) if checks \
            else {"assessed": False, "reason": "nothing dispersed is observed by the fixes"}
    radial = RadialHistory(profile, store, [k for k in RADIAL if k in names["m"]], tasks) \
        if any(names.get("cep", ())) else None
    return BudgetResult(
        profile=profile,
        inputs=Columns(store, "in", names["in"], tasks),
        metrics=Metrics(store, names["m"], tasks, radial),
        runtime_s=time.perf_counter() - t0,
        agreement=Columns(store, "ag", names["ag"], tasks) if names["ag"] else None,
        design=Columns(store, "sa", names["sa"], tasks) if names.get("sa") else None,
        consistency=consistency,
        chunks=(store, tasks),
    )
