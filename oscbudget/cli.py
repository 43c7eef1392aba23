"""Command line: parse, call one core function, map errors to exit codes.

Exit codes: 0 success; 1 gate failed; 2 bad input or usage; 3 gate inconclusive; 4 a failure
nobody foresaw (one line, the traceback in a file); 128 + signum stopped by a signal (130
Ctrl-C, 143 SIGTERM, 129 SIGHUP), the finished chunks kept for --resume.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import click

from oscbudget import __version__
from oscbudget.errors import NumericalError, ProfileError, ResultsError, RunError, Terminated, WorkerLost
from oscbudget.results.files import MARKER, FolderLock, write_named

EXIT_BAD_INPUT = 2
#: a failure nobody foresaw (one line on stderr, the traceback in a file)
EXIT_UNFORESEEN = 4


def _fail(message: str) -> NoReturn:
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def _profile_errors(exc: ProfileError) -> NoReturn:
    click.echo(f"{exc.source}: {len(exc.problems)} problem(s)", err=True)
    for p in exc.problems:
        click.echo(f"  {p}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def _lock(folder: Path, writable: bool = True) -> FolderLock:
    """The results folder's lock for this process (files.FolderLock), or exit 2 naming who holds
    it. Where nothing can be written beside the folder and writable is False (a gate judging
    results it may not write), no lock is needed: no run can write there either."""
    lock = FolderLock(folder, reentrant=True)  # the command's run (oscbudget.api.run) takes it again
    try:
        return lock.acquire()
    except BlockingIOError:
        _fail(f"{folder} is in use by another oscbudget process (pid and command: {lock.holder()}); wait for it to "
              "finish, or choose another -o")
    except OSError as exc:
        if not writable:
            return lock
        _fail(f"cannot write beside {folder}: {exc.strerror or exc}; choose a folder you can write in")
    raise AssertionError("unreachable")


def _overwrites(path: str, inputs: tuple[str | None, ...], folders: tuple[str | Path | None, ...]) -> str | None:
    """What of the user's a file option (--json, --junit, GITHUB_STEP_SUMMARY) would replace:
    an input the command reads (the profile, the limits file), or a file of a results folder
    that is not one an option writes (summary.json, the marker, the chunks); None if nothing."""
    from oscbudget.results.files import CHUNKS
    from oscbudget.results.folder import RESULT_FILES

    target = Path(os.path.realpath(path))
    for given in inputs:
        if given and target == Path(os.path.realpath(given)):
            return f"it is {given}, which this command reads"
    for folder in folders:
        real = Path(os.path.realpath(folder)) if folder else None
        if real is None:
            continue
        if real / CHUNKS in target.parents or (target.parent == real and (target.name in RESULT_FILES
                                                                           or target.name.startswith("."))):
            return f"it is {target.name} of the results in {folder}"
    return None


def _format_value(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def summary_table(summary: dict) -> str:
    """The table `run` prints: one line per metric, SI units.

    Parameters
    ----------
    summary : dict
        summary.json.

    Returns
    -------
    str
        A plain-text table, one row a line.
    """
    head = f"{'metric':38s} {'unit':6s} {'mean':>10s} {'P50':>10s} {'P95':>10s} {'P95 95% CI':>23s} {'P99':>10s} {'max':>10s}"
    lines = [head, "-" * len(head)]
    for name, m in summary["metrics"].items():
        lo, hi = m["p95_ci"]
        ci = f"[{_format_value(lo)}, {_format_value(hi)}]"
        lines.append(f"{name:38s} {m['unit']:6s} {m['mean']:10.4g} {m['p50']:10.4g} {m['p95']:10.4g} "
                     f"{ci:>23s} {m['p99']:10.4g} {m['max']:10.4g}")
    return "\n".join(lines)


def consistency_line(summary: dict) -> str | None:
    """One line on the Kalman filter's consistency (aided runs).

    Parameters
    ----------
    summary : dict
        summary.json.

    Returns
    -------
    str or None
    """
    c = summary.get("consistency")
    if not c:
        return None
    if not c["assessed"]:
        return f"Kalman filter: consistency not assessed ({c['reason']})"
    lo, hi = c["nees_bounds"]
    worst = max(((v, k) for k, v in c["mc_rms_over_sigma"].items() if v is not None), default=(float("nan"), "-"))
    verdict = "consistent" if c["consistent"] else "INCONSISTENT: its covariance does not describe its errors"
    tests = "; ".join(f"{t['stretch']} {t['mean']:.3g} [{t['ci'][0]:.3g}, {t['ci'][1]:.3g}] (p {t['p_value']:.2g})"
                      for t in c["stretches"])
    return (f"Kalman filter: mean NEES over {c['samples']} samples against {c['dof']} states: {tests}; "
            f"per epoch inside its {c['confidence']:.0%} bounds [{lo:.3g}, {hi:.3g}] at {c['epochs_inside_bounds']:.1%} "
            f"of {c['epochs']} epochs; worst MC RMS / sigma {worst[0]:.3g} ({worst[1]}): {verdict}")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="oscbudget")
def cli() -> None:
    """Monte-Carlo error budgets for the oscillogyro in an inertial navigation system.

    Describe a gyro (its build tolerances) and a mission (its accelerations) in a YAML
    profile; oscbudget samples the tolerances, computes each sample's indicated gyro error
    and the navigation error it causes (the seed's single-axis Schuler loop, or a two-axis
    platform with Earth rate), aided by a Kalman filter on position or velocity fixes when
    the profile asks for it, and reports percentiles and the filter's consistency.
    """


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default=None,
              help="Results folder (default: results/<profile name>). Replaced only if it holds oscbudget results.")
@click.option("--samples", type=click.IntRange(1, 100_000_000), default=None, help="Monte-Carlo samples (overrides run.samples).")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None, help="Random seed (overrides run.seed).")
@click.option("--model", type=click.Choice(["analytic", "ode"]), default=None,
              help="Gyro model tier: analytic (exact linear solution) or ode (full nonlinear equation).")
@click.option("--workers", type=click.IntRange(1, 1024), default=None,
              help="Worker processes on this machine (one thread each); default: this process, every core's thread.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="A Dask scheduler (tcp://host:port) to run the chunks on; needs pip install 'oscbudget[dask]'.")
@click.option("--no-report", is_flag=True, help="Write the results files only, no HTML/PDF report.")
@click.option("--templates", type=click.Path(file_okay=False), default=None,
              help="Folder with report.html.j2 and report.typ.j2 to use instead of the shipped templates.")
@click.option("--gate", "do_gate", is_flag=True,
              help="Then gate the results against the limits (as `oscbudget gate`); exit 0 pass, 1 fail, 3 inconclusive.")
@click.option("--limits", type=click.Path(dir_okay=False), default=None,
              help="With --gate: a YAML file whose `limits:` list replaces the profile's.")
@click.option("--junit", type=click.Path(dir_okay=False), default=None, help="With --gate: write JUnit XML here.")
@click.option("--resume", is_flag=True,
              help="Finish a run that was stopped (Ctrl-C, a kill, power loss) in OUTDIR: its finished chunks are "
                   "loaded, not recomputed; or grow a finished run: with --samples N above its own, samples M .. N-1 "
                   "are added and the results are those of one run of N samples, bit for bit. Refused if OUTDIR's "
                   "run is of another profile or seed.")
@click.option("--until-decided", is_flag=True,
              help="With --gate: grow the run (N, 2N, 4N, .. samples) until every limit is pass or fail, or "
                   "--max-samples is reached; each look spends a share of the limit's 1 - confidence (linear "
                   "alpha spending) so that the chance of a wrong verdict stays within it.")
@click.option("--max-samples", type=click.IntRange(1, 100_000_000), default=None,
              help="With --until-decided: the most samples the run grows to (default 16 x its own).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no table.")
def run(profile: str, outdir: str | None, samples: int | None, seed: int | None, model: str | None,
        workers: int | None, scheduler: str | None, no_report: bool, templates: str | None, do_gate: bool,
        limits: str | None, junit: str | None, resume: bool, until_decided: bool, max_samples: int | None,
        quiet: bool) -> None:
    """Run the Monte-Carlo budget of PROFILE: write summary.json (with the budget table by
    contributor), samples.parquet, traces.npz and profile.yaml, gate them if asked, then
    write report.html and report.pdf unless --no-report. One run at a time holds OUTDIR; a
    second is refused."""

    if scheduler and workers:
        _fail("give --workers or --scheduler, not both")
    if until_decided and not do_gate:
        _fail("--until-decided grows the run until the gate decides: give it with --gate")
    if max_samples is not None and not until_decided:
        _fail("--max-samples caps --until-decided: give it with --gate --until-decided")
    if (limits or junit) and not do_gate:
        _fail("--limits and --junit act with --gate: give --gate, or leave them out")
    target = Path(outdir) if outdir else Path("results") / Path(profile).stem
    clobbered = _overwrites(junit, (profile, limits), (target,)) if junit else None
    if clobbered:
        _fail(f"--junit {junit}: {clobbered}; choose another path")
    lock = _lock(target)  # one run at a time in a folder, held to the end (gate and report included)
    try:
        code = _run(_RunRequest(profile, target, samples, seed, model, workers, scheduler, no_report, templates,
                                do_gate, limits, junit, resume, until_decided, max_samples, quiet))
    finally:
        lock.release()
    sys.exit(code)


@dataclass(frozen=True)
class _RunRequest:
    """What `oscbudget run` was asked for (its options, the folder resolved)."""

    profile: str
    target: Path
    samples: int | None
    seed: int | None
    model: str | None
    workers: int | None
    scheduler: str | None
    no_report: bool
    templates: str | None
    do_gate: bool
    limits: str | None
    junit: str | None
    resume: bool
    until_decided: bool
    max_samples: int | None
    quiet: bool


def _run(req: _RunRequest) -> int:
    """The run itself, on oscbudget's Python interface (oscbudget.api): load the profile
    and check everything the run will need (its limits included), run the chunks
    (resumable, kept in the results folder), write the results, gate them if asked, then
    the report. Every way it can stop ends in a message and its exit code, with what was
    finished kept for --resume; a report that fails leaves the results, the chunks and the
    gate's verdict as they are. Returns the exit code."""
    from oscbudget import api
    from oscbudget.montecarlo.chunks import FOLDER
    from oscbudget.results.folder import ResultsFolder

    target = req.target
    created = not target.exists()
    finished = False  # the Monte Carlo's chunks are all in the results folder
    chunks = ResultsFolder(target).real / FOLDER
    show = not req.quiet and sys.stderr.isatty()
    bars = _Bars(show)
    try:
        with _said(req.quiet):
            prof = api.load_profile(req.profile)
            if req.do_gate:
                _gated_limits(prof, req.limits)
            if show:
                click.echo("(the first run on a machine compiles the kernels, 20 - 60 s; later runs load them)",
                           err=True)
            run = api.run(prof, samples=req.samples, seed=req.seed, model=req.model, workers=req.workers,
                          scheduler=req.scheduler, until_decided=req.until_decided,
                          limits=req.limits if req.until_decided else None,  # else the gate's, after the write
                          max_samples=req.max_samples, checkpoint=target, resume=req.resume, progress=bars)
            finished = True
            run.write(target)
        bars.close()
    except (KeyboardInterrupt, WorkerLost) as exc:
        bars.close()
        done = _chunks_done(chunks)
        kept = (f"{done} finished chunks are kept in {target}/{FOLDER}; run the same command with --resume to "
                "finish without recomputing them")
        if isinstance(exc, WorkerLost):
            _fail(f"{exc}; {kept}")
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        click.echo(f"\n{signal.Signals(signum).name}: stopped; {kept}", err=True)
        return 128 + signum
    except (ProfileError, RunError, NumericalError, OSError, MemoryError) as exc:  # OSError: ResultsError
        bars.close()
        if finished and isinstance(exc, (OSError, MemoryError)):  # the samples are done: kept for --resume
            _fail(f"{_why(exc, target)}; the run's {_chunks_done(chunks)} chunks are kept in "
                  f"{target}/{FOLDER}: the same command with --resume writes the results without recomputing them")
        if not req.resume:  # nothing of this run is kept
            shutil.rmtree(chunks, ignore_errors=True)
            if created and target.is_dir() and {e.name for e in target.iterdir()} <= {MARKER}:
                shutil.rmtree(target)  # the folder this run made, holding only its marker
        if isinstance(exc, ProfileError):
            _profile_errors(exc)
        _fail(_why(exc, target))
    prof = run.profile
    if not req.quiet:
        click.echo(f"{prof.name}: {prof.run.samples} samples, seed {prof.run.seed}, {prof.run.model} tier, "
                   f"{prof.gyro.mode} mode, {run.runtime_s:.1f} s")
    code = _after_run(req, run)
    return code if req.no_report else _report(run, req.templates, code)


class _Bars:
    """The progress bars of a run on stderr (hidden unless shown): one per stage the
    interface reports (oscbudget.api.Progress), a new one when a stage begins again (a run
    grown until decided)."""

    def __init__(self, show: bool) -> None:
        self.show = show
        self.bar: Any = None
        self.key: tuple[str, int] | None = None
        self.done = 0

    def __call__(self, stage: str, done: int, total: int) -> None:
        if (stage, total) != self.key or done < self.done:
            self.close()
            label = f"samples (of {total})" if stage == "samples" else stage
            self.bar = click.progressbar(length=total, label=label, file=sys.stderr, hidden=not self.show)
            self.bar.__enter__()
            self.key, self.done = (stage, total), 0
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None
        self.key = None


@contextmanager
def _said(quiet: bool) -> Iterator[None]:
    """The interface's warnings as `warning: ...` lines on stderr, as they come, and its
    log (a run grown until decided says each growth) unless quiet."""
    import logging
    import warnings

    from oscbudget.api import OscBudgetWarning, log

    class Echo(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            click.echo(record.getMessage(), err=True)

    handler = Echo(logging.INFO)
    level = log.level
    if not quiet:
        log.addHandler(handler)
        log.setLevel(logging.INFO)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", OscBudgetWarning)
            warnings.showwarning = lambda message, *_: click.echo(f"warning: {message}", err=True)
            yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)


def _chunks_done(chunks: Path) -> int:
    """How many finished chunks the folder's chunk store holds."""
    from oscbudget.montecarlo.chunks import ChunkStore

    return ChunkStore(chunks.parent).done() if chunks.exists() else 0


def _report(run: Any, templates: str | None, code: int) -> int:
    """The run's report, last: one that fails says so and leaves the results, their chunks
    and the gate's verdict as they are. The exit code: the gate's where it failed or was
    inconclusive (the verdict stands), else 2 for a template's failure, 4 for one nobody
    foresaw."""
    target = run.folder
    try:
        run.report(target, templates)
    except ResultsError as exc:
        click.echo(f"error: the report was not written: {exc}; the results are written in {target}, and "
                   f"`oscbudget report {target}` writes it", err=True)
        return code or EXIT_BAD_INPUT
    except Exception as exc:
        click.echo(f"error: the report was not written, an unforeseen failure ({type(exc).__name__}: {exc}); "
                   f"{_traceback_file()}; the results are written in {target}; please report it", err=True)
        return code or EXIT_UNFORESEEN
    return code


def _why(exc: BaseException, target: Path) -> str:
    """What a failure to finish a run says: a results error as it is, an OSError as what
    could not be written where, running out of memory as how much the process may take."""
    if isinstance(exc, MemoryError):
        from oscbudget.montecarlo.run import memory_available

        return (f"out of memory ({exc or 'MemoryError'}): this process may use about "
                f"{memory_available() / 1e9:.3g} GB (its limits: ulimit -v, the cgroup's memory.max, the machine); "
                "use a longer run.output_step, fewer samples per worker (--workers), or a machine with more")
    if isinstance(exc, OSError) and not isinstance(exc, ResultsError):
        return (f"cannot write the results in {target}: {exc.strerror or exc}"
                + (f" ({exc.filename})" if getattr(exc, "filename", None) else ""))
    return str(exc)


def _read_limits(path: str) -> Any:
    """A limits file's limits, or exit 2 with its problems."""
    from oscbudget.config.profile import read_limits

    chosen, problems = read_limits(path)
    if problems:
        _profile_errors(ProfileError(problems, source=path))
    return chosen


def _gated_limits(prof: Any, limits: str | None) -> None:
    """Before the Monte Carlo of `run --gate`: exit 2 where there are no limits to gate, or
    the --limits file has problems."""
    chosen = _read_limits(limits) if limits else prof.limits
    if not chosen:
        _fail("no limits to gate: give them in the profile's limits: list or with --limits FILE")


def _after_run(req: _RunRequest, run: Any) -> int:
    """What a finished run says (unless quiet), its warnings, and the gate's verdict if asked;
    returns the exit code (the gate's, else 0)."""
    target = req.target
    summary = run.summary
    if not req.quiet:
        click.echo(summary_table(summary))
        line = consistency_line(summary)
        if line:
            click.echo(line)
        click.echo(f"results in {target}/")
    cons = summary.get("consistency") or {}
    if cons.get("assessed") and not cons["consistent"]:
        click.echo("warning: the Kalman filter is inconsistent (its samples' mean NEES is not the number of states it "
                   "assesses); its aided errors "
                   "are what the filter achieves, its covariance is not to be trusted; see consistency in "
                   "summary.json", err=True)
    agreement = summary.get("tier_agreement") or {}
    if agreement.get("compared") and not agreement["agree"]:
        worst = [f"{k} ({v['samples_outside']} samples)" for k, v in agreement["metrics"].items() if v["samples_outside"]]
        click.echo("warning: the ODE and analytic tiers disagree beyond tolerance for " + ", ".join(worst)
                   + "; see tier_agreement in summary.json", err=True)
    if req.do_gate:
        return _gate(run, req.limits, req.junit, None, 0.05, inputs=(req.profile,))
    return 0


def _tolerance(text: str) -> float:
    """--tolerance as a fraction (oscbudget.api.tolerance_of): '5%' or 0.05; a bare 5, which
    would be 500 %, is refused."""
    from oscbudget.api import tolerance_of

    try:
        return tolerance_of(text)
    except RunError as exc:
        _fail(f"--{exc}")


def _gate(source: Any, limits: str | None, junit: str | None, baseline: str | None, tolerance: float,
          inputs: tuple[str, ...] = ()) -> int:
    """Judge a results folder, or a run written to one (oscbudget.api.gate, which keeps the
    verdicts in its summary.json), say the verdicts, write the JUnit file and the step
    summary (neither over an input or a results file: inputs are the files the command read
    beside the limits); returns the gate's exit code."""
    from oscbudget import api, gating
    from oscbudget.results.folder import ResultsFolder

    outdir = str(source.folder) if isinstance(source, api.Run) else source
    sequential = source.sequential if isinstance(source, api.Run) else None
    guarded = ((*inputs, limits), (outdir, baseline))
    clobbered = _overwrites(junit, *guarded) if junit else None
    if clobbered:
        _fail(f"--junit {junit}: {clobbered}; choose another path")
    try:
        res = api.gate(source, limits, baseline=baseline, tolerance=tolerance)
    except ProfileError as exc:
        _profile_errors(exc)
    except ResultsError as exc:
        _fail(str(exc))
    click.echo(gating.table(res.limits))
    for r in res.regressions:
        click.echo(r.message(tolerance))
    for w in res.warnings:
        click.echo(f"warning: {w}", err=True)
    for v in res.limits:
        if v.verdict != gating.PASS:
            click.echo(v.message(), err=True)
    if sequential is not None:
        click.echo(f"until decided: looks at {', '.join(map(str, sequential['looks']))} samples; stopped at "
                   f"{sequential['stopped_at']}, " + ("every limit decided" if sequential["decided"] else
                                                      "the cap, with limits undecided")
                   + f"; this look judged at {sequential['share']:.3g} of each limit's 1 - confidence")
    if junit:  # whole or not at all: a CI job never reads half a report
        try:
            written = write_named(junit, gating.junit(res.limits, res.regressions, tolerance, res.name))
            if written.parent == ResultsFolder(outdir).real:  # a file of ours in the results
                ResultsFolder(outdir).claim([written.name])
        except OSError as exc:
            _fail(f"--junit {junit}: cannot write it ({exc.strerror or exc}); the gate's verdict was "
                  f"{res.verdict.upper()}")
    step = os.environ.get("GITHUB_STEP_SUMMARY")
    clobbered = _overwrites(step, *guarded) if step else None
    if clobbered:
        click.echo(f"warning: GITHUB_STEP_SUMMARY={step}: {clobbered}; the gate's table is not appended", err=True)
    elif step:
        try:
            write_named(step, gating.markdown(res.limits, res.regressions, tolerance, res.name), append=True)
        except OSError as exc:  # the runner's summary file: not the verdict's business
            click.echo(f"warning: GITHUB_STEP_SUMMARY={step}: cannot append the gate's table "
                       f"({exc.strerror or exc})", err=True)
    click.echo(f"gate: {res.verdict.upper()}")
    return res.exit_code


@cli.command("gate")
@click.argument("outdir", type=click.Path(file_okay=False))
@click.option("--limits", type=click.Path(dir_okay=False), default=None,
              help="A YAML file whose `limits:` list (the profile's format) replaces the profile's limits.")
@click.option("--junit", type=click.Path(dir_okay=False), default=None,
              help="Write JUnit XML: one testcase per limit (and per baseline comparison).")
@click.option("--baseline", type=click.Path(file_okay=False), default=None,
              help="An earlier results folder: fail where a gated metric's percentile grew the worse way by more "
                   "than --tolerance and significantly (bootstrap interval and an exceedance test).")
@click.option("--tolerance", default="5%", show_default=True,
              help="Allowed relative change against --baseline: a per cent (5%) or a fraction below 1 (0.05).")
def gate_command(outdir: str, limits: str | None, junit: str | None, baseline: str | None, tolerance: str) -> None:
    """Judge OUTDIR's results against their limits: each limit passes when the upper
    confidence bound on its percentile is below it (max), fails when the lower bound is above
    it, and is inconclusive otherwise, with the samples that would decide it. Exit 0 pass,
    1 fail, 3 inconclusive, 2 bad input. The verdicts go into summary.json; with
    GITHUB_STEP_SUMMARY set, a Markdown table is appended to it."""
    lock = _lock(Path(outdir), writable=False)  # not while a run writes the folder
    try:
        code = _gate(outdir, limits, junit, baseline, _tolerance(tolerance))
    finally:
        lock.release()
    sys.exit(code)


@cli.command()
@click.argument("outdir", type=click.Path(file_okay=False))
@click.option("--templates", type=click.Path(file_okay=False), default=None,
              help="Folder with report.html.j2 and report.typ.j2 to use instead of the shipped templates.")
def report(outdir: str, templates: str | None) -> None:
    """Rebuild OUTDIR/report.html and OUTDIR/report.pdf from the results saved there."""
    from oscbudget.report import write_report

    lock = _lock(Path(outdir))
    try:
        html, pdf = write_report(outdir, templates)
    except ResultsError as exc:
        _fail(str(exc))
    except (OSError, KeyError, ValueError) as exc:
        _fail(f"{outdir}: the saved results cannot be read ({type(exc).__name__}: {exc})")
    finally:
        lock.release()
    click.echo(f"wrote {html} and {pdf}")


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--limits", type=click.Path(dir_okay=False), default=None,
              help="A YAML file whose `limits:` list (the profile's format) is to be met; default the profile's.")
@click.option("--vary", multiple=True, metavar="KEY",
              help="A tolerance to tighten, by its budget-table key (gyro.x_c), again for each; default every normal, "
                   "uniform or tolerance input the profile writes that reaches a limited metric (0.1 % of its "
                   "variance or more in the budget table). Those not named keep their spreads.")
@click.option("--cost", multiple=True, metavar="KEY=WEIGHT",
              help="A tolerance's cost weight (default 1): its spread moves as exp(t / WEIGHT), so a dear one "
                   "(WEIGHT 2) moves half as far in log.")
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default=None,
              help="Folder for allocated.yaml, allocation.json and report.html / report.pdf, and the runs' chunks in "
                   "runs/ (default: results/<profile name>-allocated). New, empty or an earlier allocation.")
@click.option("--samples", type=click.IntRange(1, 100_000_000), default=None,
              help="Monte-Carlo samples of each run (overrides run.samples).")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=None,
              help="Random seed (overrides run.seed); verification k runs with seed + k.")
@click.option("--max-samples", type=click.IntRange(1, 100_000_000), default=None,
              help="The most samples a gated run grows to (default 16 x its own).")
@click.option("--workers", type=click.IntRange(1, 1024), default=None,
              help="Worker processes on this machine (one thread each); default: this process, every core's thread.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="A Dask scheduler (tcp://host:port) to run the chunks on; needs pip install 'oscbudget[dask]'.")
@click.option("--resume", is_flag=True,
              help="Finish an allocation that was stopped in OUTDIR: the finished chunks of its runs are loaded, not "
                   "recomputed (the search is deterministic, so it takes the same steps again).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no table.")
def allocate(profile: str, limits: str | None, vary: tuple[str, ...], cost: tuple[str, ...], outdir: str | None,
             samples: int | None, seed: int | None, max_samples: int | None, workers: int | None,
             scheduler: str | None, resume: bool, quiet: bool) -> None:
    """The budget inverted: for each tolerance named, the largest spread (sd, the half-width
    of a uniform, a datasheet tol) at which every limit passes the gate. The spreads move
    together, each in proportion to its cost weight; nothing is loosened, and a profile
    whose limits already hold is returned unchanged. The search reweights today's samples
    and then verifies with a fresh run of the allocated profile (seed + 1), gated until
    decided, tightening and trying again where it does not pass.

    Exit 0 allocated (or unchanged); 3 no allocation can meet a limit (the message names the
    source that sets the floor), or the last verification inconclusive; 1 the last
    verification failed; 2 bad input."""
    from oscbudget import api
    from oscbudget.report.allocate import refused

    weights = {}
    for item in cost:
        key, sep, value = item.partition("=")
        try:
            w = float(value)
        except ValueError:
            w = math.nan
        if not sep or not 0 < w < math.inf:
            _fail(f"--cost {item}: expected KEY=WEIGHT with a weight above 0, like gyro.x_c=2")
        weights[key.strip()] = w
    if scheduler and workers:
        _fail("give --workers or --scheduler, not both")
    target = Path(outdir) if outdir else Path("results") / f"{Path(profile).stem}-allocated"
    why = refused(target)
    if why:
        _fail(f"{target} {why}; choose another -o")
    import logging

    show = not quiet and sys.stderr.isatty()
    bars = _Bars(show)

    class Closing(logging.Handler):  # a stage's line on a line of its own, the last run's bar ended first
        def emit(self, record: logging.LogRecord) -> None:
            bars.close()

    closing = Closing(logging.INFO)
    api.log.addHandler(closing)  # before _said's, which echoes the line
    lock = _lock(target)
    try:
        with _said(quiet):
            found = api.allocate(profile, limits, vary=vary, cost=weights, samples=samples, seed=seed,
                                 max_samples=max_samples, workers=workers, scheduler=scheduler, checkpoint=target,
                                 resume=resume, progress=bars)
        bars.close()
        found.write(target)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (Terminated)
        bars.close()
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        click.echo(f"\n{signal.Signals(signum).name}: stopped; the finished chunks are kept in {target}/runs: the "
                   "same command with --resume goes on without recomputing them", err=True)
        sys.exit(128 + signum)
    except ProfileError as exc:
        bars.close()
        _profile_errors(exc)
    except (RunError, ResultsError, NumericalError, WorkerLost) as exc:
        bars.close()
        _fail(str(exc))
    finally:
        api.log.removeHandler(closing)
        lock.release()
    if not quiet:
        click.echo(found.table())
    for line in found.skipped:
        click.echo(f"note: {line}", err=True)
    click.echo(found.message(), err=found.exit_code != 0)
    click.echo(f"wrote {target}/")
    sys.exit(found.exit_code)


@cli.command("compare")
@click.argument("dir_a", type=click.Path(file_okay=False))
@click.argument("dir_b", type=click.Path(file_okay=False))
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default=None,
              help="Folder for comparison.json, report.html and report.pdf (default: results/<A>-vs-<B>, from the "
                   "folders' names). New, empty or an earlier comparison; never a run's results folder.")
@click.option("--unpaired", is_flag=True,
              help="The two-sample intervals even where the runs share their random numbers (to see what pairing "
                   "gains).")
@click.option("--templates", type=click.Path(file_okay=False), default=None,
              help="Folder with compare.html.j2 and compare.typ.j2 to use instead of the shipped templates.")
@click.option("-q", "--quiet", is_flag=True, help="No table.")
def compare_command(dir_a: str, dir_b: str, outdir: str | None, unpaired: bool, templates: str | None,
                    quiet: bool) -> None:
    """Compare two results folders, A and B: for each headline metric both have, A's and B's
    mean, P50 and P95 with their intervals, and the difference B - A of each with its 95 %
    interval. The difference is paired (the interval of the per-sample differences) when the
    runs share their random numbers: the same seed, sample count and draws (dispersed inputs
    at the same positions, the same random sources); otherwise it is the two-sample interval.
    Writes comparison.json, report.html and report.pdf into OUTDIR, all three or none."""
    from oscbudget import api

    def name(folder: str) -> str:
        return Path(os.path.realpath(folder)).name

    target = Path(outdir) if outdir else Path("results") / f"{name(dir_a)}-vs-{name(dir_b)}"
    try:
        comparison = api.compare(dir_a, dir_b, pair=not unpaired)
        comparison.write(target, templates)
    except ResultsError as exc:
        _fail(str(exc))
    if not quiet:
        click.echo(comparison.table())
    click.echo(f"wrote {target / 'comparison.json'}, {target / 'report.html'} and {target / 'report.pdf'}")


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
def validate(profile: str) -> None:
    """Check PROFILE and list every problem with its key path and line (exit 2 if any)."""
    from oscbudget.config import read_profile
    from oscbudget.config.profile import run_problems, warnings_for
    from oscbudget.montecarlo.run import limit_problems

    prof, problems = read_profile(profile)
    if prof is not None and not problems:
        problems = run_problems(prof) + limit_problems(prof, prof.limits, "")
    if problems or prof is None:
        _profile_errors(ProfileError(problems, source=profile))
    for w in warnings_for(prof):
        click.echo(f"warning: {w}", err=True)
    click.echo(f"{profile}: valid ({prof.name}; {len(prof.dispersed())} dispersed parameters)")


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--samples", type=click.IntRange(1, 1_000_000), default=None,
              help="Samples drawn for P50 and P95 (default: run.samples).")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Also write the datasheet as JSON to this file (written whole or not at all); '-': the JSON "
                   "alone on standard output, instead of the table.")
def datasheet(profile: str, samples: int | None, json_out: str | None) -> None:
    """Print the gyro of PROFILE as a datasheet: the coefficients of the standard's model
    equation (IEEE Std 813), each with its unit, at the nominal gyro and as P50 and P95 over
    the profile's dispersion, and how each was obtained.

    The g-sensitive drift comes from the mass-centre offset along the spin axis
    (-m z_c / H_eff); the axial step's peak from the analytic tier through the profile's
    platform loop; the scale factor and output-axis rotation are those of the raw pick-off;
    vibration rectification in closed form; for a rate gyro, the scale factor's error,
    nonlinearity and cross-axis coupling from a rate table run by the ODE tier.

    With gyro.errors it lists the terms given (bias, noise, scale factor, misalignment) and
    the Allan deviation of the gyro's reading, static and in the mission, with the
    quantisation, angle random walk, bias instability and rate random walk read back from it.
    """
    from oscbudget.config import load_profile
    from oscbudget.studies import datasheet as ds

    clobbered = _overwrites(json_out, (profile,), ()) if json_out and json_out != "-" else None
    if clobbered:
        _fail(f"--json {json_out}: {clobbered}; choose another path")
    try:
        sheet = ds.datasheet(load_profile(profile), samples)
    except ProfileError as exc:  # a bad profile, or a drawn gyro that is not physical or whose loop is unstable
        _profile_errors(exc)
    except NumericalError as exc:
        _fail(str(exc))
    if json_out == "-":  # the JSON alone on standard output
        click.echo(json.dumps(sheet, indent=2))
        return
    click.echo(ds.table(sheet))
    if json_out:
        try:
            write_named(json_out, json.dumps(sheet, indent=2))
        except OSError as exc:
            _fail(f"--json {json_out}: cannot write it ({exc.strerror or exc})")


@cli.command()
def schema() -> None:
    """Print the JSON Schema of a profile, for an editor to complete and check keys.

    Save it (oscbudget schema > profile.schema.json) and point your editor's YAML support
    at it, e.g. a first line '# yaml-language-server: $schema=profile.schema.json'. It
    checks keys, choices and shapes; `oscbudget validate` checks units and the rest.
    """
    from oscbudget.config.jsonschema import profile_schema

    click.echo(json.dumps(profile_schema(), indent=2))


@cli.command()
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default=None,
              help="Also write paper.json, paper.md, paper.html and paper.pdf into this folder.")
@click.option("--templates", type=click.Path(file_okay=False), default=None,
              help="Folder with paper.html.j2 and paper.typ.j2 to use instead of the shipped templates.")
def paper(outdir: str | None, templates: str | None) -> None:
    """Reproduce the seed's Tables 2 and 3 and its INS claims from its Table 1.

    Each entry shows the printed value, the value the seed's own formula gives, their
    relative difference (flagged beyond 1 %), and the value of oscbudget's corrected physics.
    """
    from oscbudget.studies.paper import reproduce, to_markdown, write_paper

    rep = reproduce()
    click.echo(to_markdown(rep))
    if outdir:
        try:
            write_paper(rep, outdir, templates)
        except ResultsError as exc:
            _fail(str(exc))
        except OSError as exc:
            _fail(f"cannot write {outdir}: {exc.strerror}")


class _ReaderGone(Exception):
    """Standard output's reader has closed it (not an OSError, which click would end with exit 1)."""


class _OutputFailed(Exception):
    """Standard output cannot be written (a full disk, a read-only file): its OSError."""


class _PipeGuard:
    """Standard output, a broken pipe on it raised as _ReaderGone, any other failure to write
    it as _OutputFailed."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def _guarded(self, op: Any, *args: Any) -> Any:
        try:
            return op(*args)
        except BrokenPipeError:
            raise _ReaderGone from None
        except OSError as exc:
            raise _OutputFailed(exc.strerror or str(exc)) from None

    def write(self, text: str) -> int:
        return self._guarded(self._stream.write, text)

    def flush(self) -> None:
        self._guarded(self._stream.flush)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _traceback_file() -> str:
    """Write the traceback of the exception being handled to a file of its own; say where."""
    import tempfile
    import time
    import traceback

    path = Path(tempfile.gettempdir()) / f"oscbudget-failure-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    try:
        path.write_text(traceback.format_exc())
        return f"its traceback is in {path}"
    except OSError:
        return "its traceback could not be written"


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(signum)


def main() -> None:
    """The console script: the CLI with every way it can end given its own exit code
    (README, Commands)."""
    # SIGTERM (timeout, CI runners, schedulers) and SIGHUP (a closed terminal) stop a run as
    # Ctrl-C does: workers stopped, finished chunks kept, the resume hint, exit 128 + signum
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _terminate)
    stdout = sys.stdout
    sys.stdout = _PipeGuard(stdout)
    try:
        code = _main(stdout)
    except SystemExit as exc:  # a command's own exit, or one of _main's
        code = exc.code
    _end(code)


def _end(code: object) -> NoReturn:
    """Exit with code; stopped by a signal while a compiled loop still runs on a thread, at
    once: Python would wait for the loop at exit, for hours on a long one.
    What was finished is on disk whole (files.write_atomic) and the folder's lock is the OS's."""
    import threading

    if code is not None and not isinstance(code, int):  # sys.exit(message), as Python shows it
        click.echo(str(code), err=True)
    status = code if isinstance(code, int) else (0 if code is None else EXIT_BAD_INPUT)
    if status >= 128 and any(t.is_alive() and not t.daemon for t in threading.enumerate()
                             if t is not threading.main_thread()):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, _ReaderGone, _OutputFailed):
                pass
        os._exit(status)
    sys.exit(status)


def _main(stdout: Any) -> object:
    """The CLI, every way it can end mapped to its exit code; returns the code."""
    try:
        # not click's standalone mode, which ends a Ctrl-C, a SIGTERM or a closed pipe with
        # exit 1, a gate's "fail": each gets its own code here
        code = cli.main(prog_name="oscbudget", standalone_mode=False)
    except click.ClickException as exc:  # a usage error: exit 2
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Abort as exc:  # Ctrl-C or a signal outside a run (a run says what it kept)
        cause = exc.__cause__
        sys.exit(128 + (cause.signum if isinstance(cause, Terminated) else signal.SIGINT))
    except _OutputFailed as exc:  # like any place oscbudget cannot write: exit 2, said on stderr
        sys.stdout = stdout
        os.dup2(os.open(os.devnull, os.O_WRONLY), stdout.fileno())
        click.echo(f"error: cannot write the output: {exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except _ReaderGone:  # the reader went away (`oscbudget schema | head`): as a Unix tool, 128 + SIGPIPE
        sys.stdout = stdout
        os.dup2(os.open(os.devnull, os.O_WRONLY), stdout.fileno())  # the interpreter's last flush fails not
        sys.exit(128 + signal.SIGPIPE)
    except MemoryError as exc:  # a profile or a --samples too large for this process's memory: bad input
        from oscbudget.montecarlo.run import memory_available

        click.echo(f"error: out of memory ({exc or 'MemoryError'}): this process may use about "
                   f"{memory_available() / 1e9:.3g} GB (its limits: ulimit -v, the cgroup's memory.max, the "
                   "machine); ask for less (fewer samples, a shorter mission or a longer run.output_step)", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except Exception as exc:  # a failure nobody foresaw: never a gate's verdict, never a bare traceback
        click.echo(f"error: an unforeseen failure ({type(exc).__name__}: {exc}); {_traceback_file()}; please report "
                   "it", err=True)
        sys.exit(EXIT_UNFORESEEN)
    return code if isinstance(code, int) else 0
