"""oscbudget in Python: load a profile, run its Monte Carlo in memory, look at what it gives,
write the results folder and its report, gate it.

The command line is built on these functions: ``oscbudget run`` is `load_profile`, `run`,
`Run.write`, `gate` and `Run.report`, in that order. In a notebook::

    import oscbudget

    profile = oscbudget.load_profile("profiles/og1-step.yaml")
    run = oscbudget.run(profile, samples=200, seed=1)  # in memory: writes nothing
    run.samples.describe()                              # one row per sample
    oscbudget.gate(run, "limits.yaml").passed

Every number is in SI (radians, metres, seconds), as in summary.json; DESIGN.md names them.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import warnings
from collections.abc import Callable, Mapping, Sequence
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from oscbudget.config.schema import Limit, MissionProfile
from oscbudget.errors import OscBudgetError, Problem, ProfileError, ResultsError, RunError

if TYPE_CHECKING:
    import pandas as pd

    from oscbudget.gating import Verdict
    from oscbudget.montecarlo.run import BudgetResult
    from oscbudget.report.compare import Comparison
    from oscbudget.studies.allocate import Allocation

#: the type `load_profile` returns: a validated profile, frozen, in SI
Profile = MissionProfile

#: progress(stage, done, total): called as a stage ("samples", "budget by contributor") advances
Progress = Callable[[str, int, int], None]

log = logging.getLogger("oscbudget")

#: the name a profile given as text is known by (a motion file it names is found in the current folder)
TEXT = "<text>"
#: a string longer than this is a profile's text, not a file's name (Linux's PATH_MAX)
MAX_PATH = 4096


class OscBudgetWarning(UserWarning):
    """What a run may do, but an engineer would want to hear of before trusting it."""


def load_profile(source: str | Path) -> Profile:
    """Read and validate a mission profile.

    Parameters
    ----------
    source : str or Path
        A profile's path, or its YAML text (a string holding a line break, or empty). A
        motion file the profile names is found beside the profile's file; for text, in the
        current folder.

    Returns
    -------
    Profile
        The profile, validated, converted to SI and frozen.

    Raises
    ------
    ProfileError
        Listing every problem, each with its key, its line and what was expected.
    """
    from oscbudget.config.profile import load_profile as load

    if isinstance(source, str) and (not source.strip() or "\n" in source or "\r" in source
                                    or len(source) > MAX_PATH):
        return load(TEXT, text=source)
    if not isinstance(source, str | Path):
        raise TypeError(f"load_profile: expected a path or the YAML text (str), got {type(source).__name__}")
    return load(source)


def _limits(limits: str | Path | Sequence[Mapping[str, Any] | Limit] | None,
            profile: MissionProfile | None) -> tuple[tuple[Limit, ...], str]:
    """Limits as the profile's reader makes them, and where they come from (for messages):
    None for the profile's own, a limits file's path, or a list of limits written as the
    profile writes them (``{metric, percentile, max | min, confidence}``, units as text)."""
    from oscbudget.config.profile import read_limits

    if limits is None:
        if profile is None:
            raise ValueError("no limits given, and no profile to take them from")
        return profile.limits, f"profile {profile.source}"
    if isinstance(limits, str) and ("\n" in limits or "\r" in limits):
        chosen, problems = read_limits("the limits given", limits)
        source = "the limits given"
    elif isinstance(limits, str | Path):
        chosen, problems = read_limits(limits)
        source = str(limits)
    elif isinstance(limits, Limit | Mapping) or (isinstance(limits, Sequence) and not isinstance(limits, bytes)):
        chosen, problems = _listed([limits] if isinstance(limits, Limit | Mapping) else list(limits))
        source = "the limits given"
    else:
        raise TypeError(f"limits: expected a limits file, its text, or a list of limits, got {type(limits).__name__}")
    if problems:
        raise ProfileError(problems, source=source)
    return chosen, source


def _listed(given: list[Any]) -> tuple[tuple[Limit, ...], list[Problem]]:
    """Limits given in Python, each a Limit or a mapping in the profile's syntax (read by the
    profile's own reader, so a unit is checked as it is in a profile), in their order."""
    import yaml

    from oscbudget.config.profile import read_limits

    out: list[Limit] = []
    problems: list[Problem] = []
    for i, lim in enumerate(given):
        if isinstance(lim, Limit):
            out.append(lim)
        elif not isinstance(lim, Mapping):
            problems.append(Problem(f"limits[{i}]", None, "expected a mapping {metric, percentile, max | min, "
                                    f"confidence}}, got {type(lim).__name__}"))
        else:
            text = yaml.safe_dump({"limits": [{str(k): _plain(v) for k, v in lim.items()}]}, sort_keys=False)
            read, found = read_limits("the limits given", text)
            # the lines are those of text nobody wrote: left out
            problems += [Problem(q.path.replace("limits[0]", f"limits[{i}]", 1), None, q.message) for q in found]
            out.extend(read)
    return (tuple(out) if not problems else ()), problems


def _plain(value: Any) -> Any:
    """A limit's value as YAML writes it: numpy's numbers as Python's, anything else as
    its text (which the limit's reader then judges)."""
    if isinstance(value, np.generic):
        return value.item()
    return value if value is None or isinstance(value, bool | int | float | str) else str(value)


def run(profile: Profile | str | Path, *, samples: int | None = None, seed: int | None = None,
        model: str | None = None, workers: int | None = None, scheduler: str | None = None,
        until_decided: bool = False, limits: str | Path | Sequence[Mapping[str, Any]] | None = None,
        max_samples: int | None = None, checkpoint: str | Path | None = None, resume: bool = False,
        progress: Progress | None = None) -> Run:
    """Run a profile's Monte Carlo, in memory: nothing is written unless `checkpoint` is given.

    Parameters
    ----------
    profile : Profile, str or Path
        The profile (`load_profile`), or its path or text.
    samples : int, optional
        Replaces run.samples [-].
    seed : int, optional
        Replaces run.seed [-].
    model : str, optional
        Replaces run.model: "analytic" or "ode".
    workers : int, optional
        Worker processes on this machine (default: this process, every core's thread).
        The workers are started afresh and import the calling script: in a script, call
        `run` under ``if __name__ == "__main__":``.
    scheduler : str, optional
        A Dask scheduler's address (tcp://host:port) to run the chunks on.
    until_decided : bool
        Grow the run look by look until every limit is decided, or `max_samples` (each
        look judged at its share of 1 - confidence, so that a wrong verdict stays as rare
        as one limit's confidence allows).
    limits : str, Path or list of dict, optional
        The limits `until_decided` judges: a limits file, or a list written as the
        profile's ``limits:`` (``{"metric": ..., "percentile": 95, "max": "1 mrad"}``);
        default the profile's.
    max_samples : int, optional
        The most samples `until_decided` grows to (default 16 times run.samples) [-].
    checkpoint : str or Path, optional
        A results folder (new, empty or oscbudget's own) that keeps each finished chunk in
        its ``.chunks``, so that a stopped run can be finished with `resume`; one run at a
        time holds it. The run reads its columns from there: a later run in the same
        folder replaces them (the first run's columns then raise ResultsError).
    resume : bool
        Load the chunks `checkpoint` holds instead of computing them again.
    progress : callable, optional
        ``progress(stage, done, total)`` as a stage advances.

    Returns
    -------
    Run
        The samples and what is made of them.

    Raises
    ------
    ProfileError
        The profile, with the overrides, cannot be run, or a limit names a metric it does
        not give.
    RunError
        The arguments contradict each other, or the scheduler cannot be reached.
    ResultsError
        `checkpoint` is not a folder oscbudget may write into.
    NumericalError
        A sample gave a NaN or an infinity.
    """
    from oscbudget.config.profile import run_problems
    from oscbudget.montecarlo.run import limit_problems, with_overrides

    if not isinstance(profile, MissionProfile):
        profile = load_profile(profile)
    _check_overrides(samples, seed, model, workers, max_samples)
    if scheduler and workers:
        raise RunError("give workers or scheduler, not both")
    if max_samples is not None and not until_decided:
        raise RunError("max_samples caps until_decided: give both")
    if limits is not None and not until_decided:
        raise RunError("limits are what until_decided judges: to judge a run, give them to gate(run, limits)")
    if resume and checkpoint is None:
        raise RunError("resume finishes the run a checkpoint folder holds: give checkpoint")
    if scheduler is not None and not isinstance(scheduler, str):
        raise RunError(f"scheduler: expected a Dask scheduler's address (tcp://host:port), got {scheduler!r}")
    prof = with_overrides(profile, samples=samples, seed=seed, model=model)
    chosen, source = _limits(limits, prof) if until_decided else ((), "")
    problems = run_problems(prof) + limit_problems(prof, prof.limits, "")
    if limits is not None and until_decided:
        problems += limit_problems(prof, chosen, source)
    if problems:
        raise ProfileError(problems, source=prof.source)
    if until_decided and not chosen:
        raise RunError("until_decided judges limits: give them in the profile's limits: list or as limits")
    if checkpoint is None:
        return _warned(prof, workers, scheduler, chosen, source, until_decided, max_samples, None, False, progress)
    from oscbudget.results.files import FolderLock
    from oscbudget.results.folder import ResultsFolder

    ResultsFolder(checkpoint).check_writable()
    lock = FolderLock(checkpoint)
    try:
        lock.acquire()  # one run at a time in a folder (a command's own run holds it already: re-entrant)
    except BlockingIOError:
        raise ResultsError(f"{checkpoint} is in use by another oscbudget process (pid and command: {lock.holder()}); "
                           "wait for it to finish, or choose another folder") from None
    try:
        return _warned(prof, workers, scheduler, chosen, source, until_decided, max_samples, checkpoint, resume,
                       progress)
    finally:
        lock.release()


def _warned(prof: MissionProfile, *args: Any) -> Run:
    """The profile's warnings (OscBudgetWarning), then its Monte Carlo (_monte_carlo's arguments)."""
    from oscbudget.config.profile import warnings_for

    for w in warnings_for(prof):
        warnings.warn(w, OscBudgetWarning, stacklevel=3)
    return _monte_carlo(prof, *args)


def _check_overrides(samples: int | None, seed: int | None, model: str | None, workers: int | None,
                     max_samples: int | None) -> None:
    """RunError for a value the command line's options would refuse."""
    from oscbudget.config.fields import MAX_SAMPLES

    def whole(name: str, value: int | None, lo: int, hi: int) -> None:
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | np.integer)
                                  or not lo <= value <= hi):
            raise RunError(f"{name}: expected a whole number from {lo:,} to {hi:,}, got {value!r}")

    whole("samples (run.samples)", samples, 1, MAX_SAMPLES)
    whole("seed (run.seed)", seed, 0, 2**63 - 1)
    whole("workers", workers, 1, 1024)
    whole("max_samples", max_samples, 1, MAX_SAMPLES)
    if model not in (None, "analytic", "ode"):
        raise RunError(f"model (run.model): expected 'analytic' or 'ode', got {model!r}")


def _monte_carlo(prof: MissionProfile, workers: int | None, scheduler: str | None, limits: tuple[Limit, ...],
                 source: str, until_decided: bool, max_samples: int | None, checkpoint: str | Path | None,
                 resume: bool, progress: Progress | None) -> Run:
    """The samples, on the backend asked for: grown look by look with until_decided."""
    import numba

    from oscbudget import gating
    from oscbudget.montecarlo.chunks import ChunkStore, MemoryStore
    from oscbudget.montecarlo.run import run_budget, with_overrides
    from oscbudget.results.folder import ResultsFolder

    store = ChunkStore(ResultsFolder(checkpoint).real) if checkpoint is not None else MemoryStore()
    backend = _backend(workers, scheduler)
    threads = numba.get_num_threads()
    if workers == 1:
        numba.set_num_threads(1)

    def grow(p: MissionProfile, again: bool) -> BudgetResult:
        n = p.run.samples

        def step(k: int, done: list[int] = [0]) -> None:  # noqa: B006  (one counter per grow)
            done[0] += k
            if progress is not None:
                progress("samples", done[0], n)
        return run_budget(p, progress=step, backend=backend, store=store, resume=again)

    try:
        if not until_decided:
            return Run(grow(prof, resume), progress=progress)
        specs = [{**s, "unit": gating.unit_of(s["metric"])} for s in gating.limit_specs(limits, source)]
        first = prof.run.samples
        cap = max_samples if max_samples is not None else gating.GROWTH * first
        if cap < first:
            raise RunError(f"max_samples {cap} is below the run's {first} samples: give at least {first}")
        schedule = gating.looks(first, cap)
        held = store.samples() if resume and isinstance(store, ChunkStore) else None
        now = [grow(with_overrides(prof, samples=max(first, min(held or first, cap))), resume)]

        def draw(n: int) -> Mapping[str, np.ndarray]:
            if n > now[-1].n:
                log.info("until decided: undecided at %d samples, growing to %d (look %d of %d)", now[-1].n, n,
                         schedule.index(n) + 1, len(schedule))
                now.append(grow(with_overrides(prof, samples=n), True))
            return now[-1].metrics

        # the looks before the samples the store holds do not stop the run (it is not cut back to them)
        earliest = next((j for j, n in enumerate(schedule) if n >= now[-1].n), len(schedule) - 1)
        k, verdicts = gating.until_decided(draw, specs, schedule, earliest=earliest)
        shares = gating.spending(schedule)
        sequential = {"looks": schedule, "shares": shares, "stopped_at": schedule[k], "share": shares[k],
                      "decided": all(v.verdict != gating.INCONCLUSIVE for v in verdicts),
                      "rule": "look k judges each limit at confidence 1 - (1 - c) (n_k - n_(k-1)) / n_max "
                              "(linear alpha spending); by Boole's inequality a wrong pass or a wrong fail has "
                              "probability at most 1 - c over all the looks"}
        return Run(now[-1], progress=progress, sequential=sequential, limits=(limits, source))
    finally:
        if backend is not None:
            backend.close()
        numba.set_num_threads(threads)


def _chunk_record(result: BudgetResult) -> str | None:
    """The record (run.json) of the chunk store a result reads its columns from, where that
    is a folder's (None: in memory; "" where it is gone)."""
    from oscbudget.montecarlo.chunks import ChunkStore

    store = result.chunks[0] if result.chunks is not None else None
    if not isinstance(store, ChunkStore):
        return None
    try:
        return (store.path / "run.json").read_text()
    except OSError:
        return ""


def _backend(workers: int | None, scheduler: str | None) -> Any:
    """The execution backend asked for (None: this process, every thread)."""
    from oscbudget.montecarlo import execution

    if scheduler:
        try:
            return execution.Dask(scheduler)
        except RuntimeError as exc:  # dask is not installed
            raise RunError(str(exc)) from None
        except (OSError, ValueError) as exc:
            raise RunError(f"scheduler {scheduler}: cannot reach the Dask scheduler ({exc}); give its address as "
                           "tcp://host:port") from None
    if workers is None or workers == 1:
        return None
    return execution.Processes(workers)


class Run:
    """A finished Monte Carlo, in memory: its samples, and what is made of them, each
    computed when first asked for.

    The budget table, the datasheet and the traces simulate again (the budget table once
    per contributor): they take longer than the samples' own columns. `write` makes all of
    them.

    Parameters
    ----------
    result : BudgetResult
        What `oscbudget.montecarlo.run.run_budget` returned.
    progress : callable, optional
        ``progress(stage, done, total)`` as a stage advances.
    sequential : dict, optional
        The looks of a run grown until decided (`run`'s until_decided).
    limits : tuple, optional
        (the limits, where they come from) that the looks judged.
    """

    def __init__(self, result: BudgetResult, *, progress: Progress | None = None,
                 sequential: dict | None = None, limits: tuple[tuple[Limit, ...], str] | None = None) -> None:
        self._result = result
        self._progress = progress
        self.sequential = sequential
        self._judged = limits
        #: the results folder the run was last written to (None: not written)
        self.folder: Path | None = None
        self._record = _chunk_record(result)

    def __repr__(self) -> str:
        p = self.profile
        return f"<oscbudget.Run {p.name!r}: {p.run.samples} samples, seed {p.run.seed}, {p.run.model} tier>"

    @property
    def profile(self) -> Profile:
        """The profile as run: the overrides applied, the ODE step chosen."""
        return self._result.profile

    @property
    def runtime_s(self) -> float:
        """The Monte Carlo's wall time [s]."""
        return self._result.runtime_s

    @property
    def metrics(self) -> Mapping[str, np.ndarray]:
        """Each metric's values, one per sample, by its name in DESIGN.md [SI]."""
        return self._data.metrics

    @property
    def _data(self) -> BudgetResult:
        """The run's result, whose columns a checkpointed run reads from its folder's chunks:
        ResultsError where those are no longer this run's (another run used the folder)."""
        if self._record is not None and _chunk_record(self._result) != self._record:
            where = getattr(self._result.chunks[0] if self._result.chunks else None, "path", "its folder")
            raise ResultsError(f"the chunks of this run in {where} were replaced or removed after it ran "
                               "(another run used the folder): run it again")
        return self._result

    @cached_property
    def samples(self) -> pd.DataFrame:
        """The rows of samples.parquet: ``sample``, ``input.<key>`` per drawn input, then
        the metrics [SI]."""
        from oscbudget.results.write import samples_table

        return samples_table(self._data).to_pandas()

    @cached_property
    def sensitivity(self) -> dict | None:
        """Each headline metric's sensitivity to each dispersed input (summary.json's
        ``sensitivity``): rank correlations and first-order indices with their intervals."""
        return self._sensitivity["sensitivity"]

    @cached_property
    def _sensitivity(self) -> dict:
        from oscbudget.results.write import sensitivity

        return sensitivity(self._data)

    @cached_property
    def budget(self) -> dict:
        """The budget table (summary.json's ``budget``): per contributor, its 1-sigma share
        of each headline metric, by simulating with it alone dispersed."""
        from oscbudget.studies.breakdown import budget_table, contributors

        total = len(contributors(self.profile))
        done = [0]

        def step(k: int) -> None:
            done[0] += k
            if self._progress is not None:
                self._progress("budget by contributor", done[0], total)
        return budget_table(self.profile, progress=step, everything=self.metrics)

    @cached_property
    def datasheet(self) -> dict:
        """The gyro's datasheet (summary.json's ``datasheet``): its coefficients at the
        nominal gyro and over the drawn gyros. The rate table needs the ODE tier: a run of
        the analytic tier leaves it to ``oscbudget datasheet``."""
        from oscbudget.studies.datasheet import REPORT_SAMPLES, datasheet

        p = self.profile
        return datasheet(p, min(p.run.samples, REPORT_SAMPLES), rate_table=p.run.model == "ode")

    @cached_property
    def traces(self) -> dict[str, np.ndarray]:
        """The histories of the first samples that the report draws (traces.npz) [SI]."""
        from oscbudget.studies.traces import traces

        return traces(self.profile)

    @property
    def summary(self) -> dict:
        """The content of summary.json (before a gate adds its verdicts): a copy, so that
        editing it changes nothing the run writes."""
        return copy.deepcopy(self._summary)

    @cached_property
    def _summary(self) -> dict:
        from oscbudget.results.write import summary_dict

        return summary_dict(self._data, self.budget, self.datasheet, sensitivity=self._sensitivity)

    def _written_in(self, folder: Path) -> bool:
        """Whether folder holds this run's results as it wrote them."""
        import json

        try:
            held = json.loads((folder / "summary.json").read_text())
        except (OSError, ValueError):
            return False
        held.pop("gate", None)
        return bool(held == json.loads(json.dumps(self._summary)))

    def write(self, outdir: str | Path) -> Path:
        """Write the results folder: summary.json, samples.parquet, traces.npz and
        profile.yaml, staged and swapped in whole (a folder holds the old results or the
        new, never half of each).

        Parameters
        ----------
        outdir : str or Path
            The results folder: new, empty or oscbudget's own (any other is refused).

        Returns
        -------
        Path
            The folder.

        Raises
        ------
        ResultsError
            The folder is not oscbudget's, or cannot be written.
        """
        from oscbudget.results.write import write_results

        write_results(self._data, outdir, summary=self._summary, traces=self.traces)
        self.folder = Path(outdir)
        return self.folder

    def report(self, outdir: str | Path | None = None, templates: str | Path | None = None) -> tuple[Path, Path]:
        """Write report.html and report.pdf into the results folder, the results first if
        they are not there yet.

        Parameters
        ----------
        outdir : str or Path, optional
            The results folder (default: where the run was written).
        templates : str or Path, optional
            A folder with report.html.j2 and report.typ.j2 to use instead of the shipped ones.

        Returns
        -------
        tuple of Path
            The HTML and the PDF report.
        """
        from oscbudget.report import write_report

        if outdir is None and self.folder is None:
            raise ValueError("give the results folder: the run has not been written")
        folder = Path(outdir) if outdir is not None else self.folder
        assert folder is not None
        if not self._written_in(folder):
            self.write(folder)
        return write_report(folder, templates)


def gate(source: Run | str | Path, limits: str | Path | Sequence[Mapping[str, Any]] | None = None, *,
         baseline: str | Path | None = None, tolerance: float = 0.05) -> Verdict:
    """Judge a run's limits: each passes when the confidence bound on its percentile is
    inside it, fails when the other bound is outside, and is inconclusive otherwise.

    A run grown until decided is judged at its last look's share of each confidence. A run
    that has been written, and a results folder, keep the verdicts in their summary.json,
    as ``oscbudget gate`` does.

    Parameters
    ----------
    source : Run, str or Path
        A run, or a results folder.
    limits : str, Path or list of dict, optional
        A limits file, or a list written as the profile's ``limits:``; default the profile's.
    baseline : str or Path, optional
        An earlier results folder: fail where a gated percentile grew the worse way by more
        than `tolerance`, significantly.
    tolerance : float
        The allowed relative change against the baseline [-].

    Returns
    -------
    Verdict
        The verdict (``passed``, ``verdict``, ``exit_code``) and each limit's.

    Raises
    ------
    ProfileError
        A limit is not valid.
    ResultsError
        The folder holds no results, or a limit names a metric they do not have.
    RunError
        The tolerance is not a fraction from 0 to 10 (or a per cent from 0 % to 1000 %).
    """
    from oscbudget.gating import gate_results, judge_run, record_verdict
    from oscbudget.results.folder import ResultsFolder

    tol = tolerance_of(tolerance)
    if isinstance(source, Run):
        prof = source.profile
        chosen, where = source._judged if limits is None and source._judged else _limits(limits, prof)
        verdict = judge_run(prof, source.metrics, chosen, where, baseline, tol, source.sequential)
        if source.folder is None:
            return verdict
        if not source._written_in(source.folder):
            return dataclasses.replace(verdict, warnings=[*verdict.warnings, f"the verdicts are not recorded in "
                                                          f"{source.folder}: it no longer holds this run's results"])
        return record_verdict(ResultsFolder(source.folder), verdict, source.sequential)
    if not isinstance(source, str | Path):
        raise TypeError(f"gate: expected a Run or a results folder (str or Path), got {type(source).__name__}")
    if limits is None:
        return gate_results(source, None, None, baseline, tol)
    return gate_results(source, *_limits(limits, None), baseline, tol)


def tolerance_of(value: float | str) -> float:
    """A baseline tolerance as a fraction: a number from 0 to 10, or a per cent as text
    ("5%", from 0 % to 1000 %); a bare number of 1 or more as text ("5") is refused, since
    it would be 500 %.

    Parameters
    ----------
    value : float or str
        The tolerance.

    Returns
    -------
    float
        The fraction [-].

    Raises
    ------
    RunError
        It is none of those.
    """
    import math

    text = value.strip() if isinstance(value, str) else None
    try:
        if text is not None:
            fraction = float(text[:-1]) / 100 if text.endswith("%") else float(text)
        elif isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
            raise TypeError
        else:
            fraction = float(value)
    except (TypeError, ValueError):
        raise RunError(f"tolerance: expected a per cent like 5% or a fraction like 0.05, got {value!r}") from None
    if text is not None and not text.endswith("%") and math.isfinite(fraction) and 1 <= fraction <= 1000:
        raise RunError(f"tolerance {value}: a bare number is a fraction ({fraction:g} would be {100 * fraction:g} %); "
                       f"write {fraction:g}% for {fraction:g} per cent, or {fraction / 100:g}")
    if not (math.isfinite(fraction) and 0 <= fraction <= 10):
        raise RunError(f"tolerance: expected a per cent from 0% to 1000% (or a fraction from 0 to 10), got {value!r}")
    return fraction + 0.0  # -0 is 0


def allocate(profile: Profile | str | Path, limits: str | Path | Sequence[Mapping[str, Any]] | None = None, *,
             vary: Sequence[str] = (), cost: Mapping[str, float] | None = None, samples: int | None = None,
             seed: int | None = None, model: str | None = None, workers: int | None = None,
             scheduler: str | None = None, max_samples: int | None = None, checkpoint: str | Path | None = None,
             resume: bool = False, progress: Progress | None = None) -> Allocation:
    """The budget inverted: the largest spreads of the named tolerances (sd, a uniform's
    half-width, a datasheet tol) at which every limit passes the gate, verified by a fresh
    gated run of the allocated profile with its own seed. The spreads only tighten, on one
    common scale, s_i = s_i,now exp(t / w_i), w_i the cost weight (a dear tolerance moves
    less); a profile whose limits already hold comes back unchanged. The rule:
    oscbudget.studies.allocate.

    Parameters
    ----------
    profile : Profile, str or Path
        The profile, or its path or text (its text is what allocated.yaml rewrites).
    limits : str, Path or list of dict, optional
        A limits file, or a list written as the profile's ``limits:``; default the profile's.
        Percentile limits (cep50 and cep95 among them).
    vary : sequence of str
        The tolerances to tighten, by their budget-table keys (``gyro.x_c``); default every
        normal, uniform or tolerance input the profile writes that reaches a limited metric
        (0.1 % of its variance or more in the budget table). The others keep their spreads.
    cost : mapping of str to float, optional
        A tolerance's cost weight w > 0 (default 1): w = 2 moves it half as far in log.
    samples, seed, model : optional
        Replace run.samples, run.seed and run.model for every run (the verification's seed
        is seed + k for verification k).
    workers, scheduler : optional
        As for `run`.
    max_samples : int, optional
        The most samples a gated run grows to (default 16 times run.samples) [-].
    checkpoint : str or Path, optional
        A folder for the runs' chunks (CHECKPOINT/runs/<stage>), so that `resume` finishes
        a stopped allocation without computing its finished chunks again.
    resume : bool
        Load the chunks `checkpoint` holds.
    progress : callable, optional
        ``progress(stage, done, total)`` as each run advances.

    Returns
    -------
    Allocation
        ``status`` (allocated, unchanged, floor, unverified), ``exit_code``, ``table()``,
        ``as_dict()`` (allocation.json), ``text`` (allocated.yaml), ``write(outdir)``.

    Raises
    ------
    ProfileError
        The profile or a limit is not valid, or a key of vary or cost is not a dispersed
        input (or not one whose spread can be scaled).
    RunError
        The arguments contradict each other, or a limit is on drms, twice_drms or cep_rate.
    """
    from oscbudget import gating
    from oscbudget.montecarlo.run import with_overrides
    from oscbudget.studies import allocate as study

    if not isinstance(profile, MissionProfile):
        profile = load_profile(profile)
    _check_overrides(samples, seed, model, workers, max_samples)
    if scheduler and workers:
        raise RunError("give workers or scheduler, not both")
    prof = with_overrides(profile, samples=samples, seed=seed, model=model)
    chosen, source = _limits(limits, prof)
    if not chosen:
        raise RunError("allocate meets limits: give them in the profile's limits: list or as limits")
    named, skipped = study.tolerances(prof, vary, cost)
    first = prof.run.samples
    cap = max_samples if max_samples is not None else gating.GROWTH * first
    if cap < first:
        raise RunError(f"max_samples {cap} is below the run's {first} samples: give at least {first}")
    share = gating.spending(gating.looks(first, cap))[0]  # of each limit's 1 - confidence, at the first look
    folder = Path(checkpoint) if checkpoint is not None else None
    given: Any = limits  # as given (None: the profile's, which every profile allocate makes keeps): named in messages

    def runner(p: MissionProfile, stage: str, s: int, gated: bool) -> tuple[Run, Verdict]:
        r = run(p, seed=s, workers=workers, scheduler=scheduler, until_decided=gated, limits=given if gated else None,
                max_samples=cap if gated else None, checkpoint=folder / "runs" / stage if folder else None,
                resume=resume, progress=progress)
        return r, gate(r, None if gated else given)

    return study.allocate(prof, chosen, named, runner, first_look=[gating.spent(lim.confidence, share) for lim in chosen],
                          by_default=not vary, skipped=skipped, limits_source=source, say=log.info)


def compare(a: str | Path, b: str | Path, *, pair: bool = True) -> Comparison:
    """Compare two results folders: for each headline metric both runs have, A's and B's
    mean, P50 and P95 with their intervals, and the difference B - A of each with its 95 %
    interval.

    The difference is paired (the interval of the differences b_i - a_i, much narrower) when
    the runs share their random numbers: the same seed, the same sample count, inputs drawn
    the same way, every dispersed input both have at the same position in their sampling
    order, and the same random sources; otherwise it is the two-sample interval.
    `Comparison.paired` and `Comparison.why` say which, and why. A run compared with itself
    gives differences of exactly 0, each interval from 0 to 0.

    Parameters
    ----------
    a, b : str or Path
        The results folders of runs A and B (each read under its lock, not while a run
        writes it).
    pair : bool
        Use the paired intervals where the runs pair; False for the two-sample intervals
        always (to see what pairing gains).

    Returns
    -------
    Comparison
        The comparison, in memory: `Comparison.write` writes comparison.json and its report.

    Raises
    ------
    ResultsError
        A folder holds no results, or results that are not whole, or is in use; or the two
        have no headline metric in common.
    """
    from oscbudget.report.compare import compare_folders

    for name, given in (("a", a), ("b", b)):
        if not isinstance(given, str | Path):
            raise TypeError(f"compare: {name} is a results folder (str or Path), got {type(given).__name__}")
    return compare_folders(a, b, pair=pair)


__all__ = ["OscBudgetError", "OscBudgetWarning", "Profile", "Run", "RunError", "allocate", "compare", "gate",
           "load_profile", "run", "tolerance_of"]
