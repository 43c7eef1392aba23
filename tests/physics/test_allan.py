"""Allan deviation (oscbudget.analyses.allan, datasheet.allan_deviation): the estimator and the
Gauss-Markov closed form against IEEE Std 952's integral of the PSD, the intervals' coverage,
and the recovery of given ARW and bias-instability inputs from simulated gyros."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from oscbudget.analyses import allan
from oscbudget.config.profile import load_profile
from oscbudget.sampling import draw
from oscbudget.studies.datasheet import allan_deviation

DEG_H = 180 / math.pi * 3600


def psd_avar(tau: float, psd) -> float:
    """IEEE Std 952 (C.2): sigma^2(tau) = 4 int_0^inf S(f) sin^4(pi f tau) / (pi f tau)^2 df,
    S the two-sided PSD of the rate: the oracle, apart from the code's time-domain forms."""
    g = lambda f: psd(f) * math.sin(math.pi * f * tau) ** 4 / (math.pi * f * tau) ** 2  # noqa: E731
    edges = [0.0] + [k / tau for k in range(1, 400)]
    return 4 * sum(quad(g, a, b, limit=200)[0] for a, b in zip(edges[:-1], edges[1:], strict=True))


def test_the_markov_closed_form_is_the_psd_integral():
    sig, T = 2e-7, 150.0
    for tau in (1.0, 30.0, 150.0, 284.0, 2000.0):
        want = psd_avar(tau, lambda f: 2 * sig**2 * T / (1 + (2 * math.pi * f * T) ** 2))
        assert allan.markov_avar(np.array([tau]), sig, T)[0] == pytest.approx(want, rel=2e-3)
    u = np.linspace(0.5, 5, 200001)
    v = np.sqrt(allan.markov_avar(u, 1.0, 1.0))
    assert v.max() == pytest.approx(allan.MARKOV_TOP, rel=1e-5)
    assert u[v.argmax()] == pytest.approx(allan.MARKOV_TOP_AT, rel=1e-4)


def test_the_estimator_on_white_rate_noise_and_the_intervals_cover():
    # white rate noise of two-sided density N^2: sigma^2 = N^2 / tau; 400 records of 4,097
    # points. Each record's 90 % interval (Greenhall's edf) holds the truth in 90 % of records:
    # over 400 x 10 taus the fraction lies within 0.9 +- 3 binomial sigmas of one tau's 400
    N, tau0, n, P = 1e-6, 0.5, 400, 4097
    rng = np.random.default_rng(7)
    x = np.concatenate([np.zeros((n, 1)), np.cumsum(rng.standard_normal((n, P - 1)) * N * math.sqrt(tau0), axis=1)],
                       axis=1)
    ms = allan.octave_factors(P)
    tau = ms * tau0
    avar = allan.overlapping_avar(x, tau0, ms)
    truth = N**2 / tau
    assert np.allclose(avar.mean(axis=0), truth, rtol=0.1)
    dof = allan.edf(allan.noise_alpha(tau, np.sqrt(avar.mean(axis=0))), ms, P)
    assert np.all(allan.noise_alpha(tau, np.sqrt(truth)) == 0)
    lo, hi = allan.interval(np.sqrt(avar), dof, 0.9)
    inside = (lo <= np.sqrt(truth)) & (np.sqrt(truth) <= hi)
    band = 3 * math.sqrt(0.09 / n)
    assert abs(inside.mean() - 0.9) < band, inside.mean(axis=0)
    assert np.all(np.abs(inside.mean(axis=0) - 0.9) < 2 * band), inside.mean(axis=0)


RECOVER = """\
name: Allan recovery
gyro:
  preset: OG1
  mode: rate
  x_c: 0 um
  errors:
    arw: 0.01 deg/sqrt(h)
    bias_instability: {sigma: 0.02 deg/h, correlation_time: 60 s}
motion:
  duration: 4 h
  segments:
    - {until: 4 h, a_z: 1 g}
run: {samples: 64, seed: 2, output_step: 1 s}
"""


@pytest.mark.slow
def test_arw_and_bias_instability_are_recovered_from_simulated_gyros(tmp_path):
    # 64 gyros, 4 h at 1 s: their mean Allan variance at every tau lies in its 99 % interval
    # (64 x edf degrees of freedom) about the PSD integral of the inputs; the ARW read from the
    # curve is the input within that interval at tau = 1 s (the white noise's own), and the
    # Gauss-Markov part near its top (1.89 T) is 0.617 sigma
    f = tmp_path / "recover.yaml"
    f.write_text(RECOVER)
    prof = load_profile(f)
    a = allan_deviation(prof, draw(prof, 0, 64))
    tau = np.array(a["tau"])
    N, sig, T = 0.01 / 60 * math.pi / 180, 0.02 / 3600 * math.pi / 180, 60.0
    want = np.array([psd_avar(t, lambda f: N**2 + 2 * sig**2 * T / (1 + (2 * math.pi * f * T) ** 2)) for t in tau])
    st = a["static"]
    mean = np.array(st["mean"]["y"]) / DEG_H
    dof = 64 * np.array(st["edf"])
    lo, hi = allan.interval(mean, dof, 0.99)
    ok = (lo <= np.sqrt(want)) & (np.sqrt(want) <= hi)
    assert ok.all(), (tau[~ok], mean[~ok], np.sqrt(want[~ok]))
    arw = st["terms"]["arw"]
    rel = math.sqrt(2 / dof[0]) * 3  # the readout leans on the shortest taus: 3 sigma of tau = 1 s
    assert arw["readout"]["y"] == pytest.approx(0.01, rel=max(rel, 0.02))
    assert arw["readout_p05"]["y"] < 0.01 < arw["readout_p95"]["y"]
    j = int(np.argmin(np.abs(tau - 128.0)))  # the octave nearest the bump's top, 1.89 T = 114 s
    markov = math.sqrt(mean[j] ** 2 - N**2 / tau[j])
    assert markov == pytest.approx(math.sqrt(allan.markov_avar(tau[j:j + 1], sig, T)[0]), rel=0.05)
    assert markov == pytest.approx(allan.MARKOV_TOP * sig, rel=0.05)  # 128 s is near the top
    # the gyro has no unbalance and a steady 1 g: the mission's reading is the static one
    assert a["mission"]["mean"]["y"] == pytest.approx(st["mean"]["y"], rel=1e-9)
    band = st["band"]["y"]
    assert np.all(np.array(band["p05"]) < np.array(band["p50"])) and np.all(np.array(band["p50"]) < np.array(band["p95"]))


def test_the_navigator_example_carries_its_error_terms_and_allan_deviation_into_both_reports(tmp_path):
    import json
    from pathlib import Path

    import pypdf
    from click.testing import CliRunner

    from oscbudget.cli import cli

    prof = Path(__file__).resolve().parents[2] / "profiles" / "og3-navigator.yaml"
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(tmp_path / "r"), "--samples", "12", "-q"])
    assert r.exit_code == 0, r.output
    sheet = json.loads((tmp_path / "r" / "summary.json").read_text())["datasheet"]
    assert sheet["error_terms"]["arw"]["p50"] == pytest.approx(0.002, rel=1e-9)  # deg/sqrt(h), as given
    assert sheet["allan"]["axes"] == ["x", "y"] and len(sheet["allan"]["tau"]) == 10  # 2 s .. 1024 s
    html = (tmp_path / "r" / "report.html").read_text()
    assert "Allan deviation of the reading" in html and "angle random walk N" in html and "<svg" in html
    pdf = "\n".join(p.extract_text() for p in pypdf.PdfReader(str(tmp_path / "r" / "report.pdf")).pages)
    assert "Allan deviation of the reading" in pdf and "Error terms given" in pdf


def test_one_sample_gives_an_allan_deviation_without_a_spread(tmp_path):
    from pathlib import Path

    from click.testing import CliRunner

    from oscbudget.cli import cli

    prof = Path(__file__).resolve().parents[2] / "profiles" / "og3-navigator.yaml"
    r = CliRunner().invoke(cli, ["datasheet", str(prof), "--samples", "1", "--json", str(tmp_path / "d.json")])
    assert r.exit_code == 0, r.output
    import json
    a = json.loads((tmp_path / "d.json").read_text())["allan"]
    band = a["static"]["band"]["y"]
    assert band["p05"] == band["p50"] == band["p95"]
    assert all(lo < m < hi for lo, m, hi in zip(a["static"]["mean_low"]["y"], a["static"]["mean"]["y"],
                                                 a["static"]["mean_high"]["y"], strict=True))
