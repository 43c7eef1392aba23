"""The report: both formats for every example profile, their numbers against summary.json,
escaping, rebuilding from saved results, custom templates, and a look in a real browser."""

from __future__ import annotations

import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pypdf
import pytest
import typst
from click.testing import CliRunner

from oscbudget.analyses.stats import wilks_samples
from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.montecarlo.run import run_budget, simulate, with_overrides
from oscbudget.report import template_dir, typst_string
from oscbudget.report.content import SCALES, num, shown
from oscbudget.sampling import SampleSet, draw
from oscbudget.studies.breakdown import budget_table, contributors

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "profiles").glob("*.yaml"))
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def pdf_text(path: Path) -> str:
    reader = pypdf.PdfReader(io.BytesIO(path.read_bytes()))
    return "\n".join(p.extract_text() for p in reader.pages)


def html_text(path: Path) -> str:
    """The HTML's visible text (tags and the figures' SVG dropped, <wbr> joined)."""
    html = path.read_text()
    html = re.sub(r"<svg.*?</svg>", " ", html, flags=re.S)
    html = html.replace("<wbr>", "")
    return re.sub(r"<[^>]+>", " ", html)


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Every example profile run with few samples, report written by `oscbudget run`."""
    out = {}
    for path in EXAMPLES:
        folder = tmp_path_factory.mktemp(path.stem)
        r = invoke("run", path, "-o", folder / "res", "--samples", 24, "-q")
        assert r.exit_code == 0, (path.name, r.output)
        out[path.stem] = folder / "res"
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", [p.stem for p in EXAMPLES])
def test_both_formats_hold_the_summary_numbers(reports, name):
    res = reports[name]
    summary = json.loads((res / "summary.json").read_text())
    html = (res / "report.html").read_text()
    # one self-contained file: no script, no stylesheet or image fetched from anywhere
    assert not re.search(r"<script|<link|<img|src=|url\((?!#)", html)  # url(#id): a local clip path
    assert not re.search(r"https?://(?!www\.w3\.org)", html)
    text, pdf = html_text(res / "report.html"), pdf_text(res / "report.pdf")
    for body in (text, pdf):
        assert summary["profile"]["sha256"] in body.replace("\n", "")
        # in the report's display units (one per quantity, as the figures show them)
        for metric, m in summary["metrics"].items():
            for key in ("mean", "p95", "p99"):
                assert shown(m[key], m["unit"]) in body, (name, metric, key)
        for row in summary["budget"]["rows"]:
            for metric in summary["budget"]["metrics"]:
                assert shown(row["sigma"][metric], summary["metrics"][metric]["unit"]) in body
    if summary.get("consistency"):
        assert num(summary["consistency"]["nees_mean"]) in pdf
        assert num(summary["consistency"]["nees_mean"]) in text


def test_user_strings_are_text_in_both_formats(tmp_path):
    evil = '<script>alert("x")</script> #set $a$ \\ [b] *c* _d_ @e'
    prof = (ROOT / "profiles" / "og2-rate.yaml").read_text().replace("name: OG2 rate gyro, 2 g pull-up",
                                                                    f"name: '{evil}'")
    path = tmp_path / "evil.yaml"
    path.write_text(prof)
    r = invoke("run", path, "-o", tmp_path / "res", "--samples", 8, "-q")
    assert r.exit_code == 0, r.output
    html = (tmp_path / "res" / "report.html").read_text()
    assert "<script>" not in html and "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt;" in html
    assert evil in pdf_text(tmp_path / "res" / "report.pdf").replace("\n", " ")


def test_typst_string_escapes_quotes_and_backslashes():
    assert typst_string('a "b" \\ c\nd') == '"a \\"b\\" \\\\ c\\nd"'


def test_report_rebuilds_from_saved_results_and_takes_other_templates(tmp_path):
    res = tmp_path / "res"
    assert invoke("run", ROOT / "profiles" / "og3-tuned.yaml", "-o", res, "--samples", 8, "--no-report", "-q").exit_code == 0
    assert not (res / "report.html").exists()
    r = invoke("report", res)
    assert r.exit_code == 0 and (res / "report.html").exists() and (res / "report.pdf").exists()
    mine = tmp_path / "mine"
    shutil.copytree(template_dir(), mine)
    (mine / "report.html.j2").write_text((mine / "report.html.j2").read_text().replace("Error budget:", "Budget of"))
    assert invoke("report", res, "--templates", mine).exit_code == 0
    assert "Budget of" in (res / "report.html").read_text()
    (mine / "report.typ.j2").unlink()
    r = CliRunner().invoke(cli, ["report", str(res), "--templates", str(mine)])
    assert r.exit_code == 2 and "report.typ.j2" in r.output
    r = CliRunner().invoke(cli, ["report", str(tmp_path / "nothing")])
    assert r.exit_code == 2 and "no oscbudget results" in r.output


def test_templates_ship_inside_the_package_build():
    text = (ROOT / "pyproject.toml").read_text()
    assert '"oscbudget.templates" = "reports/templates"' in text
    assert sorted(p.name for p in template_dir().iterdir()) == ["compare.html.j2", "compare.typ.j2", "paper.html.j2",
                                                                 "paper.typ.j2", "report.html.j2", "report.typ.j2"]


def test_budget_rows_are_one_at_a_time_runs(tmp_path):
    # x_c alone, z_c alone, tilt alone: each row is that input's own spread; with inputs
    # that act linearly (the final position is linear in x_c, z_c, tilt and bias) the rows'
    # RSS is the full sigma to sampling error
    prof = with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=400)
    table = budget_table(prof)
    keys = [r["key"] for r in table["rows"]]
    assert keys == [c.key for c in contributors(prof)]
    assert {"gyro.x_c", "gyro.z_c", "ins.initial_tilt", "ins.accelerometer_bias"} <= set(keys)
    tot = table["totals"]["ins.position_error_final"]
    assert tot["rss_over_sigma"] == pytest.approx(1.0, abs=0.1)
    # the x_c row against linearity: the final position error moves with x_c alone at the
    # slope two runs at nominal -+ 0.5 um give (every other input nominal), so the row's
    # sigma is that slope times the spread of the x_c values drawn for the table's samples
    # (1e-9: the analytic tier is linear in x_c; seen 1e-11)
    row = next(r for r in table["rows"] if r["key"] == "gyro.x_c")
    drawn = draw(prof, 0, table["samples"]).values["gyro.x_c"]
    values = {d.path: np.full(2, d.nominal()) for d in prof.dispersed()}
    values["gyro.x_c"] = values["gyro.x_c"] + np.array([-0.5e-6, 0.5e-6])
    ends = simulate(prof, SampleSet(np.arange(2), values)).metrics
    for k in ("ins.position_error_final", "ins.tilt_peak"):
        slope = (ends[k][1] - ends[k][0]) / 1e-6
        assert row["sigma"][k] == pytest.approx(abs(slope) * np.std(drawn, ddof=1), rel=1e-9), k
    full = run_budget(with_overrides(prof, samples=400)).metrics["ins.position_error_final"]
    assert tot["sigma"] == pytest.approx(float(np.std(full, ddof=1)), rel=1e-12)


def test_wilks_sample_sizes():
    assert wilks_samples(0.95, 0.95) == 59
    assert wilks_samples(0.95, 0.90) == 45
    assert wilks_samples(0.99, 0.95) == 299


def _chromium() -> str | None:
    found = shutil.which("chromium")
    if found:
        return found
    try:  # Debian's package, as the test set-up allows
        subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], capture_output=True, timeout=600, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return shutil.which("chromium")


@pytest.mark.slow
def test_report_html_renders_in_headless_chromium(reports, tmp_path):
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium: Debian's package could not be installed here (apt-get install chromium)")
    shot = tmp_path / "report.png"
    html = reports["transport-aided"] / "report.html"
    done = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1100,2400",
                           f"--screenshot={shot}", html.as_uri()], capture_output=True, timeout=120, check=False)
    assert shot.exists() and shot.stat().st_size > 50_000, done.stderr[-2000:]
    # the PDF's pages as pictures, from the same typst source
    pages = typst.compile(str(_typst_source(reports["transport-aided"], tmp_path)), root=str(tmp_path / "typ"),
                          ignore_system_fonts=True, format="png", ppi=40)
    assert len(pages) >= 3 and all(len(p) > 10_000 for p in pages)


def _typst_source(res: Path, tmp: Path) -> Path:
    from oscbudget.report import render

    _, typ, files = render(res)
    d = tmp / "typ"
    d.mkdir()
    for name, svg in files.items():
        (d / name).write_text(svg)
    (d / "report.typ").write_text(typ)
    return d / "report.typ"


def test_paper_writes_the_same_kind_of_report(tmp_path):
    r = invoke("paper", "-o", tmp_path)
    assert r.exit_code == 0
    rep = json.loads((tmp_path / "paper.json").read_text())
    text, pdf = html_text(tmp_path / "paper.html"), pdf_text(tmp_path / "paper.pdf")
    for body in (text, pdf):
        for table in ("table2", "table3"):
            for key, row in rep[table].items():
                assert key in body
                assert num(row["printed"] * 1e9) in body and num(row["oscbudget"] * 1e9) in body
        assert body.count("disagrees") == sum(r["flag"] for t in ("table2", "table3") for r in rep[t].values()) + sum(
            c["flag"] for c in rep["claims"])


def test_a_failed_report_leaves_the_results_whole(tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(template_dir(), broken)
    (broken / "report.typ.j2").write_text("#table(columns: [\n")  # not typst
    r = CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "og3-tuned.yaml"), "-o", str(tmp_path / "res"),
                                 "--samples", "8", "-q", "--templates", str(broken)])
    assert r.exit_code == 2 and "typst" in r.output and "the results are written" in r.output
    assert (tmp_path / "res" / "summary.json").exists() and not (tmp_path / "res" / "report.pdf").exists()
    assert invoke("report", tmp_path / "res").exit_code == 0  # the shipped templates rebuild it


def test_one_display_unit_per_quantity():
    """The report shows a rate in deg/h and an angle in urad wherever it shows them (the
    histograms did already): 1 deg/h is 4.848e-6 rad/s, 1 urad 1e-6 rad."""
    assert shown(4.84813681e-6, "rad/s") == "1" and shown(2e-6, "rad") == "2" and shown(3.0, "m") == "3"
    assert SCALES["rad/s"][1] == "deg/h" and SCALES["rad"][1] == "urad"


def test_the_report_closes_the_traces_file_it_read(tmp_path, monkeypatch):
    # context() opened traces.npz and left it to the garbage collector: a ResourceWarning that
    # pytest raised in whichever later test the collection fell in
    from oscbudget.report.content import context
    from oscbudget.results.folder import ResultsFolder

    res = tmp_path / "res"
    assert invoke("run", ROOT / "profiles" / "og3-tuned.yaml", "-o", res, "--samples", 8, "--no-report", "-q").exit_code == 0
    opened = []
    real = ResultsFolder.traces

    def spy(self):
        tr = real(self)
        opened.append(tr)
        return tr

    monkeypatch.setattr(ResultsFolder, "traces", spy)
    assert context(res)["figures"]
    assert len(opened) == 1 and isinstance(opened[0], dict)  # read whole: no file left open
    assert all(isinstance(v, np.ndarray) for v in opened[0].values())
