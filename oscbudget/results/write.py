"""A run's results written into its folder (oscbudget.results.folder): summary.json and its numbers,
samples.parquet a chunk at a time, the profile and the traces.

Everything is staged in a hidden sibling folder and swapped in whole (ResultsFolder.staged),
so OUTDIR holds either the previous complete results or the new complete results. A folder
that is not an oscbudget results folder is never replaced.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from oscbudget import __version__
from oscbudget.analyses.navigation import navigation_statistics
from oscbudget.analyses.sensitivity import INDEX_SAMPLES, indices, saltelli_indices
from oscbudget.analyses.stats import summarize
from oscbudget.config.metrics import ENGINE_COLUMNS, engine_metric_names
from oscbudget.config.schema import MissionProfile
from oscbudget.montecarlo.run import BudgetResult, Columns, saltelli_column
from oscbudget.montecarlo.tiers import (
    FINAL_RTOL,
    PILOT_SAMPLES,
    TIER_RTOL,
    first_metric,
    headline_metrics,
    output_times,
    servo,
    step_phase,
)
from oscbudget.results.folder import PROFILE, SAMPLES, SUMMARY, TRACES, ResultsFolder
from oscbudget.sampling import RANDOM_SOURCES, saltelli_factors

#: where the physics departs from the seed; carried into every summary (and report)
PHYSICS_NOTES = {
    "scale_factor": "The indicated error is the demodulated amplitude divided by the instrument's own "
                    "calibrated scale factor, derived from the model: |G_d| = (B+C-A) omega / (2 B p_d) in "
                    "displacement mode, the exact steady-state rate gain in rate mode. The seed uses a gain of 1.",
    "eq11": "The seed's eq. (11) is dimensionally wrong (1/s^2); the rate error of a tuned gyro is "
            "2 zeta m x_c a / ((B+C-A) omega).",
    "detuning": "Gyros with p != omega are not tuned: after demodulation the transient beats at p_d - omega "
                "and turns between the two output axes; it decays at zeta p, not zeta omega.",
    "attenuation": "The seed's attenuation factor g/omega^2 applies to a tilt oscillating at omega, which "
                   "demodulation removes; the Schuler loop is driven by the demodulated error in the time domain.",
    "demodulator": "The reading is the pick-off times the spin reference through the instrument's low-pass "
                   "(Bessel, 8th order, -3 dB at omega/6), in both tiers: a detuned gyro's beat at p_d - omega is "
                   "read at |H| (OG1: 4 % low) with a delay of about 19/omega; the seed assumes an ideal envelope.",
    "platform": "The seed's platform is single-axis with no Earth rate. With ins.model two_axis the platform has "
                "north and east channels, Earth rate and the Coriolis coupling between them (the Schuler "
                "oscillation turns at Omega sin L); aiding is a Kalman filter whose consistency is reported.",
    "z_c": "A mass-centre offset along the spin axis gives the g-sensitive drift m z_c a / H_eff that the seed "
           "leaves out; it is included.",
    "platform_loop": "With ins.platform_loop closed (the default) the platform is servoed to null the gyro's "
                     "pick-off, so the case follows the rotor and the displacement an acceleration step gives the "
                     "rotor stays on the platform as a tilt; the seed's picture, in which a displacement gyro's "
                     "error decays with its damping, holds only open loop. The gyro metrics are then the platform "
                     "angle (displacement) or drift (rate) the gyro gives. The servo (ins.servo) is by default "
                     "type-2, a torque motor on the platform's inertia through a proportional-integral compensator: "
                     "it leaves no standing error, so the platform takes on the whole of the rotor's error, and the "
                     "gimbal's disturbance torques act on it; type: proportional keeps the type-1 law that keeps "
                     "only part of it.",
    "conventional": "The conventional contrast is a two-axis spinning-wheel gyro with the same H_eff and mass-centre "
                    "offsets: it drifts from its pendulosity m z_c under the force across its spin axis, precessing "
                    "about that force's axis (90 deg from the torque). A radial offset such as x_c turns with a wheel, "
                    "a rotating unbalance with no drift, so the seed's contrast (a conventional gyro's error growing "
                    "under the unbalance m x_c a_z) does not follow from the same offsets.",
}


def provenance() -> dict:
    """When and with what the run was made, for the report's header.

    Returns
    -------
    dict
        created_utc, python, platform, libraries, git_commit.
    """
    libs = {}
    for name in ("numpy", "scipy", "numba", "pandas", "pyarrow", "pint", "filterpy", "jinja2", "matplotlib", "typst"):
        try:
            libs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[name] = "not installed"
    commit = None
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                              text=True, timeout=5, check=False)
        if done.returncode == 0:
            commit = done.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"created_utc": datetime.now(UTC).isoformat(timespec="seconds"), "python": platform.python_version(),
            "platform": platform.platform(terse=True), "libraries": libs, "git_commit": commit}


def _platform_loop(p: MissionProfile) -> dict:
    """summary.json's platform_loop: the loop and, closed, its servo (gyro.loop.Servo)."""
    if not p.ins.closed:
        return {"loop": p.ins.platform_loop}
    sv = servo(p)
    out = {"loop": p.ins.platform_loop, "servo": sv.kind, "servo_bandwidth_rad_s": sv.bandwidth,
           "default": p.ins.servo_bandwidth is None}
    if sv.states:
        out |= {"integral_corner_rad_s": sv.integral_corner, "motor_corner_rad_s": sv.motor_corner,
                "inertia_kg_m2": sv.inertia}
    return out


def summary_dict(result: BudgetResult, budget: dict | None = None, datasheet: dict | None = None, *,
                 sensitivity: dict | None = None) -> dict:
    """summary.json of a run (DESIGN.md's names; SI).

    Parameters
    ----------
    result : BudgetResult
        A finished run.
    budget : dict, optional
        The budget table (breakdown.budget_table).
    datasheet : dict, optional
        The gyro's datasheet (datasheet.datasheet).
    sensitivity : dict, optional
        The run's `sensitivity`, where it is already made.

    Returns
    -------
    dict
    """
    p = result.profile
    return {
        "oscbudget_version": __version__,
        "profile": {"name": p.name, "sha256": p.sha256, "source": os.path.basename(p.source),
                    **({"files": {p.motion.table.path: p.motion.table.sha256}} if p.motion.table else {})},
        "seed": p.run.seed,
        "samples": p.run.samples,
        "model": p.run.model,
        "design": p.run.design,
        "gyro_mode": p.gyro.mode,
        "ins_model": p.ins.model,
        "platform_loop": _platform_loop(p),
        "output_step": p.run.output_step,
        "ode_step": ode_step(p),
        "runtime_s": result.runtime_s,
        "metrics": summarize(result.metrics),
        "budget": budget,
        "datasheet": datasheet,
        "limits": [{"metric": lim.metric, "percentile": lim.percentile, "statistic": lim.statistic, "max": lim.max,
                    "min": lim.min, "confidence": lim.confidence, "line": lim.line} for lim in p.limits],
        "aiding": {"outages": [list(o) for o in p.ins.aiding.outages]} if p.ins.aiding else None,
        "physics_notes": PHYSICS_NOTES,
        "tier_agreement": tier_agreement(result),
        "consistency": result.consistency,
        **navigation_summary(result),
        **(sensitivity if sensitivity is not None else _sensitivity(result)),
        "provenance": provenance(),
    }


def navigation_summary(result: BudgetResult) -> dict:
    """summary.json's navigation_statistics and cep_history (analyses.navigation): CEP50,
    CEP95, DRMS, 2DRMS and the CEP rate of each horizontal radial error the run has
    (config.metrics.RADIAL), with their 95 % intervals, and CEP50(t) over all the samples
    at the CEP epochs with its band and the rate's fitted line.

    Parameters
    ----------
    result : BudgetResult
        A finished run.

    Returns
    -------
    dict
        navigation_statistics, cep_history (empty mappings where the run has no radial
        metric).
    """
    p = result.profile
    stats, curves = navigation_statistics(
        lambda k: np.asarray(result.metrics[k], dtype=float), list(result.metrics), result.radial,
        output_times(p.motion.duration, p.run.output_step), p.ins.aiding, p.run.seed, p.ins.model == "two_axis")
    return {"navigation_statistics": stats, "cep_history": curves}


def ode_step(profile: MissionProfile) -> dict | None:
    """summary.json's ode_step: the ODE tier's step, in radians of each sample's fastest
    frequency, the run.ode_tolerance it was chosen for and the error measured then on the
    run's first samples (tiers.choose_step); None on the analytic tier.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    dict or None
    """
    r = profile.run
    if r.model != "ode":
        return None
    return {"phase_rad": step_phase(profile), "tolerance": r.ode_tolerance, "measured_error": r.step_error,
            "pilot_samples": PILOT_SAMPLES if r.ode_tolerance is not None else None}


def sensitivity(result: BudgetResult) -> dict:
    """summary.json's sensitivity (DESIGN.md: metric -> input -> rank_correlation,
    first_order, first_order_ci; with run.design saltelli total_order, total_order_ci too)
    and sensitivity_method (the estimators and their samples): every headline metric's to
    every dispersed input, from the run's own samples (oscbudget.analyses.sensitivity.indices), the
    first-order indices and the total-order ones from the Saltelli design's rows where the
    run has them (sensitivity.saltelli_indices); both None where nothing varies.

    Parameters
    ----------
    result : BudgetResult
        A finished run.

    Returns
    -------
    dict
        sensitivity, sensitivity_method.
    """
    cap = INDEX_SAMPLES
    ins, outs = result.inputs, result.metrics
    if result.chunks is not None:  # read the chunks that hold the first samples only
        store, tasks = result.chunks
        head = [t for t in tasks if t[0] < cap]
        ins, outs = Columns(store, "in", list(ins), head), Columns(store, "m", list(outs), head)
    inputs = [k for k in ins if np.ptp(ins[k][:cap]) > 0]
    names = [k for k in headline_metrics(result.profile) if k in outs]
    if result.n < 3 or not names or not (inputs or result.design):
        return {"sensitivity": None, "sensitivity_method": None}

    def column(name: str) -> np.ndarray:
        return np.asarray(ins[name] if name in ins else outs[name])[:cap]

    found = indices(inputs, names, column, result.profile.run.seed)
    if result.design:
        factors = [j for j in saltelli_factors(result.profile) if j == RANDOM_SOURCES or j in inputs]
        found = saltelli_indices(found, factors, _design_rows(result, factors), result.profile.run.seed)
    return {"sensitivity": found["metrics"], "sensitivity_method": found["method"]}


def _design_rows(result: BudgetResult, factors: list[str]) -> Callable[[str], tuple]:
    """metric -> (f(A), f(B), f(A_B^j) for the factors) from the run's Saltelli rows."""
    design = result.design
    assert design is not None

    def rows(h: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        fAB = np.column_stack([design[saltelli_column(j, h)] for j in factors]) if factors \
            else np.empty((result.n, 0))
        return np.asarray(result.metrics[h], dtype=float), np.asarray(design[saltelli_column("B", h)]), fAB
    return rows


def tier_agreement(result: BudgetResult) -> dict | None:
    """For an ODE run: how far the analytic tier, run on the same samples, is from it.

    Parameters
    ----------
    result : BudgetResult
        A finished run.

    Returns
    -------
    dict or None
        Per compared metric the worst difference over its tolerance and the samples outside
        it; None for an analytic run.
    """
    if result.profile.run.model != "ode":
        return None
    if result.agreement is None:
        return {"compared": False, "reason": "the analytic tier takes no turn rates (rate_x, rate_y)"}
    names = dict(zip(ENGINE_COLUMNS, engine_metric_names(first_metric(result.profile)), strict=True))
    per = {}
    for k, v in result.agreement.items():
        worst = float(np.max(v))
        per[names[k]] = {"worst_diff_over_tolerance": worst if np.isfinite(worst) else None,
                         "samples_outside": int(np.sum(~(v <= 1.0)))}  # NaN counts as outside
    return {
        "compared": True,
        "loop": "the engines' single-axis Schuler loop" if result.profile.navigated else "single_axis",
        "rule": f"|ode - analytic| <= {TIER_RTOL:g} |analytic| + the bound on the ripple the analytic tier "
                "leaves out of its reading (integrated once for the velocity, twice for the position; with the "
                "platform loop closed, through the servo); the final position also "
                f"+ {FINAL_RTOL:g} of the position's peak (a final value near zero by cancellation)"
                + ("; with the spin hunting also the closed form's neglected order and the ODE tier's passage from "
                   "the unhunted start, integrated alike (tiers._hunting_allowance)"
                   if result.profile.gyro.spin_hunting is not None else ""),
        "agree": all(m["samples_outside"] == 0 for m in per.values()),
        "metrics": per,
    }


#: `sensitivity` under the name summary_dict's keyword of that name leaves free
_sensitivity = sensitivity

#: rows per row group of samples.parquet: fixed, so the file's bytes do not depend on the chunks
ROW_GROUP = 65_536


def _tables(result: BudgetResult) -> Iterator[pa.Table]:
    """samples.parquet's rows a chunk at a time, in sample order: a `sample` column, then
    input.<key path> per drawn input, then the metrics."""
    start = 0
    for inputs, metrics in result.blocks():
        n = next(iter(metrics.values())).size
        cols = {"sample": np.arange(start, start + n)}
        cols.update({f"input.{k}": v for k, v in inputs.items()})
        cols.update(metrics)
        start += n
        yield pa.table(cols)


def samples_table(result: BudgetResult) -> pa.Table:
    """The rows of samples.parquet, in memory.

    Parameters
    ----------
    result : BudgetResult
        A finished run.

    Returns
    -------
    pyarrow.Table
        A `sample` column, then input.<key path> per drawn input, then the metrics [SI].
    """
    return pa.concat_tables(_tables(result))


def write_samples(result: BudgetResult, path: Path) -> None:
    """samples.parquet, a chunk at a time (never the whole run in memory): the columns of
    `samples_table`, in fixed row groups, so the file's bytes do not depend on the chunks.

    Parameters
    ----------
    result : BudgetResult
        A finished run.
    path : Path
        Where to write it.
    """
    writer = None
    pending: list[pa.Table] = []
    rows = 0
    try:
        for table in _tables(result):
            if writer is None:
                writer = pq.ParquetWriter(path, table.schema)
            pending.append(table)
            rows += table.num_rows
            while rows >= ROW_GROUP:
                whole = pa.concat_tables(pending)
                writer.write_table(whole.slice(0, ROW_GROUP), row_group_size=ROW_GROUP)
                pending, rows = [whole.slice(ROW_GROUP)], rows - ROW_GROUP
        if rows and writer is not None:
            writer.write_table(pa.concat_tables(pending), row_group_size=ROW_GROUP)
    finally:
        if writer is not None:
            writer.close()


def write_results(result: BudgetResult, outdir: str | Path, *, budget: dict | None = None,
                  datasheet: dict | None = None, traces: dict[str, np.ndarray] | None = None,
                  summary: dict | None = None) -> dict:
    """Write summary.json, samples.parquet, profile.yaml and traces.npz (when given) into
    outdir atomically: staged, then swapped in whole (folder.ResultsFolder.staged). The
    report is written apart (oscbudget.report.write_report), after.

    Parameters
    ----------
    result : BudgetResult
        A finished run.
    outdir : str or Path
        The results folder: new, empty or oscbudget's own.
    budget : dict, optional
        The budget table.
    datasheet : dict, optional
        The gyro's datasheet.
    traces : dict, optional
        The report's histories (traces.traces).
    summary : dict, optional
        summary.json's content where it is made already (budget and datasheet are then
        not used).

    Returns
    -------
    dict
        The summary written.
    """
    folder = ResultsFolder(outdir)
    if summary is None:
        summary = summary_dict(result, budget, datasheet)
    with folder.staged() as stage:
        write_samples(result, stage / SAMPLES)
        (stage / SUMMARY).write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        (stage / PROFILE).write_text(result.profile.text)
        if traces is not None:
            np.savez(stage / TRACES, **traces)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
    return summary
