"""Draw the README's figures from the analytic tier itself (needs matplotlib).

    python docs/make_figures.py        # writes docs/step-response.png, docs/platform-loop.png,
                                       # docs/aided-two-axis.png, docs/gate-error-rates.png,
                                       # docs/sensitivity-indices.png
    python docs/make_figures.py gate   # only docs/gate-error-rates.png
    python docs/make_figures.py indices   # only docs/sensitivity-indices.png
    python docs/make_figures.py loop   # only docs/platform-loop.png
    python docs/make_figures.py navigation   # only docs/navigation.png (the report's own figures)
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from oscbudget.config import load_profile  # noqa: E402
from oscbudget.errors import ProfileError  # noqa: E402
from oscbudget.ins.kalman import nees_bounds  # noqa: E402
from oscbudget.ins.linear import EARTH_RATE, discretise, two_axis_model  # noqa: E402
from oscbudget.montecarlo.run import nav_plan, simulate  # noqa: E402
from oscbudget.montecarlo.tiers import servo_bandwidth  # noqa: E402
from oscbudget.navigation.flight import fly_truth  # noqa: E402
from oscbudget.navigation.plan import N_MOMENTS  # noqa: E402
from oscbudget.sampling import SampleSet, draw  # noqa: E402
from oscbudget.studies.paper import step_profile  # noqa: E402

G0 = 9.80665
HERE = Path(__file__).resolve().parent


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for name, color in (("OG1", "tab:red"), ("OG3", "tab:blue")):
        res = simulate(step_profile(name, "displacement", G0, 1.0, 0.0005), SampleSet(np.arange(1), {}),
                       histories=True)
        h = res.histories
        w = h.w[0] * 1e9
        axes[0].plot(w.real, -w.imag, color=color, label=f"{name}")
        axes[1].plot(h.t, np.abs(w), color=color, label=f"{name} |W|")
        axes[1].plot(h.t, -w.imag, color=color, lw=0.8, ls="--", label=f"{name} about Y")
        long = simulate(step_profile(name, "displacement", G0, 5064.0, 5.0), SampleSet(np.arange(1), {}),
                        histories=True)
        axes[2].plot(long.histories.t / 60, long.histories.position[0] * 1e3, color=color, label=name)
    axes[0].set(xlabel="indicated error about X [nrad]", ylabel="indicated error about Y [nrad]",
                title="two-axis error, first 1 s")
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[1].set(xlabel="time [s]", ylabel="indicated angle error [nrad]", title="after a 1 g step along the spin axis")
    axes[2].set(xlabel="time [min]", ylabel="position error [mm]", title="Schuler loop, one period")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Displacement mode, the seed's case (at rest, a_z = 1 g at t = 0): OG1 is detuned "
                 "(its error turns between the axes at p_d - omega = -26 rad/s), OG3 is tuned", fontsize=10)
    fig.savefig(HERE / "step-response.png", dpi=110)


def platform_loop() -> None:
    """The seed's case on a servoed platform: the open loop's reading against the platform
    angle the closed loop keeps, with the type-2 servo and the proportional law; the kept
    fraction against the servo bandwidth; one Schuler period's position error."""
    import dataclasses

    def servoed(name, duration, step, kind, beta=None):
        p = step_profile(name, "displacement", G0, duration, step, loop="closed", servo=kind)
        return p if beta is None else dataclasses.replace(p, ins=dataclasses.replace(p.ins, servo_bandwidth=float(beta)))

    def angle(h, step):
        return np.abs(np.cumsum(np.r_[0, 0.5 * (h.w[0, 1:] + h.w[0, :-1])])) * step

    one = SampleSet(np.arange(1), {})
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    ax = axes[0]
    op = simulate(step_profile("OG3", "displacement", G0, 400.0, 1.0), one, histories=True).histories
    ax.plot(op.t, np.abs(op.w[0]) * 1e9, color="tab:red", label="open loop: the reading decays at zeta p")
    for kind, ls in (("type-2", "-"), ("proportional", "--")):
        cl = servoed("OG3", 400.0, 0.01, kind)
        h = simulate(cl, one, histories=True).histories
        ax.plot(h.t, angle(h, 0.01) * 1e9, color="tab:blue", ls=ls,
                label=f"{kind} servo ({servo_bandwidth(cl):.1f} rad/s): the platform angle")
    ax.set(xlabel="time [s]", ylabel="angle error [nrad]", title="OG3 (tuned), 1 g step along the spin axis",
           ylim=(0, None))
    ax = axes[1]
    betas = np.geomspace(0.05, 18.0, 24)
    for name, color in (("OG1", "tab:red"), ("OG2", "tab:orange"), ("OG3", "tab:blue")):
        op = simulate(step_profile(name, "displacement", G0, 0.3, 0.001), one, histories=True).histories
        first = np.abs(op.w[0]).max()
        for kind, ls, settle in (("proportional", "-", 40.0), ("type-2", "--", 200.0)):
            kept = []
            for b in betas:
                try:
                    w = simulate(servoed(name, 12.0 + settle / b, 0.002, kind, b), one, histories=True).histories.w[0]
                except ProfileError:  # a loop the demodulator's delay makes unstable: not drawn
                    kept.append(np.nan)
                    continue
                kept.append(abs(np.sum(0.5 * (w[1:] + w[:-1])) * 0.002) / first)
            ax.plot(betas, kept, color=color, ls=ls, label=f"{name}, {kind}")
        ax.axvline(servo_bandwidth(servoed(name, 1.0, 1.0, "type-2")), color=color, lw=0.8, ls=":")
    ax.set(xscale="log", xlabel="servo bandwidth [rad/s] (dotted: the default)", ylabel="kept / open loop's first error",
           title="the step error the platform keeps")
    ax = axes[2]
    period = 2 * np.pi / np.sqrt(G0 / 6_371_000.0)
    h = simulate(step_profile("OG3", "displacement", G0, period, 5.0), one, histories=True).histories
    ax.plot(h.t / 60, h.position[0], color="tab:blue", ls=":", label="OG3, open loop")
    for name, kind, color, ls in (("OG3", "type-2", "tab:blue", "-"), ("OG1", "type-2", "tab:red", "-"),
                                  ("OG1", "proportional", "tab:red", "--")):
        h = simulate(servoed(name, period, 5.0, kind), one, histories=True).histories
        ax.plot(h.t / 60, h.position[0], color=color, ls=ls, label=f"{name}, {kind} servo")
    ax.set(xlabel="time [min]", ylabel="position error [m]", title="Schuler loop, one period")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Displacement mode on a servoed platform: the case follows the rotor, so the step's displacement "
                 "stays on the platform (the seed's picture is the open loop)", fontsize=10)
    fig.savefig(HERE / "platform-loop.png", dpi=110)


def aided() -> None:
    """The example aided mission (profiles/transport-aided.yaml): position error unaided and
    aided over 1000 samples, the filter's sigma, its NEES against the bounds, and the Foucault
    turn of a free Schuler oscillation."""
    prof = load_profile(HERE.parent / "profiles" / "transport-aided.yaml")
    n = 1000
    plan = nav_plan(prof)
    res = simulate(prof, draw(prof, 0, n), plan=plan, histories=True)
    h = res.nav.histories
    t = plan.t / 3600
    pos = list(plan.model.pos)
    free = np.hypot(*h["x"][:, :, pos].transpose(2, 0, 1))
    aid = np.hypot(*(h["x"][:, :, pos] - h["xhat"][:, :, pos]).transpose(2, 0, 1))
    P = plan.cov.P
    sigma = np.sqrt(P[:, pos[0], pos[0]] + P[:, pos[1], pos[1]])
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.9), constrained_layout=True)
    ax = axes[0]
    for y, color, label in ((free, "tab:red", "unaided"), (aid, "tab:blue", "aided")):
        lo, mid, hi = np.percentile(y, [5, 50, 95], axis=0)
        ax.fill_between(t, np.maximum(lo, 1e-2), hi, color=color, alpha=0.25, lw=0)
        ax.plot(t, mid, color=color, label=f"{label}: median, 5-95 %")
    ax.plot(t, sigma, color="k", lw=0.8, ls="--", label="filter's horizontal 1 sigma")
    for a, b in prof.ins.aiding.outages:
        ax.axvspan(a / 3600, b / 3600, color="0.85", zorder=0, label="fix outage")
    ax.set(yscale="log", ylim=(1, None), xlabel="time [h]", ylabel="horizontal position error [m]",
           title="two-axis platform, fixes every 60 s (10 m)")
    ax = axes[1]
    lo, hi = nees_bounds(plan.nees_states.size, n)
    ax.plot(plan.t[plan.assess] / 3600, res.nav.nees.mean(axis=0), "o", ms=3, color="tab:blue",
            label=f"mean NEES of {n} samples")
    ax.axhspan(lo, hi, color="tab:green", alpha=0.2, label="95 % bounds (chi-square)")
    ax.axhline(plan.nees_states.size, color="tab:green", lw=0.8)
    ax.set(xlabel="time [h]", ylabel="NEES [-]", title=f"filter consistency ({plan.nees_states.size} states)")
    ax = axes[2]
    lat = np.radians(45)
    m = two_axis_model(G0, 6_371_000.0, lat, rate_mode=True)
    K = 2100
    x0 = np.zeros((1, 9))
    x0[0, 2] = 1.0
    _, x = fly_truth(m, [discretise(m, 60.0, 0.0, N_MOMENTS)], np.zeros(K, dtype=np.int64), x0,
                     np.zeros((1, K, N_MOMENTS), np.complex128), keep=True)
    ax.plot(x[0, :, 1] / 1e3, x[0, :, 0] / 1e3, lw=0.5, color="tab:purple")
    ax.set(xlabel="east error [km]", ylabel="north error [km]", aspect="equal",
           title=f"free Schuler oscillation, 45 deg N, {K / 60:.0f} h:\nits plane turns at "
                 f"Ω sin L (once in {2 * np.pi / (EARTH_RATE * np.sin(lat)) / 3600:.2f} h)")
    for ax in axes:
        ax.grid(alpha=0.3)
    for ax in axes[:2]:
        ax.legend(fontsize=7)
    fig.savefig(HERE / "aided-two-axis.png", dpi=110)


def gate_error_rates(reps: int = 2000) -> None:
    """`run --gate --until-decided` on samples of known P95 (exponential, ln 20): the share
    of runs that pass and fail, and the samples they used, against where the true P95 lies,
    with the looks spending alpha (gate.spending) and without (each look at the full 0.95)."""
    from oscbudget import gating as gate

    ratios = np.array([0.85, 0.9, 0.95, 0.975, 1.0, 1.025, 1.05, 1.1, 1.15])
    schedule = gate.looks(200, 3200)
    naive = [1.0] * len(schedule)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for label, shares, style in (("alpha spent over the looks", None, "-"), ("every look at 0.95", naive, ":")):
        passed, failed, used = [], [], []
        for r in ratios:
            rng = np.random.default_rng(int(r * 1000))
            spec = [{"metric": "m", "unit": "", "percentile": 95.0, "max": np.log(20.0) / r, "min": None,
                     "confidence": 0.95}]
            counts, n_used = {gate.PASS: 0, gate.FAIL: 0, gate.INCONCLUSIVE: 0}, 0
            original = gate.spending
            if shares is not None:
                gate.spending = lambda s, shares=shares: shares
            try:
                for _ in range(reps):
                    x = rng.exponential(size=schedule[-1])
                    k, (v,) = gate.until_decided(lambda n, x=x: {"m": x}, spec, schedule, count_needed=False)
                    counts[v.verdict] += 1
                    n_used += schedule[k]
            finally:
                gate.spending = original
            passed.append(counts[gate.PASS] / reps)
            failed.append(counts[gate.FAIL] / reps)
            used.append(n_used / reps)
        ax.plot(ratios, passed, "g" + style, marker="o", ms=3, label=f"pass, {label}")
        ax.plot(ratios, failed, "r" + style, marker="o", ms=3, label=f"fail, {label}")
        bx.plot(ratios, used, "k" + style, marker="o", ms=3, label=label)
        print(label, dict(zip(ratios.tolist(), zip(passed, failed, used, strict=True), strict=True)))
    ax.axhline(0.05, color="0.4", lw=0.8, ls="--")
    ax.axvline(1.0, color="0.4", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 1.2)
    ax.set_xlabel("true P95 / limit")
    ax.set_ylabel("share of runs")
    ax.set_title("verdicts: wrong ones are pass right of 1, fail left of 1 (dashed: 5 %)", fontsize=9)
    ax.legend(fontsize=7)
    bx.set_xlabel("true P95 / limit")
    bx.set_ylabel("mean samples at the verdict")
    bx.set_title(f"looks at {', '.join(map(str, schedule))} samples", fontsize=9)
    bx.legend(fontsize=7)
    fig.savefig(HERE / "gate-error-rates.png", dpi=110)


def _summary(profile: Path, out: Path, samples: int) -> dict:
    """summary.json of a run of profile into out (--no-report), made once."""
    import json

    from click.testing import CliRunner

    from oscbudget.cli import cli

    if not out.exists():
        r = CliRunner().invoke(cli, ["run", str(profile), "-o", str(out), "--samples", str(samples), "--no-report",
                                     "-q"])
        assert r.exit_code == 0, r.output
    return json.loads((out / "summary.json").read_text())


def _input_ticks(ax, y: np.ndarray, keys: list[str]) -> None:
    """The inputs' names on the y axis, without their sections, and the zero line."""
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_yticks(y, [k.replace("gyro.", "").replace("ins.", "").replace("motion.", "") for k in keys], fontsize=7)


def indices(samples: int = 4000) -> None:
    """The first-order Sobol' indices of fighter-climb and transport-aided, from their own
    runs' samples (summary.json's sensitivity), with their 95 % intervals, beside the rank
    correlations: where a metric is a peak |error| and an input enters it with either sign,
    the rank correlation is near zero and the index is not."""
    import tempfile

    cases = (("fighter-climb", "ins.position_error_peak"), ("transport-aided", "ins.position_error_peak"),
             ("transport-aided", "nav.aided_position_error_peak"))
    fig, axes = plt.subplots(1, len(cases), figsize=(13, 3.8), constrained_layout=True)
    with tempfile.TemporaryDirectory() as tmp:
        for ax, (name, metric) in zip(axes, cases, strict=True):
            rows = _summary(HERE.parent / "profiles" / f"{name}.yaml", Path(tmp) / name, samples)["sensitivity"][metric]
            keys = sorted(rows, key=lambda k: rows[k]["first_order"])
            y = np.arange(len(keys))
            s1 = np.array([rows[k]["first_order"] for k in keys])
            ci = np.array([rows[k]["first_order_ci"] for k in keys])
            rank = np.array([rows[k]["rank_correlation"] for k in keys])
            ax.barh(y, s1, height=0.6, color="tab:blue", alpha=0.7, label="first-order index S1")
            ax.errorbar(s1, y, xerr=[s1 - ci[:, 0], ci[:, 1] - s1], fmt="none", ecolor="k", lw=0.8, capsize=2,
                        label="95 % interval (random halves)")
            ax.plot(rank, y, "D", color="tab:orange", ms=4, label="rank correlation")
            _input_ticks(ax, y, keys)
            ax.set_xlim(-0.3, 1.05)
            ax.set_title(f"{name}, {samples} samples\n{metric}", fontsize=9)
        axes[0].legend(fontsize=7, loc="lower left")
    fig.savefig(HERE / "sensitivity-indices.png", dpi=110)


def interactions(samples: int = 2000) -> None:
    """First- and total-order indices of og2-rate's tilt peak and fighter-climb's position
    error peak from runs of the Saltelli design, with their 95 % intervals and the budget
    table's one-at-a-time shares: where the total index stands well above the first-order
    one, the input acts through interactions."""
    import tempfile

    cases = (("og2-rate", "ins.tilt_peak"), ("fighter-climb", "ins.position_error_peak"))
    fig, axes = plt.subplots(1, len(cases), figsize=(11, 3.8), constrained_layout=True)
    with tempfile.TemporaryDirectory() as tmp:
        for ax, (name, metric) in zip(axes, cases, strict=True):
            text = (HERE.parent / "profiles" / f"{name}.yaml").read_text()
            line = next(ln for ln in text.splitlines() if ln.startswith("run: {"))
            prof = Path(tmp) / f"{name}.yaml"
            prof.write_text(text.replace(line, line.removesuffix("}") + ", design: saltelli}"))
            summary = _summary(prof, Path(tmp) / name, samples)
            rows = summary["sensitivity"][metric]
            share = {b["key"]: b["share"][metric] for b in summary["budget"]["rows"]}
            keys = [k for k in sorted(rows, key=lambda k: rows[k]["total_order"]) if rows[k]["total_order"] > 0.005]
            y = np.arange(len(keys))
            for dy, key, color, label in ((0.2, "first_order", "tab:blue", "first-order S1"),
                                          (-0.2, "total_order", "tab:red", "total-order ST")):
                v = np.array([rows[k][key] for k in keys])
                ci = np.array([rows[k][f"{key}_ci"] for k in keys])
                ax.barh(y + dy, v, height=0.38, color=color, alpha=0.7, label=label)
                ax.errorbar(v, y + dy, xerr=[v - ci[:, 0], ci[:, 1] - v], fmt="none", ecolor="k", lw=0.8, capsize=2)
            ax.plot([share.get(k, np.nan) for k in keys], y, "D", color="k", ms=4,
                    label="one-at-a-time share (budget table)")
            _input_ticks(ax, y, keys)
            ax.set_xlim(-0.1, 1.1)
            ax.set_title(f"{name}, design: saltelli, {samples} samples\n{metric}", fontsize=9)
        axes[0].legend(fontsize=7, loc="lower right")
    fig.savefig(HERE / "sensitivity-total.png", dpi=110)


def navigation(samples: int = 1000) -> None:
    """The report's navigation page on og3-navigator: the final errors' scatter with the error
    ellipses and the CEP circle, CEP(t) with its fitted rate, and the Schuler and Foucault
    figure, the very SVGs report.pdf holds, set by typst (its fonts) into one PNG."""
    import tempfile

    import typst

    from oscbudget.report import PDF_FONTS
    from oscbudget.report.content import context

    names = ("nav_scatter", "nav_cep", "nav_schuler")
    with tempfile.TemporaryDirectory() as tmp:
        _summary(HERE.parent / "profiles" / "og3-navigator.yaml", Path(tmp) / "res", samples)
        figs = context(Path(tmp) / "res")["figures"]
        for name in names:
            (Path(tmp) / f"{name}.svg").write_text(figs[name])
        (Path(tmp) / "page.typ").write_text("#set page(width: 18.3cm, height: auto, margin: 6pt)\n" + "\n".join(
            f'#image("{name}.svg", width: 100%)' for name in names))
        png = typst.compile(str(Path(tmp) / "page.typ"), root=tmp, format="png", ppi=120, ignore_system_fonts=True,
                            font_paths=[str(PDF_FONTS)])
    (HERE / "navigation.png").write_bytes(png)


def comparison(samples: int = 400) -> None:
    """docs/compare.md's example: og1-step against its x_c spread doubled, same seed; the
    comparison report's overlaid histograms and its sample-by-sample pairs, the SVGs
    report.pdf holds, set by typst into one PNG."""
    import tempfile

    import typst

    import oscbudget
    from oscbudget.report import PDF_FONTS

    step = HERE.parent / "profiles" / "og1-step.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        wide = Path(tmp) / "og1-wide.yaml"
        wide.write_text(step.read_text().replace("sd: 1 um}", "sd: 2 um}"))
        _summary(step, Path(tmp) / "og1", samples)
        _summary(wide, Path(tmp) / "og1-wide", samples)
        _, _, files = oscbudget.compare(Path(tmp) / "og1", Path(tmp) / "og1-wide").render()
        names = [n for n in ("histograms.svg", "pairs.svg") if n in files]
        for name in names:
            (Path(tmp) / name).write_text(files[name])
        (Path(tmp) / "page.typ").write_text("#set page(width: 18.3cm, height: auto, margin: 6pt)\n" + "\n".join(
            f'#image("{name}", width: 100%)' for name in names))
        png = typst.compile(str(Path(tmp) / "page.typ"), root=tmp, format="png", ppi=110, ignore_system_fonts=True,
                            font_paths=[str(PDF_FONTS)])
    (HERE / "compare.png").write_bytes(png)


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["gate"]:
        gate_error_rates()
    elif sys.argv[1:] == ["indices"]:
        indices()
    elif sys.argv[1:] == ["interactions"]:
        interactions()
    elif sys.argv[1:] == ["loop"]:
        platform_loop()
    elif sys.argv[1:] == ["navigation"]:
        navigation()
    elif sys.argv[1:] == ["compare"]:
        comparison()
    else:
        main()
        platform_loop()
        aided()
        gate_error_rates()
        indices()
        interactions()
        navigation()
        comparison()
