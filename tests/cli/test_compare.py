"""`oscbudget compare` and oscbudget.compare: paired where the runs share their random numbers
(and then much narrower), the two-sample intervals otherwise, a run against itself exactly 0,
bad folders refused in one line, the output written whole or not at all."""

from __future__ import annotations

import io
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pypdf
import pytest
import scipy.stats as sps
from click.testing import CliRunner

import oscbudget
from oscbudget.analyses import compare as stats
from oscbudget.cli import cli
from oscbudget.report import template_dir
from oscbudget.results.files import FolderLock
from oscbudget.sampling import streams

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "profiles" / "og1-step.yaml"
SAMPLES = 100  # stats.MIN_SAMPLES: the P95 difference's interval is given from 100 samples
ANGLE = "gyro.angle_error_peak"  # og1-step's headline gyro metric (displacement mode)
#: og1-step and its variants: the text replaced in the profile
VARIANTS = {
    "wide": ("x_c: {dist: normal, mean: 3 um, sd: 1 um}", "x_c: {dist: normal, mean: 3 um, sd: 2 um}"),
    # the last dispersed input made constant: the others keep their positions
    "no_bias": ("accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}", "accelerometer_bias: 0 m/s^2"),
    # the first made constant: every other input moves up by one
    "no_damping": ("damping_ratio: {dist: uniform, low: 0.8e-4, high: 1.2e-4}", "damping_ratio: 1.0e-4"),
}


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def column(folder: Path, name: str) -> np.ndarray:
    return pd.read_parquet(folder / "samples.parquet", columns=[name])[name].to_numpy()


def pdf_text(path: Path) -> str:
    return "\n".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(path.read_bytes())).pages)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """og1-step at seed 1 and 2, and its variants at seed 1, SAMPLES samples each."""
    root = tmp_path_factory.mktemp("compare")
    text = PROFILE.read_text()
    out = {}
    for name, (old, new) in VARIANTS.items():
        assert old in text, old
        (root / f"{name}.yaml").write_text(text.replace(old, new))
    jobs = {"a": (PROFILE, 1), "seed2": (PROFILE, 2), **{n: (root / f"{n}.yaml", 1) for n in VARIANTS}}
    for name, (profile, seed) in jobs.items():
        r = invoke("run", profile, "-o", root / name, "--samples", SAMPLES, "--seed", seed, "--no-report", "-q")
        assert r.exit_code == 0, r.output
        out[name] = root / name
    return out


def width(ci):
    return ci[1] - ci[0]


def test_a_doubled_x_c_spread_raises_the_angle_errors_p95_paired_and_narrower(runs):
    c = oscbudget.compare(runs["a"], runs["wide"])
    assert c.paired, c.why
    a, b = column(runs["a"], ANGLE), column(runs["wide"], ANGLE)
    d = c.metrics[ANGLE]["difference"]
    # the values are those of the two folders' samples
    assert d["p95"]["value"] == pytest.approx(np.percentile(b, 95) - np.percentile(a, 95), rel=1e-12)
    assert c.metrics[ANGLE]["b"]["p95"]["value"] == pytest.approx(
        json.loads((runs["wide"] / "summary.json").read_text())["metrics"][ANGLE]["p95"], rel=1e-12)
    assert d["p95"]["value"] > 0 and d["p95"]["ci"][0] > 0  # it rose, and the interval says so
    # the two-sample interval on the same data, asked for explicitly, is much wider
    apart = stats.difference(a, b, paired=False)
    assert apart["p95"]["value"] == d["p95"]["value"]
    assert width(d["p95"]["ci"]) < 0.7 * width(apart["p95"]["ci"]), (d["p95"], apart["p95"])
    assert oscbudget.compare(runs["a"], runs["wide"], pair=False).metrics[ANGLE]["difference"] == apart
    # the mean's intervals against scipy's: the paired t-test's and Welch's
    paired_ci = sps.ttest_rel(b, a).confidence_interval(0.95)
    welch_ci = sps.ttest_ind(b, a, equal_var=False).confidence_interval(0.95)
    assert d["mean"]["ci"] == pytest.approx([paired_ci.low, paired_ci.high], rel=1e-9)
    assert apart["mean"]["ci"] == pytest.approx([welch_ci.low, welch_ci.high], rel=1e-9)
    # each run's own P95 interval is the distribution-free one summary.json holds
    assert c.metrics[ANGLE]["a"]["p95"]["ci"] == json.loads((runs["a"] / "summary.json").read_text())[
        "metrics"][ANGLE]["p95_ci"]


@pytest.mark.parametrize("paired", [True, False])
def test_the_percentiles_interval_is_scipys_bca_bootstrap(runs, paired):
    # the BCa interval against scipy.stats.bootstrap's, from other resamples (and scipy's own
    # jackknife): within a tenth of the interval's width, their resampling scatter
    a, b = column(runs["a"], ANGLE), column(runs["wide"], ANGLE)

    def p95_difference(x, y, axis=-1):
        return np.percentile(y, 95, axis=axis) - np.percentile(x, 95, axis=axis)

    ref = sps.bootstrap((a, b), p95_difference, paired=paired, vectorized=True, n_resamples=8000, method="BCa",
                        random_state=np.random.default_rng(7)).confidence_interval
    got = stats.difference(a, b, paired=paired)["p95"]["ci"]
    assert got == pytest.approx([ref.low, ref.high], abs=0.1 * (ref.high - ref.low))


def test_a_run_against_itself_is_exactly_zero(runs, tmp_path):
    r = invoke("compare", runs["a"], runs["a"], "-o", tmp_path / "same")
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "same" / "comparison.json").read_text())
    assert got["paired"] is True and set(got["metrics"]) >= {ANGLE, "ins.position_error_final"}
    for name, m in got["metrics"].items():
        for s in ("mean", "p50", "p95"):
            assert m["difference"][s] == {"value": 0.0, "ci": [0.0, 0.0]}, (name, s)
            assert m["a"][s] == m["b"][s]


def test_other_seeds_are_unpaired_with_welchs_interval(runs):
    c = oscbudget.compare(runs["a"], runs["seed2"])
    assert not c.paired and "seeds differ" in c.why
    a, b = column(runs["a"], ANGLE), column(runs["seed2"], ANGLE)
    welch = sps.ttest_ind(b, a, equal_var=False).confidence_interval(0.95)
    assert c.metrics[ANGLE]["difference"]["mean"]["ci"] == pytest.approx([welch.low, welch.high], rel=1e-9)
    assert c.as_dict()["intervals"]["difference"] == stats.UNPAIRED_INTERVALS


def test_an_input_made_constant_pairs_only_where_the_others_keep_their_positions(runs):
    # the last input constant: the shared inputs took the same uniforms, so the same values
    c = oscbudget.compare(runs["a"], runs["no_bias"])
    assert c.paired, c.why
    for key in ("input.gyro.x_c", "input.gyro.z_c", "input.ins.initial_tilt"):
        assert np.array_equal(column(runs["a"], key), column(runs["no_bias"], key)), key
    # the first constant: every other input took another uniform, and the runs do not pair
    c = oscbudget.compare(runs["a"], runs["no_damping"])
    assert not c.paired and "gyro.x_c is dispersed input 2 of A and 1 of B" in c.why, c.why
    assert not np.array_equal(column(runs["a"], "input.gyro.x_c"), column(runs["no_damping"], "input.gyro.x_c"))


def test_the_first_uniforms_of_a_stream_do_not_depend_on_how_many_are_drawn():
    # what rule 4 rests on: input j of sample i takes the j-th double of stream (i,)
    index = np.arange(100, 160, dtype=np.uint64)
    assert np.array_equal(streams.inputs(3, index, 7)[:, :4], streams.inputs(3, index, 4))


def draws(**over):
    base = dict(name="A", seed=1, samples=100, design="random", inputs=("gyro.x_c", "gyro.z_c"), sha256="s",
                random_sources=())
    return stats.Draws(**{**base, **over})


@pytest.mark.parametrize(("b", "paired", "words"), [
    (draws(name="B"), True, "same numbers"),
    (draws(name="B", samples=101), False, "sample counts differ"),
    (draws(name="B", design="sobol"), False, "drawn differently"),
    (draws(name="B", design="saltelli"), True, "same numbers"),  # the Saltelli design's samples are random's
    (draws(name="B", inputs=("gyro.x_c", "gyro.z_c", "ins.initial_tilt"), sha256="t"), True, "shared"),
    (draws(name="B", inputs=("ins.initial_tilt", "gyro.x_c", "gyro.z_c"), sha256="t"), False, "input 1 of A and 2"),
    (draws(name="B", inputs=("ins.initial_tilt",), sha256="t"), False, "share no dispersed input"),
    (draws(name="B", random_sources=("accelerometer_noise",), sha256="t"), False, "random sources differ"),
    (draws(name="B", random_sources=None, unknown="no profile", sha256="t"), False, "not known (no profile)"),
    (draws(name="B", random_sources=None, unknown="no profile"), True, "one profile"),  # the same sha256
])
def test_the_pairing_rules(b, paired, words):
    got, why = stats.pairing(draws(), b)
    assert got is paired and words in why, why


def test_sobol_pairs_only_with_the_same_inputs():
    a = draws(design="sobol")
    assert stats.pairing(a, draws(name="B", design="sobol"))[0]
    assert not stats.pairing(a, draws(name="B", design="sobol", inputs=("gyro.x_c", "gyro.z_c", "ins.x"),
                                      sha256="t"))[0]


def test_the_report_holds_both_runs_and_every_metric(runs, tmp_path):
    out = tmp_path / "cmp"
    r = invoke("compare", runs["a"], runs["wide"], "-o", out)
    assert r.exit_code == 0, r.output
    assert ANGLE in r.output and "paired:" in r.output
    assert sorted(p.name for p in out.iterdir()) == [".oscbudget.json", "comparison.json", "report.html", "report.pdf"]
    got = json.loads((out / "comparison.json").read_text())
    assert {"paired", "why", "a", "b", "metrics"} <= set(got)
    assert got["a"]["folder"] == "a" and got["b"]["folder"] == "wide" and got["b"]["seed"] == 1
    assert got["a"]["samples"] == SAMPLES
    raw = (out / "report.html").read_text()
    assert raw.count("<svg") == 3  # the histograms, the running P95s, the pairs
    html = re.sub(r"<[^>]+>", "", re.sub(r"<svg.*?</svg>", " ", raw, flags=re.S))  # the visible text
    pdf = pdf_text(out / "report.pdf").replace("\n", "")
    for body in (html, pdf):
        assert "Paired." in body and "The budget of A: OG1" in body and "The budget of B: OG1" in body
        for name in got["metrics"]:
            assert name in body, name


def test_the_default_folder_is_beside_the_runs_results(runs, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("compare", runs["a"], runs["seed2"], "-q")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "results" / "a-vs-seed2" / "comparison.json").read_text())["paired"] is False


def one_line_error(r, *words):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and r.stderr.count("\n") == 1, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def test_a_folder_without_results_is_refused(runs, tmp_path):
    (tmp_path / "empty").mkdir()
    one_line_error(invoke("compare", runs["a"], tmp_path / "empty", "-o", tmp_path / "o"), "holds no oscbudget results")
    one_line_error(invoke("compare", tmp_path / "nothing" / "here", runs["a"], "-o", tmp_path / "o"),
                   "holds no oscbudget results")
    assert not (tmp_path / "nothing").exists() and not (tmp_path / "o").exists()


@pytest.mark.parametrize("broken", ["summary", "samples"])
def test_a_folder_not_whole_is_refused(runs, tmp_path, broken):
    d = tmp_path / "cut"
    shutil.copytree(runs["a"], d)
    name = "summary.json" if broken == "summary" else "samples.parquet"
    data = (d / name).read_bytes()
    (d / name).write_bytes(data[: len(data) // 2])
    one_line_error(invoke("compare", runs["a"], d, "-o", tmp_path / "o"), name, "not whole")


def test_a_locked_folder_is_read_so_two_compares_or_a_compare_and_a_gate_share_it(runs, tmp_path):
    # another process's lock (a compare, a gate, a run that will swap its results in whole) does not refuse it
    with FolderLock(runs["seed2"]):
        r = invoke("compare", runs["a"], runs["seed2"], "-o", tmp_path / "o", "-q")
        assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "o" / "comparison.json").read_text())["b"]["folder"] == "seed2"


def test_a_folder_swapped_while_it_is_read_is_refused(runs, tmp_path, monkeypatch):
    from oscbudget.results.folder import ResultsFolder

    d = tmp_path / "d"
    shutil.copytree(runs["a"], d)
    shutil.copytree(runs["a"], tmp_path / "next")
    summary = ResultsFolder.summary

    def swapping(self):  # a run's swap (folder.ResultsFolder.staged) between reading summary.json and the samples
        out = summary(self)
        if Path(self.path) == d and (tmp_path / "next").exists():
            d.rename(tmp_path / "old")
            (tmp_path / "next").rename(d)
        return out

    monkeypatch.setattr(ResultsFolder, "summary", swapping)
    one_line_error(invoke("compare", runs["a"], d, "-o", tmp_path / "o"), "replaced while it was read")
    assert not (tmp_path / "o").exists()


def test_folders_with_no_metric_in_common_are_refused(runs, tmp_path):
    a, b = tmp_path / "x", tmp_path / "y"
    for d in (a, b):
        shutil.copytree(runs["a"], d)
    s = json.loads((a / "summary.json").read_text())
    s["metrics"].pop("gyro.decay_time")
    (a / "summary.json").write_text(json.dumps(s))
    s = json.loads((b / "summary.json").read_text())
    s["metrics"], s["budget"] = {"gyro.decay_time": s["metrics"]["gyro.decay_time"]}, None
    (b / "summary.json").write_text(json.dumps(s))
    one_line_error(invoke("compare", a, b, "-o", tmp_path / "o"), "no headline metric in common")


def test_the_output_never_replaces_a_run_or_a_strangers_folder(runs, tmp_path):
    before = sorted(p.name for p in runs["seed2"].iterdir())
    one_line_error(invoke("compare", runs["a"], runs["wide"], "-o", runs["seed2"]), "is a run's results folder")
    one_line_error(invoke("compare", runs["a"], runs["wide"], "-o", runs["seed2"] / "cmp"), "inside the results folder")
    assert sorted(p.name for p in runs["seed2"].iterdir()) == before
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    one_line_error(invoke("compare", runs["a"], runs["wide"], "-o", mine), "holds no earlier comparison")
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_the_output_may_not_be_inside_an_earlier_comparison(runs, tmp_path):
    out = tmp_path / "cmp"
    assert invoke("compare", runs["a"], runs["a"], "-o", out, "-q").exit_code == 0
    one_line_error(invoke("compare", runs["a"], runs["wide"], "-o", out / "inner"), "inside the earlier comparison")
    assert not (out / "inner").exists()
    assert invoke("compare", runs["a"], runs["wide"], "-o", out, "-q").exit_code == 0  # it can still be replaced


def test_the_percentiles_differences_have_no_interval_below_their_minimums():
    rng = np.random.default_rng(3)
    for n, given in ((19, set()), (20, {"p50"}), (99, {"p50"}), (100, {"p50", "p95"})):
        a = rng.exponential(1.0, n)
        for paired in (True, False):
            d = stats.difference(a, 1.1 * a, paired)
            assert d["mean"]["ci"][0] is not None
            for s in ("p50", "p95"):
                lo, hi = d[s]["ci"]
                assert (lo is not None and hi is not None and lo < hi) if s in given else lo is hi is None, (n, s)
        sentences = stats.too_few(n)
        assert len(sentences) == 2 - len(given) and all("no interval below" in t for t in sentences)
    assert len(stats.too_few(1)) == 3


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """og1-step at 1 and 10 samples, and its two_axis variant at 10: seed 1 all."""
    root = tmp_path_factory.mktemp("small")
    two = root / "two.yaml"
    text = PROFILE.read_text()
    assert "  model: single_axis" in text
    two.write_text(text.replace("  model: single_axis", "  model: two_axis"))
    out = {}
    for name, profile, n in (("one", PROFILE, 1), ("ten", PROFILE, 10), ("two", two, 10)):
        r = invoke("run", profile, "-o", root / name, "--samples", n, "--no-report", "-q")
        assert r.exit_code == 0, r.output
        out[name] = root / name
    return out


def test_a_small_self_compare_gives_null_intervals_and_says_why(small, tmp_path):
    for name, mean_ci in (("one", [None, None]), ("ten", [0.0, 0.0])):
        r = invoke("compare", small[name], small[name], "-o", tmp_path / name)
        assert r.exit_code == 0, r.output
        got = json.loads((tmp_path / name / "comparison.json").read_text())
        for m in got["metrics"].values():
            assert m["difference"]["mean"] == {"value": 0.0, "ci": mean_ci}
            assert m["difference"]["p50"]["ci"] == m["difference"]["p95"]["ci"] == [None, None]
        assert len(got["no_interval"]) == (3 if name == "one" else 2)
        assert r.output.count("note: ") == len(got["no_interval"])
        assert "below 100 samples" in (tmp_path / name / "report.html").read_text()


def test_runs_of_other_ins_models_are_said_to_measure_radial_errors_otherwise(small, tmp_path):
    r = invoke("compare", small["ten"], small["two"], "-o", tmp_path / "o")
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "o" / "comparison.json").read_text())
    assert (got["a"]["ins_model"], got["b"]["ins_model"]) == ("single_axis", "two_axis")
    assert "single_axis" in got["axes_note"] and "two_axis" in got["axes_note"]
    assert "note: The runs' INS models differ" in r.output
    assert "Not like for like" in (tmp_path / "o" / "report.html").read_text()
    r = invoke("compare", small["ten"], small["ten"], "-o", tmp_path / "s", "-q")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "s" / "comparison.json").read_text())["axes_note"] == ""


def test_the_output_is_written_whole_or_not_at_all(runs, tmp_path):
    out = tmp_path / "cmp"
    assert invoke("compare", runs["a"], runs["a"], "-o", out, "-q").exit_code == 0
    first = (out / "comparison.json").read_text()
    broken = tmp_path / "templates"
    shutil.copytree(template_dir(), broken)
    (broken / "compare.typ.j2").write_text("#table(columns: 2, [unclosed")
    r = invoke("compare", runs["a"], runs["wide"], "-o", out, "--templates", broken)
    one_line_error(r, "typst")
    assert (out / "comparison.json").read_text() == first  # the earlier comparison, whole
    assert not [p for p in tmp_path.iterdir() if "staging" in p.name]
    one_line_error(invoke("compare", runs["a"], runs["wide"], "-o", tmp_path / "new", "--templates", broken), "typst")
    assert not (tmp_path / "new").exists()
    # an earlier comparison is replaced whole
    assert invoke("compare", runs["a"], runs["wide"], "-o", out, "-q").exit_code == 0
    assert json.loads((out / "comparison.json").read_text())["b"]["folder"] == "wide"
