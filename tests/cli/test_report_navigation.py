"""The report's navigation page: the error ellipse against a known normal error, the Schuler
and Foucault periods against their closed forms, the page's numbers against summary.json in
nmi and m in both formats, its figures, and an older results folder without the statistics."""

from __future__ import annotations

import io
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pypdf
import pytest
import scipy.stats as sps
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.report import figures
from oscbudget.report.content import context, num
from oscbudget.report.navigation import SIGNED, chi2_scale, error_ellipse, foucault_period, schuler_period

ROOT = Path(__file__).resolve().parents[2]
NMI = 1852.0  # the international nautical mile [m]
SIDEREAL_DAY = 86164.0905  # [s]: 2 pi / Omega


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def pdf_text(path: Path) -> str:
    return "\n".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(path.read_bytes())).pages)


def html_text(path: Path) -> str:
    html = re.sub(r"<svg.*?</svg>", " ", path.read_text(), flags=re.S).replace("<wbr>", "")
    return re.sub(r"<[^>]+>", " ", html)


def test_chi2_scale_is_the_two_dof_quantile():
    # the oracle: scipy's chi-square quantile with 2 degrees of freedom
    for p in (0.1, 0.5, 0.9, 0.95, 0.99):
        assert chi2_scale(p) == pytest.approx(math.sqrt(sps.chi2.ppf(p, 2)), rel=1e-12)
    assert round(chi2_scale(0.5), 4) == 1.1774 and round(chi2_scale(0.95), 4) == 2.4477


def test_error_ellipse_recovers_a_known_normal_error():
    """20,000 draws of a normal error with sigmas 300 m and 100 m, the major axis at 30 deg east
    of north, mean (50, -20) m. Tolerances: a sigma's estimate has the relative sd 1/sqrt(2 N)
    = 0.5 %, held to 2 % (4 sd); the axis's angle the sd s1 s2 / ((s1^2 - s2^2) sqrt(N)) = 0.15 deg,
    held to 1 deg; the fraction inside each ellipse to 3 binomial sigmas of its probability."""
    n, s1, s2, az = 20_000, 300.0, 100.0, math.radians(30.0)
    rng = np.random.default_rng(np.random.SeedSequence(35))
    u = np.array([math.cos(az), math.sin(az)])  # (north, east)
    v = np.array([-math.sin(az), math.cos(az)])
    x = np.array([50.0, -20.0]) + np.outer(rng.normal(0, s1, n), u) + np.outer(rng.normal(0, s2, n), v)
    e = error_ellipse(x[:, 0], x[:, 1])
    assert e.sigma[0] == pytest.approx(s1, rel=0.02) and e.sigma[1] == pytest.approx(s2, rel=0.02)
    assert abs(math.degrees(e.azimuth) - 30.0) < 1.0
    assert np.allclose(e.centre, [50.0, -20.0], atol=4 * s1 / math.sqrt(n))
    assert np.allclose(np.abs(e.axes.T @ e.axes), np.eye(2), atol=1e-12)  # orthonormal eigen-axes
    for p in (0.50, 0.95):
        a, b = e.semi_axes(p)
        d = x - e.centre
        inside = np.mean((d @ e.axes[:, 0] / a) ** 2 + (d @ e.axes[:, 1] / b) ** 2 <= 1.0)
        assert abs(inside - p) <= 3 * math.sqrt(p * (1 - p) / n), (p, inside)
        ring = e.outline(p)  # the drawn curve lies on the same ellipse
        r = ring - e.centre
        assert np.allclose((r @ e.axes[:, 0] / a) ** 2 + (r @ e.axes[:, 1] / b) ** 2, 1.0, atol=1e-12)


def test_periods_against_their_closed_forms():
    g, radius = 9.80665, 6_371_000.0
    assert schuler_period(g, radius) / 60 == pytest.approx(2 * math.pi * math.sqrt(radius / g) / 60, rel=1e-12)
    assert round(schuler_period(g, radius) / 60, 1) == 84.4
    # the Foucault pendulum's frequency sqrt(W_s^2 + (Omega sin L)^2): 0.1 % shorter at 52 deg
    lat = math.radians(52.0)
    w = math.sqrt(g / radius + (2 * math.pi / SIDEREAL_DAY * math.sin(lat)) ** 2)
    assert schuler_period(g, radius, lat) == pytest.approx(2 * math.pi / w, rel=1e-6)
    assert foucault_period(math.radians(45.0)) / 3600 == pytest.approx(SIDEREAL_DAY / math.sin(math.pi / 4) / 3600,
                                                                       rel=1e-6)
    assert round(foucault_period(math.radians(45.0)) / 3600, 2) == 33.85
    assert math.isinf(foucault_period(0.0))


def test_the_figure_names_a_foucault_period_only_where_the_mission_holds_one():
    ts, tf = schuler_period(9.80665, 6_371_000.0), foucault_period(math.radians(45.0))
    for hours, shown in ((2.0, False), (40.0, True)):
        t = np.linspace(0, hours * 3600, 2000)
        z = 1e3 * np.exp(1j * 2 * np.pi * t / tf) * np.sin(2 * np.pi * t / ts)  # a swing turning at the Foucault rate
        svg = figures.schuler_foucault(t, z.real, z.imag, 0, ts, tf, 45.0)
        assert "Schuler period 84.4 min" in svg
        assert ("Foucault period 33.85 h at 45 deg" in svg) is shown
        assert ("longer than this" in svg) is not shown


@pytest.fixture(scope="module")
def navigator(tmp_path_factory):
    """og3-navigator (two_axis, aided, 52 deg N, 2 h) at 120 samples, its report written."""
    out = tmp_path_factory.mktemp("nav") / "res"
    r = invoke("run", ROOT / "profiles" / "og3-navigator.yaml", "-o", out, "--samples", 120, "-q")
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    out = tmp_path_factory.mktemp("step") / "res"
    r = invoke("run", ROOT / "profiles" / "og1-step.yaml", "-o", out, "--samples", 200, "-q")
    assert r.exit_code == 0, r.output
    return out


def _summary(res: Path) -> dict:
    summary = json.loads((res / "summary.json").read_text())
    assert "navigation_statistics" in summary and "cep_history" in summary
    return summary


def test_the_page_holds_every_statistic_in_nmi_and_m(navigator):
    summary = _summary(navigator)
    stats = summary["navigation_statistics"]
    assert set(stats) == {"ins.position_error_final", "conventional.position_error_final",
                          "nav.aided_position_error_final"}
    html, pdf = html_text(navigator / "report.html"), pdf_text(navigator / "report.pdf")
    for body in (html, pdf):
        assert "Navigation" in body and "CEP50" in body and "2DRMS" in body and "CEP rate" in body
        for entry in stats.values():
            for key in ("cep50", "cep95", "drms", "twice_drms", "cep_rate"):
                per = 3600.0 if key == "cep_rate" else 1.0  # the rate per hour
                value = entry[key]["value"]
                assert num(value * per / NMI) in body and num(value * per) in body, key
                lo, hi = entry[key]["ci"]
                if lo is not None and hi is not None:
                    assert f"[{num(lo * per / NMI)}, {num(hi * per / NMI)}]" in body, key
        assert "nmi/h" in body and "m/h" in body


def test_the_page_draws_the_scatter_cep_and_schuler_figures(navigator):
    summary = _summary(navigator)
    ctx = context(navigator)
    figs = ctx["figures"]
    for name in ("nav_scatter", "nav_cep", "nav_schuler"):
        assert figs.get(name), name
    # the ellipses are drawn from the signed pairs that samples.parquet holds
    import pandas as pd

    frame = pd.read_parquet(navigator / "samples.parquet")
    for metric, entry in summary["navigation_statistics"].items():
        north, east = (frame[c].to_numpy() for c in SIGNED[metric])
        # each panel's title: the covariance's principal sigmas (largest first) and CEP50
        s1, s2 = np.sqrt(np.linalg.eigvalsh(np.cov(north, east)))[::-1]
        assert f"σ {s1:.4g}, {s2:.4g} m; major at" in figs["nav_scatter"], metric
        assert f"CEP50 {entry['cep50']['value']:.4g} m" in figs["nav_scatter"], metric
    assert "CEP circle" in figs["nav_scatter"] and "95% error ellipse (2.448 σ)" in figs["nav_scatter"]
    assert "CEP rate" in figs["nav_cep"] and "nmi/h" in figs["nav_cep"]
    # 2 h at 52 deg: the figure says the mission holds no Foucault period
    assert "Schuler period 84.3 min" in figs["nav_schuler"] and "longer than this 2 h mission" in figs["nav_schuler"]
    html = (navigator / "report.html").read_text()
    assert html.count("<svg") >= len([f for f in figs.values() if f])
    assert "true position (the origin)" in pdf_text(navigator / "report.pdf").replace("\n", " ")


def test_single_axis_shows_the_radial_error_histogram(single):
    _summary(single)
    ctx = context(single)
    assert ctx["navigation"]["shown"] and not ctx["navigation"]["two_axis"]
    assert ctx["figures"].get("nav_scatter") and "radial error |x|" in ctx["figures"]["nav_scatter"]
    assert "nav_schuler" not in ctx["figures"]
    assert "|x|" in html_text(single / "report.html")


def test_an_older_results_folder_omits_the_page_and_says_why(navigator, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(navigator, old)
    summary = json.loads((old / "summary.json").read_text())
    for key in ("navigation_statistics", "cep_history"):
        summary.pop(key, None)
    (old / "summary.json").write_text(json.dumps(summary))
    r = invoke("report", old)
    assert r.exit_code == 0, r.output
    why = "has no navigation_statistics"
    for body in (html_text(old / "report.html"), pdf_text(old / "report.pdf")):
        assert "Navigation" in body and why in body.replace("\n", " ")
        assert "2DRMS" not in body
    assert not any(k.startswith("nav_") for k, v in context(old)["figures"].items() if v)


def test_a_limit_on_each_statistic_is_shown_beside_its_estimate(tmp_path):
    """A profile whose own limits name every navigation statistic: the run, its gate and its
    report go through (a drms or CEP-rate limit is no percentile, and the report once took it
    for one), and the report's limits table shows each statistic's estimate from summary.json."""
    text = (ROOT / "profiles" / "og1-step.yaml").read_text()
    assert "\nlimits:" not in text
    text += ("\nlimits:\n"
             "  - {metric: ins.position_error_final, statistic: cep50, max: 1 nmi}\n"
             "  - {metric: ins.position_error_final, statistic: cep95, max: 1 nmi}\n"
             "  - {metric: ins.position_error_final, statistic: drms, max: 1 nmi}\n"
             "  - {metric: ins.position_error_final, statistic: twice_drms, max: 1 nmi}\n"
             "  - {metric: ins.position_error_final, statistic: cep_rate, max: 1 nmi/h}\n")
    prof = tmp_path / "limited.yaml"
    prof.write_text(text)
    out = tmp_path / "res"
    r = invoke("run", prof, "-o", out, "--samples", 60, "-q", "--gate")
    assert r.exit_code in (0, 2, 3), r.output  # pass, fail or inconclusive: the gate's, not a crash
    assert (out / "report.html").is_file() and (out / "report.pdf").is_file()
    summary = json.loads((out / "summary.json").read_text())
    stats = summary["navigation_statistics"]["ins.position_error_final"]
    views = {v["statistic"]: v for v in context(out)["limits"]}
    assert set(views) == {"CEP50", "CEP95", "DRMS", "2DRMS", "CEP rate"}
    html, pdf = html_text(out / "report.html"), pdf_text(out / "report.pdf")
    for label, key in (("CEP50", "cep50"), ("CEP95", "cep95"), ("DRMS", "drms"), ("2DRMS", "twice_drms"),
                       ("CEP rate", "cep_rate")):
        value, bound = stats[key]["value"], 1852.0 / (3600.0 if key == "cep_rate" else 1.0)
        view = views[label]
        assert view["ok"] == (value <= bound), label
        for body in (html, pdf):
            assert view["estimate"] in body and view["margin"] in body, label


#: og3-navigator cut to 30 min, unaided: a short two_axis run for the small and degenerate cases
SHORT = """name: short navigator
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.2 um}
motion:
  duration: 30 min
  segments:
    - {until: 5 min, a_z: 1 g}
    - {until: 8 min, a_z: 1.15 g, a_x: 0.25 g, ramp: 10 s}
    - {until: 30 min, a_z: 1 g, ramp: 10 s}
ins:
  model: two_axis
  latitude: 52 deg
  gyro_x_axis: east
  initial_tilt: {dist: normal, mean: 0 rad, sd: 10 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 30 ug}
  accelerometer_noise: 10 ug/sqrt(Hz)
run: {samples: 20, seed: 7, output_step: 2 s}
"""

#: the same with nothing dispersed and no error source: every final error is zero
STILL = """name: still navigator
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: 0 um
  z_c: 0 um
motion:
  duration: 30 min
  segments:
    - {until: 30 min, a_z: 1 g}
ins:
  model: two_axis
  latitude: 52 deg
  gyro_x_axis: east
  initial_tilt: 0 urad
  accelerometer_bias: 0 ug
run: {samples: 10, seed: 5, output_step: 2 s}
"""


def _run(tmp_path: Path, text: str, *args) -> Path:
    prof = tmp_path / "p.yaml"
    prof.write_text(text)
    out = tmp_path / "res"
    r = invoke("run", prof, "-o", out, "-q", *args)
    assert r.exit_code == 0, r.output
    return out


def _page(res: Path) -> str:
    """The navigation section of both formats' text, whitespace folded."""
    html = html_text(res / "report.html")
    pdf = pdf_text(res / "report.pdf")
    return " ".join((html + " " + pdf).split())


@pytest.mark.parametrize("samples", [1, 2])
def test_a_run_of_one_or_two_samples_writes_its_page_without_the_scatter(tmp_path, samples):
    """A covariance of 1 or 2 samples is no ellipse: the page says so, and the report is
    written by the run and by `oscbudget report` alike (the run's hint sent the user there)."""
    out = _run(tmp_path, SHORT, "--samples", samples)
    assert (out / "report.html").is_file() and (out / "report.pdf").is_file()
    figs = context(out)["figures"]
    assert not figs["nav_scatter"] and figs["nav_cep"] and figs["nav_schuler"]
    said = f"The run has {samples} sample{'s' if samples > 1 else ''}: the scatter of the final errors"
    assert said in _page(out)
    assert "a run before they were added" not in _page(out)  # the old-folder reason is not the one
    (out / "report.html").unlink()
    r = invoke("report", out)
    assert r.exit_code == 0, r.output
    assert said in " ".join(html_text(out / "report.html").split())


@pytest.mark.parametrize("damage", ["traces", "cep_history", "signed"])
def test_a_folder_missing_a_figures_input_says_why_in_its_place(navigator, tmp_path, damage):
    import pandas as pd

    res = tmp_path / "res"
    shutil.copytree(navigator, res)
    if damage == "traces":
        (res / "traces.npz").unlink()
    elif damage == "cep_history":
        summary = json.loads((res / "summary.json").read_text())
        del summary["cep_history"]
        (res / "summary.json").write_text(json.dumps(summary))
    else:
        frame = pd.read_parquet(res / "samples.parquet")
        frame.drop(columns=[c for pair in SIGNED.values() for c in pair]).to_parquet(res / "samples.parquet")
    r = invoke("report", res)
    assert r.exit_code == 0, r.output
    figs = context(res)["figures"]
    name, said = {"traces": ("nav_schuler", "holds no traces of the two-axis platform"),
                  "cep_history": ("nav_cep", "holds no cep_history, so CEP over the mission is not drawn"),
                  "signed": ("nav_scatter", "has no signed north/east pair of ins.position_error_final")}[damage]
    assert not figs[name]
    assert all(figs[k] for k in ("nav_scatter", "nav_cep", "nav_schuler") if k != name)
    assert said in _page(res)


def test_final_errors_all_zero_draw_no_ellipse_and_say_there_is_no_spread(tmp_path):
    out = _run(tmp_path, STILL)
    frame = __import__("pandas").read_parquet(out / "samples.parquet")
    assert not np.any(frame[list(SIGNED["ins.position_error_final"])].to_numpy())  # the case: all zero
    svg = context(out)["figures"]["nav_scatter"]
    assert "no spread" in svg and "major at" not in svg
    assert "there is no spread" in _page(out)


def test_identical_final_errors_or_equal_sigmas_name_no_axis():
    north, east = np.full(10, 5.0), np.full(10, -3.0)
    e = error_ellipse(north, east)
    assert e.sigma == (0.0, 0.0) and not e.spread
    svg = figures.error_scatter([{"title": "x", "north": north, "east": east, "samples": 10, "ellipse": e,
                                  "cep50": math.hypot(5.0, 3.0)}])
    assert "no spread" in svg and "major at" not in svg
    # four points on a square about the origin: covariance (2/3) I, every direction an eigen-axis
    north, east = np.array([1.0, -1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, -1.0])
    e = error_ellipse(north, east)
    assert e.spread and e.round and e.sigma[0] == pytest.approx(math.sqrt(2 / 3), rel=1e-12)
    svg = figures.error_scatter([{"title": "x", "north": north, "east": east, "samples": 4, "ellipse": e,
                                  "cep50": 1.0}])
    assert "no major axis" in svg and "major at" not in svg


def test_a_mission_shorter_than_a_schuler_period_says_so():
    ts, tf = schuler_period(9.80665, 6_371_000.0), foucault_period(math.radians(52.0))
    t = np.linspace(0, 1800.0, 901)
    svg = figures.schuler_foucault(t, np.sin(t / 800), np.cos(t / 800), 0, ts, tf, 52.0)
    assert "The mission, 30 min, is shorter than the Schuler period 84.4 min" in svg
    assert "Schuler period 84.4 min, multiples" not in svg  # no marker drawn
    t = np.linspace(0, 7200.0, 901)
    svg = figures.schuler_foucault(t, np.sin(t / 800), np.cos(t / 800), 0, ts, tf, 52.0)
    assert "shorter than the Schuler period" not in svg


def test_a_one_valued_histogram_has_no_axis_offset():
    # a 1-sample run's histogram: one bar at 30.9565; its ticks once read '1e-5+3.09565e1'
    for draw in (lambda v: figures.histograms([(v, "ins.position_error_final", "m", None)]),
                 lambda v: figures.radial_histogram([("x", v, float(v[0]), float(v[0]))])):
        labels = re.findall(r">([^<>]{1,40})</text>", draw(np.array([30.9565])))
        assert not any(re.search(r"e[-\u2212]?\d+\s*\+", s) for s in labels), labels  # no offset text
        ticks = [float(s) for s in labels if re.fullmatch(r"-?\d+(\.\d+)?", s)]
        assert any(29.0 < v < 33.0 for v in ticks), labels  # plain ticks about the value


def test_every_percentile_limit_of_a_metric_is_drawn(tmp_path):
    """A P95 limit and a cep50 limit (the P50) on one metric: both are drawn on its histogram,
    and its Wilks count is the more demanding one's (P95 at 0.95: 59; P50 at 0.95: 5)."""
    text = SHORT + ("limits:\n"
                    "  - {metric: ins.position_error_final, percentile: 95, max: 50 km, confidence: 0.95}\n"
                    "  - {metric: ins.position_error_final, statistic: cep50, max: 20 km}\n")
    out = _run(tmp_path, text, "--samples", 10)
    ctx = context(out)
    assert "ins.position_error_final" in ctx["headline"]
    svg = ctx["figures"]["histograms"]
    assert "limit 5e+04 at P95" in svg and "limit 2e+04 at P50" in svg
    row = next(s for s in ctx["stats"] if s["name"] == "ins.position_error_final")
    assert row["wilks"] == 59 and row["wilks_at"] == "P95 at 0.95"
