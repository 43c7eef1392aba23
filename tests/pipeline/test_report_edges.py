"""The report on what users give it: a single-axis platform with the navigation layer (the
README's own gyro.errors snippet), a template that fails, a folder without its traces, a
name the PDF's fonts cannot show. A report that fails comes after the results and the gate:
the verdict is given, the chunks are kept, and `oscbudget report` writes it later."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pypdf
import pytest
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.report import pdf_missing, template_dir, typst_string
from oscbudget.report.content import horizontal

ROOT = Path(__file__).resolve().parents[2]

#: the README's gyro.errors snippet on a single-axis platform: the navigation layer, one channel
SNIPPET = """\
name: OG1 with the datasheet's terms
gyro:
  preset: OG1
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  errors: {bias: 0.01 deg/h, arw: 0.002 deg/sqrt(h)}
motion:
  duration: 120 s
  segments:
    - {until: 10 s, a_z: 1 g}
    - {until: 120 s, a_z: 4 g}
ins: {model: single_axis%s}
run: {samples: 48, seed: 4}
limits:
  - {metric: ins.position_error_peak, percentile: 95, max: 1 km}
"""


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _profile(tmp_path, ins="", name=None):
    text = SNIPPET % ins
    if name is not None:
        text = text.replace("name: OG1 with the datasheet's terms", f"name: {name}")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("ins", ["", ", accelerometer_noise: 20 ug/sqrt(Hz)", ", accelerometer_scale_factor: 100 ppm",
                                 ", aiding: {position_fix: {every: 10 s, sigma: 5 m}}"])
def test_every_single_axis_profile_with_the_navigation_layer_gets_its_report(tmp_path, ins):
    """Each exited 2 after the Monte Carlo: np.hypot(*x) on a one-channel trace."""
    out = tmp_path / "res"
    r = invoke("run", _profile(tmp_path, ins), "-o", out, "-q", "--gate")
    assert r.exit_code == 0, r.output
    assert (out / "report.pdf").stat().st_size > 0 and "gate: PASS" in r.output


def test_the_horizontal_error_of_one_channel_is_its_magnitude_and_of_two_their_length():
    x = np.array([[[3.0], [-4.0]]])
    assert horizontal(x).tolist() == [[3.0, 4.0]]
    assert horizontal(np.array([[3.0, 4.0]])).tolist() == [5.0]


def _broken_templates(tmp_path, body):
    broken = tmp_path / "templates"
    shutil.copytree(template_dir(), broken)
    (broken / "report.html.j2").write_text(body)
    return broken


@pytest.mark.parametrize("body, words", [
    ("<p>{{ 1/0 }}</p>", "ZeroDivisionError: division by zero"),
    ("<p>\n\n{{ name.nope() }}</p>", "report.html.j2 line 3"),
])
def test_a_template_that_raises_is_a_message_and_the_gate_keeps_its_verdict(tmp_path, body, words):
    """A template with {{ 1/0 }} gave exit 4; a report that failed after the Monte Carlo took
    the gate's verdict and the chunks with it."""
    out = tmp_path / "res"
    r = invoke("run", _profile(tmp_path), "-o", out, "-q", "--gate", "--templates", _broken_templates(tmp_path, body))
    assert r.exit_code == 2, r.output
    assert "gate: PASS" in r.output and words in r.stderr and "the results are written in" in r.stderr
    assert json.loads((out / "summary.json").read_text())["gate"]["verdict"] == "pass"
    assert (out / ".chunks" / "run.json").exists()  # the run can still be grown
    assert not (out / "report.html").exists()
    grown = invoke("run", _profile(tmp_path), "-o", out, "-q", "--samples", 60, "--resume", "--no-report")
    assert grown.exit_code == 0 and json.loads((out / "summary.json").read_text())["samples"] == 60


def test_a_failing_template_does_not_hide_a_failed_gate(tmp_path):
    out = tmp_path / "res"
    prof = _profile(tmp_path)
    prof.write_text(prof.read_text().replace("max: 1 km", "max: 1 mm"))
    r = invoke("run", prof, "-o", out, "-q", "--gate", "--templates", _broken_templates(tmp_path, "{{ 1/0 }}"))
    assert r.exit_code == 1 and "gate: FAIL" in r.output, r.output


def test_a_folder_without_its_traces_gets_a_report_that_says_so(tmp_path):
    """A missing traces.npz read as a template error."""
    out = tmp_path / "res"
    assert invoke("run", _profile(tmp_path), "-o", out, "-q", "--no-report").exit_code == 0
    (out / "traces.npz").unlink()
    r = invoke("report", out)
    assert r.exit_code == 0, r.output
    html = (out / "report.html").read_text()
    assert "holds no traces.npz, so the figures of the samples" in html
    pdf = "".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO((out / "report.pdf").read_bytes())).pages)
    assert "histories are left out" in pdf


def test_a_name_the_pdf_fonts_cannot_show_is_written_as_code_points_and_said_so(tmp_path):
    """CJK printed as empty boxes. The PDF falls back to DejaVu Sans (matplotlib's), whose
    character map has Greek, Cyrillic and Latin's accents but no Han: those are written as
    U+XXXX, the report says so, and report.html keeps them."""
    assert pdf_missing("OG1 Ω Ł Привет — µ") == [] and pdf_missing("陀螺 OG1") == ["螺", "陀"]
    assert typst_string("陀 Ω") == '"U+9640 Ω"'
    out = tmp_path / "res"
    assert invoke("run", _profile(tmp_path, name='"陀螺仪 OG1 Ω"'), "-o", out, "-q").exit_code == 0
    pdf = "".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO((out / "report.pdf").read_bytes())).pages)
    assert "U+9640U+87BAU+4EEA OG1 Ω" in pdf and "no glyph for 3 character(s)" in pdf
    assert "陀螺仪 OG1 Ω" in (out / "report.html").read_text()


@pytest.mark.parametrize("damage", ["cut", "garbage"])
def test_a_damaged_traces_file_is_named_not_a_traceback(tmp_path, damage):
    """A traces.npz cut short was exit 4 (BadZipFile); garbage read as 'pickled data'."""
    out = tmp_path / "res"
    assert invoke("run", _profile(tmp_path), "-o", out, "-q", "--no-report").exit_code == 0
    data = (out / "traces.npz").read_bytes()
    (out / "traces.npz").write_bytes(data[:1000] if damage == "cut" else b"not a zip file")
    r = CliRunner().invoke(cli, ["report", str(out)])
    assert r.exit_code == 2 and "traces.npz cannot be read" in r.stderr and "not whole" in r.stderr, r.output


@pytest.mark.parametrize("values", [np.array([1.0, 1.0 + 2e-16, 1.0]), np.full(5, 3.0), np.zeros(4),
                                    np.array([1e-300, 2e-300])])
def test_a_metric_that_moves_only_in_its_last_bits_gets_its_histogram(values):
    # a metric the dispersion leaves unchanged but for rounding (a spin phase drawn where the
    # metric does not depend on it) made numpy refuse the bins: "Too many bins for data range"
    from oscbudget.report.figures import histograms

    svg = histograms([(values, "gyro.drift_peak", "deg/h", None, 95.0)])
    assert svg.lstrip().startswith("<") and "<svg" in svg
