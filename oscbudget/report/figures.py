"""The report's figures, drawn with matplotlib as SVG (inline in the HTML, files for typst).

Each function takes plain arrays and returns an SVG string; nothing here reads files.
"""

from __future__ import annotations

import io
import re
import textwrap
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter  # noqa: E402

from oscbudget.analyses.stats import quantile_ci  # noqa: E402

plt.rcParams.update({"font.size": 8, "axes.titlesize": 9, "axes.grid": True, "grid.alpha": 0.3,
                     "svg.fonttype": "none", "svg.hashsalt": "oscbudget", "figure.constrained_layout.use": True})
WIDTH = 7.2  # inches: the text width of the PDF


def svg(fig: Figure) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    plt.close(fig)
    text = buf.getvalue()
    text = re.sub(r"<metadata>.*?</metadata>", "", text[text.index("<svg"):], flags=re.S)  # matplotlib's RDF
    return text


#: log-axis tick labels as plain numbers (1000, 0.001): SVG text that any renderer sets the same
_PLAIN = FuncFormatter(lambda v, _: f"{v:g}")


def _band(ax: Axes, t: np.ndarray, y: np.ndarray, color: str, label: str, traces: int = 5) -> None:
    lo, mid, hi = np.percentile(y, [5, 50, 95], axis=0)
    ax.fill_between(t, lo, hi, color=color, alpha=0.2, lw=0, label=f"{label}: 5-95 %")
    ax.plot(t, mid, color=color, lw=1.2, label=f"{label}: median")
    for row in y[:traces]:
        ax.plot(t, row, color=color, lw=0.4, alpha=0.6)


def gyro_envelope(t: np.ndarray, w: np.ndarray, unit: str, scale: float, quantity: str) -> str:
    """|W| over time and the two-axis path of a few samples.

    Parameters
    ----------
    t : numpy.ndarray
        The times [s].
    w : numpy.ndarray
        W per sample and time [rad or rad/s], complex.
    unit : str
        The display unit.
    scale : float
        SI to the display unit [-].
    quantity : str
        What W is: 'indicated angle error', 'indicated rate error' or 'platform drift'.

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 2.6), gridspec_kw={"width_ratios": [2, 1]})
    _band(axes[0], t, np.abs(w) * scale, "tab:blue", f"|{quantity}|")
    axes[0].set(xlabel="time [s]", ylabel=f"{quantity} [{unit}]",
                title=f"two-axis {quantity} ({w.shape[0]} samples)")
    axes[0].legend(fontsize=6, loc="upper right")
    for row in w[:5]:
        axes[1].plot(row.real * scale, -row.imag * scale, lw=0.6)
    axes[1].set(xlabel=f"about X [{unit}]", ylabel=f"about Y [{unit}]", title="two-axis path, 5 samples")
    axes[1].set_aspect("equal", adjustable="datalim")
    return svg(fig)


def step_response(curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """|W| and the error about Y after the seed's step, per gyro.

    Parameters
    ----------
    curves : dict
        gyro -> (t [s], W [rad]).

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 2.5))
    for (name, (t, w)), color in zip(curves.items(), ("tab:red", "tab:green", "tab:blue"), strict=False):
        axes[0].plot(t, np.abs(w) * 1e9, color=color, lw=1, label=name)
        axes[1].plot(w.real * 1e9, -w.imag * 1e9, color=color, lw=0.8, label=name)
    axes[0].set(xlabel="time [s]", ylabel="|W| [nrad]", title="indicated angle error after a 1 g step")
    axes[1].set(xlabel="about X [nrad]", ylabel="about Y [nrad]", title="two-axis path")
    axes[1].set_aspect("equal", adjustable="datalim")
    for ax in axes:
        ax.legend(fontsize=6)
    return svg(fig)


def position_error(t: np.ndarray, unaided: np.ndarray, aided: np.ndarray | None = None,
                   sigma: np.ndarray | None = None, conventional: np.ndarray | None = None,
                   outages: Sequence[tuple[float, float]] = ()) -> str:
    """Horizontal position error over the mission: unaided, aided (with the filter's
    sigma) and, when given, the conventional gyro's.

    Parameters
    ----------
    t : numpy.ndarray
        The times [s].
    unaided : numpy.ndarray
        Per sample and time [m].
    aided : numpy.ndarray, optional
        Per sample and time [m].
    sigma : numpy.ndarray, optional
        The filter's horizontal sigma per time [m].
    conventional : numpy.ndarray, optional
        Per sample and time [m].
    outages : sequence of (float, float)
        (start, end) of each outage, shaded [s].

    Returns
    -------
    str
        The SVG figure.
    """
    fig, ax = plt.subplots(figsize=(WIDTH, 2.8))
    th = t / 3600 if t[-1] > 7200 else t / 60
    unit = "h" if t[-1] > 7200 else "min"
    _band(ax, th, unaided, "tab:red", "oscillogyro, unaided")
    if conventional is not None and not np.any(conventional > 0):  # nothing to draw on a log axis
        ax.text(0.01, 0.03, "conventional gyro: no drift (no z_c under a force across its spin axis)",
                transform=ax.transAxes, fontsize=6, color="0.3")
        conventional = None
    if conventional is not None:
        _band(ax, th, conventional, "0.4", "conventional gyro, unaided", traces=0)
    if aided is not None:
        _band(ax, th, aided, "tab:blue", "oscillogyro, aided")
        if sigma is not None:
            ax.plot(th, sigma, color="k", lw=0.8, ls="--", label="filter's horizontal 1 sigma")
    for i, (a, b) in enumerate(outages):
        k = 3600 if unit == "h" else 60
        ax.axvspan(a / k, b / k, color="0.85", zorder=0, label="fix outage" if i == 0 else None)
    positive = [y for y in (unaided, aided, conventional) if y is not None]
    top = max(float(np.max(y)) for y in positive)
    if top > 0:
        low = min(float(np.percentile(y[y > 0], 5)) for y in positive if np.any(y > 0))
        ax.set(yscale="log", ylim=(max(low, top * 1e-6), top * 2))
    else:  # nothing moves (a steady start under a constant force): no log axis to draw it on
        ax.set(ylim=(-1.0, 1.0))
    ax.set(xlabel=f"time [{unit}]", ylabel="horizontal position error [m]", title="position error over the mission")
    ax.yaxis.set_major_formatter(_PLAIN)
    fig.legend(fontsize=6, ncol=4, loc="outside lower center")
    return svg(fig)


def histograms(panels: Sequence[tuple]) -> str:
    """One small histogram per metric, with the P95 and every percentile limit drawn.

    Parameters
    ----------
    panels : list of tuple
        (values, name, unit, limits), in the unit shown: limits a list of (bound, its
        percentile), or None for none.

    Returns
    -------
    str
        The SVG figure.
    """
    cols = 3
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH, 2.0 * rows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, panel in zip(axes.flat, panels, strict=False):
        values, name, unit, marks = panel[:4]
        _hist(ax, values)
        p95 = np.percentile(values, 95)
        ax.axvline(p95, color="k", lw=0.8, ls="--", label=f"P95 {p95:.3g}")
        for (limit, percentile), ls in zip(marks or [], ("-", "-.", ":", (0, (5, 1))) * 8, strict=False):
            ax.axvline(limit, color="tab:red", lw=1.2, ls=ls, label=f"limit {limit:.3g} at P{percentile:g}")
        ax.set(xlabel=f"{name} [{unit}]", ylabel="samples")
        ax.legend(fontsize=6)
    return svg(fig)


def _hist(ax: Axes, values: np.ndarray) -> None:
    """A histogram of the values; where they are one value (bins: one bar), the axis spans 5 %
    of it either side, whose ticks need no offset (a bar 1e-6 wide had '1e-5+3.09565e1')."""
    b = bins(values)
    ax.hist(values, **b, color="tab:blue", alpha=0.75, histtype="stepfilled")
    if b["bins"] == 1:
        lo, hi = b["range"]
        mid, scale = (lo + hi) / 2, max(abs(lo), abs(hi))
        half = 0.05 * scale if scale > 0 else 0.5
        ax.set_xlim(mid - half, mid + half)
        ax.ticklabel_format(axis="x", useOffset=False)


def bins(values: np.ndarray) -> dict:
    """The histogram's bins: up to 60 over the values' range, or one bar where the range is
    a few rounding errors of the values (a metric the dispersion leaves unchanged but in its
    last bits, which numpy cannot cut into finite bins)."""
    lo, hi = float(np.min(values)), float(np.max(values))
    scale = max(abs(lo), abs(hi))
    if hi - lo <= 1e-9 * scale:
        half = 1e-6 * scale if scale > 0 else 0.5
        return {"bins": 1, "range": (lo - half, hi + half)}
    return {"bins": min(60, max(10, values.size // 50))}


def convergence(values_by_metric: dict[str, np.ndarray], q: float = 0.95) -> str:
    """Running P95 against N with its distribution-free 95 % interval, relative to the
    final estimate.

    Parameters
    ----------
    values_by_metric : dict
        name -> values over the samples [SI].
    q : float
        The quantile [-].

    Returns
    -------
    str
        The SVG figure.
    """
    names = list(values_by_metric)
    fig, axes = plt.subplots(1, len(names), figsize=(WIDTH, 2.2), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        v = values_by_metric[name]
        ns = np.unique(np.geomspace(min(20, v.size), v.size, 40).astype(int))
        final = np.percentile(v, 100 * q)
        est, lo, hi = [], [], []
        for n in ns:
            est.append(np.percentile(v[:n], 100 * q))
            a, b = quantile_ci(v[:n], q, 0.95)
            lo.append(np.nan if a is None else a)
            hi.append(np.nan if b is None else b)
        scale = final if final != 0 else 1.0
        ax.fill_between(ns, np.array(lo) / scale, np.array(hi) / scale, color="tab:blue", alpha=0.2, lw=0)
        ax.plot(ns, np.array(est) / scale, color="tab:blue", lw=1)
        ax.axhline(1.0, color="k", lw=0.6)
        ax.set(xscale="log", xlabel="samples N", title=name, ylim=(0.5, 1.5))
        ax.xaxis.set_minor_formatter(NullFormatter())
    axes[0][0].set_ylabel("P95 / final P95")
    return svg(fig)


def contrast(names: list[str], units: list[str], oscillogyro: list[float], conventional: list[float]) -> str:
    """P95 of the oscillogyro's and the conventional gyro's navigation metrics, one panel
    per metric.

    Parameters
    ----------
    names : list of str
        The metrics' short names.
    units : list of str
        Their SI units.
    oscillogyro, conventional : list of float
        The P95s [SI].

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, len(names), figsize=(WIDTH, 2.0), squeeze=False)
    for ax, name, unit, a, b in zip(axes[0], names, units, oscillogyro, conventional, strict=True):
        ax.bar([0, 1], [a, b], color=["tab:blue", "0.5"], width=0.6)
        ax.set_xticks([0, 1], ["oscillogyro", "conventional"], fontsize=6)
        ax.set(yscale="log" if min(a, b) > 0 else "linear", title=name, ylabel=f"P95 [{unit}]")
        ax.yaxis.set_major_formatter(_PLAIN)
        ax.yaxis.set_minor_formatter(NullFormatter())  # matplotlib labels minor ticks in mathtext on short spans
        ax.grid(False, axis="x")
    fig.suptitle("the seed's contrast: a wheel gyro of the same H_eff and offsets (its pendulosity m z_c drifts), same platform",
                 fontsize=8)
    return svg(fig)


def allan_deviation(a: dict) -> str:
    """The Allan deviation of the gyros' readings: per carried axis, for the error terms
    alone (a static test) the 5-95 % band of the samples and their mean with its interval, and
    in the mission the samples' mean; and the curve the input error terms make.

    Parameters
    ----------
    a : dict
        datasheet.allan_deviation's result (deg/h, s).

    Returns
    -------
    str
        The SVG figure.
    """
    tau = np.array(a["tau"])
    fig, ax = plt.subplots(figsize=(WIDTH * 0.6, 3.0))
    st, mi = a["static"], a["mission"]
    for name, color in zip(a["axes"], ("tab:blue", "tab:orange"), strict=False):
        ax.fill_between(tau, st["band"][name]["p05"], st["band"][name]["p95"], color=color, alpha=0.2, lw=0,
                        label=f"{name}, static: 5-95 % of samples")
        mean = np.array(st["mean"][name])
        err = [mean - np.array(st["mean_low"][name]), np.array(st["mean_high"][name]) - mean]
        ax.errorbar(tau, mean, yerr=err, color=color, lw=1.0, capsize=2,
                    label=f"{name}, static: mean, {a['confidence']:.0%} interval")
        ax.plot(tau, mi["mean"][name], color=color, lw=1.4, ls="-.", label=f"{name}, in the mission: mean")
    ax.plot(tau, a["input"], color="k", lw=1.0, ls="--", label="the input error terms")
    ax.set(xscale="log", yscale="log", xlabel="averaging time tau [s]", ylabel="Allan deviation [deg/h]")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=6)
    return svg(fig)


#: the international nautical mile [m], for the navigation page's second axes
_NMI = 1852.0


def _time_axis(t: np.ndarray) -> tuple[float, str]:
    """The time unit of a mission's figure: hours past two hours, else minutes."""
    return (3600.0, "h") if t[-1] > 7200 else (60.0, "min")


def radial_histogram(panels: list[tuple[str, np.ndarray, float, float]]) -> str:
    """single_axis: the radial error |x| of each system over the samples, with CEP50 and CEP95.

    Parameters
    ----------
    panels : list of tuple
        (title, |x| per sample [m], CEP50 [m], CEP95 [m]).

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(WIDTH, 2.4), squeeze=False)
    for ax, (title, values, cep50, cep95) in zip(axes[0], panels, strict=True):
        _hist(ax, values)
        ax.axvline(cep50, color="k", lw=1.0, label=f"CEP50 {cep50:.4g} m ({cep50 / _NMI:.3g} nmi)")
        ax.axvline(cep95, color="tab:red", lw=1.0, ls="--", label=f"CEP95 {cep95:.4g} m ({cep95 / _NMI:.3g} nmi)")
        ax.set(xlabel="radial error |x| at the end [m]", ylabel="samples", title=title)
        ax.legend(fontsize=6)
    return svg(fig)


def error_scatter(panels: list[dict]) -> str:
    """two_axis: the signed final errors, north against east, with the 50 % and 95 % error
    ellipses, their eigen-axes, and the CEP circle about the true position; one panel per
    system, each titled with its sigmas, major axis and CEP50.

    Parameters
    ----------
    panels : list of dict
        Each: title, north and east (the samples drawn) [m], samples (how many the ellipse
        is of), ellipse (navigation.Ellipse), cep50 [m].

    Returns
    -------
    str
        The SVG figure.
    """
    from oscbudget.report.navigation import chi2_scale  # navigation imports this module

    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(WIDTH if n > 1 else WIDTH * 0.6, 3.7), squeeze=False)
    th = np.linspace(0, 2 * np.pi, 181)
    for ax, p in zip(axes[0], panels, strict=True):
        e = p["ellipse"]
        ax.scatter(p["east"], p["north"], s=3, color="0.35", alpha=0.6, lw=0,
                   label=f"samples ({p['north'].size} of {p['samples']} drawn)")
        for prob, color in ((0.50, "tab:blue"), (0.95, "tab:red")):
            ring = e.outline(prob) if e.spread else np.empty((0, 2))  # no spread: no ellipse to draw
            ax.plot(ring[:, 1], ring[:, 0], color=color, lw=1.1,
                    label=f"{prob:.0%} error ellipse ({chi2_scale(prob):.4g} σ)")
        if e.spread and not e.round:  # equal sigmas: every direction is an eigen-axis
            for half, v in zip(e.semi_axes(0.95), e.axes.T, strict=True):
                ends = e.centre + np.outer([-half, half], v)
                ax.plot(ends[:, 1], ends[:, 0], color="tab:red", lw=0.7, ls=":")
        ax.plot([], [], color="tab:red", lw=0.7, ls=":", label="eigen-axes (to the 95 % ellipse)")
        r = p["cep50"]
        ax.plot(r * np.sin(th), r * np.cos(th), color="k", lw=1.0, ls="--", label="CEP circle (CEP50, about the origin)")
        ax.plot([0], [0], "k+", ms=9, mew=1.2, label="true position (origin)")
        ax.plot([e.centre[1]], [e.centre[0]], "x", color="tab:red", ms=6, label="samples' mean (ellipses' centre)")
        if not e.spread:
            shape = "no spread: every sample's error is the same, no ellipse"
        elif e.round:
            shape = f"σ {e.sigma[0]:.4g}, {e.sigma[1]:.4g} m; equal: no major axis"
        else:
            shape = f"σ {e.sigma[0]:.4g}, {e.sigma[1]:.4g} m; major at {np.degrees(e.azimuth):.0f} deg"
        ax.set_title(f"{p['title']}\n{shape}\nCEP50 {r:.4g} m = {r / _NMI:.3g} nmi", fontsize=6.5)
        ax.set(xlabel="east error [m]", ylabel="north error [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.yaxis.set_major_locator(MaxNLocator(5))
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=6, ncol=4 if n > 1 else 2, loc="outside lower center")
    fig.suptitle("final position error, north against east (azimuths from north toward east)", fontsize=8)
    return svg(fig)


def cep_history(panels: list[dict]) -> str:
    """CEP50 over the mission with its 95 % band, and the fitted line whose slope is the CEP
    rate.

    Parameters
    ----------
    panels : list of dict
        Each: title, t [s], cep50, lo, hi [m] (NaN where there is no bound), fit (None or
        {from, to [s], slope [m/s], intercept [m]}), rate [m/s] and rate_ci ([lo, hi] or None).

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(WIDTH if len(panels) > 1 else WIDTH * 0.6, 3.0), squeeze=False)
    for ax, p in zip(axes[0], panels, strict=True):
        k, unit = _time_axis(p["t"])
        th = p["t"] / k
        ax.fill_between(th, p["lo"], p["hi"], color="tab:blue", alpha=0.2, lw=0, label="CEP50's 95 % interval")
        ax.plot(th, p["cep50"], color="tab:blue", lw=1.2, label="CEP50(t), all samples")
        fit, title = p.get("fit"), p["title"]
        if fit:
            tf = np.array([fit["from"], fit["to"]])
            rate = p["rate"] if p.get("rate") is not None else fit["slope"]
            ci = p.get("rate_ci") or [None, None]
            band = "" if None in ci else f" [{ci[0] * 3600 / _NMI:.3g}, {ci[1] * 3600 / _NMI:.3g}]"
            ax.plot(tf / k, fit["intercept"] + fit["slope"] * tf, color="k", lw=1.0, ls="--",
                    label="least-squares line: its slope is the CEP rate")
            title += f"\nCEP rate {rate * 3600 / _NMI:.3g}{band} nmi/h\n= {rate * 3600:.4g} m/h"
        else:
            title += "\nno CEP rate (no span to fit)\n"
        top = np.nanmax(np.r_[p["cep50"], p["hi"]])
        ax.set(xlabel=f"time [{unit}]", ylabel="CEP50 [m]", ylim=(0, 1.1 * top if top > 0 else 1.0))
        ax.set_title(title, fontsize=7)
        nmi = ax.secondary_yaxis("right", functions=(lambda m: m / _NMI, lambda n: n * _NMI))
        nmi.set_ylabel("[nmi]")
    handles, labels = max((ax.get_legend_handles_labels() for ax in axes[0]), key=lambda hl: len(hl[0]))
    fig.legend(handles, labels, fontsize=6, ncol=3, loc="outside lower center")
    return svg(fig)


def schuler_foucault(t: np.ndarray, north: np.ndarray, east: np.ndarray, sample: int,  # noqa: PLR0913  (the trace and the two periods it is read against)
                     schuler: float, foucault: float, latitude_deg: float) -> str:
    """One sample's unaided position error, north and east over time with the Schuler period's
    multiples marked (and the Foucault period's, where the mission holds one), and its path in
    the north/east plane, whose Schuler swing turns at the Foucault rate.

    Parameters
    ----------
    t : numpy.ndarray
        (T,) [s].
    north, east : numpy.ndarray
        (T,) the sample's errors [m].
    sample : int
        Its index.
    schuler, foucault : float
        The periods [s] (foucault inf at the equator).
    latitude_deg : float
        [deg].

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.0), gridspec_kw={"width_ratios": [2.2, 1]})
    ax = axes[0]
    k, unit = _time_axis(t)
    ax.plot(t / k, north, color="tab:blue", lw=1.0, label="north")
    ax.plot(t / k, east, color="tab:orange", lw=1.0, label="east")
    span = t[-1] - t[0]
    for j in range(1, int(span // schuler) + 1):
        ax.axvline((t[0] + j * schuler) / k, color="tab:green", lw=0.7, ls=":",
                   label=f"Schuler period {schuler / 60:.1f} min, multiples" if j == 1 else None)
    turn = 360.0 * span / foucault if np.isfinite(foucault) else 0.0
    way = "clockwise" if latitude_deg > 0 else "anticlockwise"
    if np.isfinite(foucault) and span >= foucault:
        for j in range(1, int(span // foucault) + 1):
            ax.axvline((t[0] + j * foucault) / k, color="tab:purple", lw=1.2, ls="--",
                       label=f"Foucault period {foucault / 3600:.2f} h at {latitude_deg:.0f} deg" if j == 1 else None)
        said = (f"Foucault: the Schuler swing's plane turns {way} (seen from above) once in {foucault / 3600:.2f} h "
                f"at {latitude_deg:.0f} deg, {turn / 360:.2g} turns over the mission")
    elif np.isfinite(foucault):
        said = (f"Foucault period 2 pi / (Omega sin L) = {foucault / 3600:.2f} h at {latitude_deg:.0f} deg: longer than "
                f"this {span / 3600:.3g} h mission, so it holds no Foucault period; the Schuler swing's plane turns "
                f"{turn:.0f} deg {way} over it")
    else:
        said = "At the equator the Schuler swing's plane does not turn: no Foucault oscillation."
    if span < schuler:
        said = (f"The mission, {span / 60:.3g} min, is shorter than the Schuler period {schuler / 60:.1f} min: it "
                f"holds no whole Schuler oscillation, and none is marked. {said}")
    ax.set(xlabel=f"time [{unit}]", ylabel="position error, unaided [m]", title=f"sample {sample}: Schuler oscillation")
    ax.legend(fontsize=6, loc="upper left")
    ax = axes[1]
    ax.plot(east, north, color="0.3", lw=0.8)
    ax.plot([east[0]], [north[0]], "o", color="tab:green", ms=4, label="start")
    ax.plot([east[-1]], [north[-1]], "s", color="tab:red", ms=4, label="end")
    ax.set(xlabel="east [m]", ylabel="north [m]", title="its path, north against east")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=6)
    fig.supxlabel(textwrap.fill(said, 140), fontsize=6.5, color="tab:purple")
    return svg(fig)
