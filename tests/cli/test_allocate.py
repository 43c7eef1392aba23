"""`oscbudget allocate`, the budget inverted: the allowed spreads against closed forms (a
metric linear in two normal inputs; a decay time over a uniform damping ratio), a profile
whose limits hold returned unchanged, an unmeetable limit naming its floor (exit 3), bad keys
refused (exit 2), and og1-step's dominant contributor tightened to a limit at 60 % of its P95,
checked by a fresh run of allocated.yaml with another seed."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.stats as sps
from click.testing import CliRunner
from scipy import optimize

from oscbudget import api
from oscbudget.cli import cli
from oscbudget.config.schema import Dist
from oscbudget.studies import allocate as study

ROOT = Path(__file__).resolve().parents[2]
OG1 = ROOT / "profiles" / "og1-step.yaml"
G, R = 9.80665, 6371e3  # the profile's gravity and earth radius (the defaults) [m/s^2, m]
T = 600.0  # the mission [s]
SD_TILT, SD_BIAS = 20e-6, 50e-6 * G  # today's spreads [rad, m/s^2]

#: a Schuler loop fed by two normal inputs only: the final position error is
#: |(1 - cos w T) R (tilt + bias / g)|, w = sqrt(g / R) (docs/equations.md, the single-axis loop)
CLOSED = """\
# a Schuler loop fed by two normal inputs only
name: closed form
gyro:
  preset: OG1
  mode: displacement
  x_c: 0 um
  z_c: 0 um
motion:
  duration: 600 s
  start: steady
  segments:
    - {until: 600 s, a_z: 1 g}
ins:
  model: single_axis
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}   # the platform's tilt at t = 0
  accelerometer_bias: {dist: normal, mean: BIAS_MEAN, sd: 50 ug}
run: {samples: 1000, seed: 1, model: analytic, output_step: 1 s}
"""


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def closed(tmp_path: Path, bias_mean: str = "0 m/s^2", limit: str = "80 m") -> tuple[Path, Path]:
    """The closed-form profile and a limits file on its final position error's P95."""
    prof = tmp_path / "closed.yaml"
    prof.write_text(CLOSED.replace("BIAS_MEAN", bias_mean))
    lim = tmp_path / "limits.yaml"
    lim.write_text(f"limits:\n  - {{metric: ins.position_error_final, percentile: 95, max: {limit}, "
                   "confidence: 0.9}\n")
    return prof, lim


def level_passing(n: int, p: float, confidence: float) -> float:
    """The stated rule, from the binomial alone: the level F at which the upper
    distribution-free bound of the p-quantile (the order statistic of the least rank u with
    P(Binomial(n, p) <= u - 1) >= confidence) falls below the limit 9 times in 10."""
    u = next(k for k in range(int(n * p), n + 1) if sps.binom.cdf(k - 1, n, p) >= confidence)
    return optimize.brentq(lambda f: sps.binom.sf(u - 1, n, f) - 0.9, p, 1.0, xtol=1e-12)


# ---- the pure search ----------------------------------------------------------------------------

def test_search_meets_the_normal_percentile_closed_form():
    """y = a1 x1 + a2 x2, x_i normal: the quantile at level q is z_q sigma_y(t), sigma_y(t)^2 =
    sum (a_i s_i exp(t / w_i))^2; the search's t, on 200,000 samples reweighted, within 1 %
    in the spreads of the t that closed form gives (the quantile's sampling error at
    q = 0.95 with 200,000 samples, reweighted, is about 0.3 %)."""
    rng = np.random.default_rng(5)
    n = 200_000
    s1, s2, a1, a2, w1, w2 = 2.0, 0.5, 1.0, 3.0, 1.0, 2.0
    x1, x2 = rng.normal(0, s1, n), rng.normal(0, s2, n)
    y = a1 * x1 + a2 * x2
    tols = [study.Tolerance("a", "a", (Dist("normal", {"mean": 0.0, "sd": s1}, "a", 1),), w1),
            study.Tolerance("b", "b", (Dist("normal", {"mean": 0.0, "sd": s2}, "b", 2),), w2)]
    limit, q = 2.0, 0.95
    draw = study.Draw({"a": x1, "b": x2}, {"y": y}, {"a": 1.0, "b": 1.0})
    found = study.search(draw, tols, [study.Target("y", q, None, limit, None)], 0.0, math.log(1e-3) * w2)
    z = sps.norm.ppf(q)
    exact = optimize.brentq(lambda t: z * math.hypot(a1 * s1 * math.exp(t / w1), a2 * s2 * math.exp(t / w2)) - limit,
                            -10, 0)
    assert found.why == "met"
    assert math.exp(found.t) == pytest.approx(math.exp(exact), rel=0.01)


def test_uniform_reweighting_is_the_narrower_uniform():
    """Samples of U(-1, 1) reweighted to half-width 0.4: the weighted 0.9-quantile of |x| is
    0.36 (0.9 of the new half-width), within 1 % on 100,000 samples; ESS 0.4 n."""
    x = np.random.default_rng(2).uniform(-1, 1, 100_000)
    d = Dist("uniform", {"low": -1.0, "high": 1.0}, "u", 1)
    w = np.exp(study.log_weight(x, d, 0.4))
    assert study.weighted_quantile(np.abs(x), w, 0.9) == pytest.approx(0.36, rel=0.01)
    assert study.effective_samples(w) == pytest.approx(0.4 * x.size, rel=0.02)


def test_the_pass_level_follows_the_binomial():
    """pass_level against the rule computed here from the binomial alone."""
    assert study.pass_level(1000, 95, 0.99375) == pytest.approx(level_passing(1000, 0.95, 0.99375), abs=1e-6)
    assert study.pass_level(2000, 95, 0.9) == pytest.approx(level_passing(2000, 0.95, 0.9), abs=1e-6)


# ---- end to end ---------------------------------------------------------------------------------

def test_allowed_spreads_follow_the_normal_percentile(tmp_path):
    """The closed-form profile, bias twice as dear (cost 2): the final error is
    |c (tilt + bias / g)|, c = (1 - cos w T) R, so its quantile at level F is
    c sqrt(s_t^2 + (s_b / g)^2) z_((1 + F) / 2); with s_t = 20 urad e^t, s_b = 50 ug e^(t / 2),
    F the level at which the verification's first look (4000 samples, confidence
    1 - 0.1 / 16) passes 9 times in 10, the allowed spreads within 3 % (seeds 1 to 5 came
    within 0.6 %, the 3-digit rounding's step included) and below those at which P95 is the
    limit."""
    prof, lim = closed(tmp_path)
    out = tmp_path / "out"
    r = invoke("allocate", prof, "--limits", lim, "--cost", "ins.accelerometer_bias=2", "--samples", 4000, "-o", out,
               "-q")
    assert r.exit_code == 0, r.output
    got = json.loads((out / "allocation.json").read_text())
    c = (1 - math.cos(math.sqrt(G / R) * T)) * R

    def allowed_at(level: float) -> float:
        z = sps.norm.ppf((1 + level) / 2)
        return optimize.brentq(lambda t: c * z * math.hypot(SD_TILT * math.exp(t), SD_BIAS / G * math.exp(t / 2))
                               - 80.0, -10, 0)

    t = allowed_at(level_passing(4000, 0.95, 1 - 0.1 / 16))
    tilt, bias = got["inputs"]["ins.initial_tilt"], got["inputs"]["ins.accelerometer_bias"]
    assert tilt["allowed"] == pytest.approx(SD_TILT * math.exp(t), rel=0.03)
    assert bias["allowed"] == pytest.approx(SD_BIAS * math.exp(t / 2), rel=0.03)
    assert tilt["allowed"] < SD_TILT * math.exp(allowed_at(0.95))
    assert got["status"] == "allocated" and got["verification"]["verdict"] == "pass"
    assert got["verification"]["seed"] == 2
    text = (out / "allocated.yaml").read_text()
    assert "# the platform's tilt at t = 0" in text and "# a Schuler loop fed by two normal inputs only" in text
    assert f"sd: {tilt['allowed'] * 1e6:.3g} urad" in text
    assert invoke("validate", out / "allocated.yaml").exit_code == 0
    assert (out / "report.html").is_file() and (out / "report.pdf").is_file()


def test_a_profile_meeting_its_limits_comes_back_unchanged(tmp_path):
    """P95 of the final error is about 180 m today: a 500 m limit holds, nothing changes
    (allocated.yaml is the profile's text under a header of comment lines)."""
    prof, lim = closed(tmp_path, limit="500 m")
    out = tmp_path / "out"
    r = invoke("allocate", prof, "--limits", lim, "-o", out)
    assert r.exit_code == 0, r.output
    text = (out / "allocated.yaml").read_text()
    header, _, body = text.partition("#\n")
    assert body == prof.read_text()
    assert all(line.startswith("#") for line in header.splitlines())
    got = json.loads((out / "allocation.json").read_text())
    assert got["status"] == "unchanged"
    assert all(e["allowed"] == e["now"] for e in got["inputs"].values())


def test_an_unmeetable_limit_names_the_input_not_named(tmp_path):
    """Only the tilt named: with it at 0 the bias alone gives P95 = 1.96 c s_b / g = 165 m,
    past an 80 m limit: exit 3, the bias named as the floor."""
    prof, lim = closed(tmp_path)
    out = tmp_path / "out"
    r = invoke("allocate", prof, "--limits", lim, "--vary", "ins.initial_tilt", "-o", out, "-q")
    assert r.exit_code == 3, r.output
    assert "cannot be met by tightening ins.initial_tilt" in r.output
    assert "accelerometer bias (ins.accelerometer_bias, not named) sets it" in r.output
    floor = json.loads((out / "allocation.json").read_text())["floor"]["limits"][0]
    c = (1 - math.cos(math.sqrt(G / R) * T)) * R
    assert floor["estimate"] == pytest.approx(1.96 * c * SD_BIAS / G, rel=0.1)
    assert not (out / "allocated.yaml").exists()


def test_an_unmeetable_limit_names_the_deterministic_part(tmp_path):
    """A bias of 100 ug mean: at nominal the final error is c 1e-4 = 168 m, past 80 m whatever
    the spreads: exit 3, the deterministic part named."""
    prof, lim = closed(tmp_path, bias_mean="100 ug")
    r = invoke("allocate", prof, "--limits", lim, "-o", tmp_path / "out", "-q")
    assert r.exit_code == 3, r.output
    assert "the deterministic part alone gives 168" in r.output


@pytest.mark.parametrize(("args", "said"), [
    (["--vary", "gyro.nothing"], "gyro.nothing: not a dispersed input of"),
    (["--cost", "ins.tilt=2"], "ins.tilt: not a dispersed input of"),
    (["--cost", "ins.initial_tilt=0"], "--cost ins.initial_tilt=0: expected KEY=WEIGHT with a weight above 0"),
    (["--cost", "ins.initial_tilt"], "expected KEY=WEIGHT"),
])
def test_bad_keys_exit_2_naming_them(tmp_path, args, said):
    prof, lim = closed(tmp_path)
    r = invoke("allocate", prof, "--limits", lim, *args, "-o", tmp_path / "out")
    assert r.exit_code == 2, r.output
    assert said in r.output
    if "not a dispersed" in said:
        assert "ins.initial_tilt, ins.accelerometer_bias" in r.output  # what is expected


def test_a_kind_that_cannot_be_scaled_is_refused(tmp_path):
    prof, lim = closed(tmp_path)
    prof.write_text(prof.read_text().replace("x_c: 0 um", "x_c: {dist: lognormal, median: 1 um, gsd: 1.2}"))
    r = invoke("allocate", prof, "--limits", lim, "--vary", "gyro.x_c", "-o", tmp_path / "out")
    assert r.exit_code == 2, r.output
    assert "gyro.x_c (line 6): its kind lognormal has no spread to scale (expected normal, uniform or tolerance)" \
        in r.output


def test_a_phase_is_not_a_tolerance(tmp_path):
    # the spin phase written as a uniform over the turn: where the rotor stands at t = 0, not a
    # build tolerance; named, it is refused with its line; by default it keeps its spread
    prof, lim = closed(tmp_path)
    prof.write_text(prof.read_text().replace("  z_c: 0 um\n", "  z_c: 0 um\n  spin_phase: {dist: uniform, low: 0 deg, "
                                                             "high: 360 deg}\n"))
    r = invoke("allocate", prof, "--limits", lim, "--vary", "gyro.spin_phase", "-o", tmp_path / "out")
    assert r.exit_code == 2, r.output
    assert "gyro.spin_phase (line 8): it is a phase" in r.output
    found, skipped = study.tolerances(api.load_profile(prof))
    assert "gyro.spin_phase" not in [t.key for t in found]
    assert any(s.startswith("gyro.spin_phase: it is a phase") for s in skipped)


def test_a_uniform_half_width_against_the_decay_time(tmp_path):
    """og1-step's decay time is ln 20 / (zeta p): with zeta uniform, m -/+ h, its quantile at
    level F is T0 m / (m - (2F - 1) h), T0 the decay time at zeta = m (a run with the damping
    fixed). For P95 <= 1.1 T0 the allowed half-width is within 3 % of
    (m - T0 m / L) / (2F - 1), F as in the rule (4000 samples, of which the half inside the
    allowed interval carry the weight: the quantile's standard error is about 0.8 % of h);
    low and high written about m."""
    text = OG1.read_text()
    fixed = text.replace("damping_ratio: {dist: uniform, low: 0.8e-4, high: 1.2e-4}", "damping_ratio: 1.0e-4")
    t0 = float(np.median(api.run(fixed, samples=16).metrics["gyro.decay_time"]))
    m, limit = 1e-4, 1.1 * t0
    lim = tmp_path / "limits.yaml"
    lim.write_text(f"limits:\n  - {{metric: gyro.decay_time, percentile: 95, max: {limit!r}, confidence: 0.9}}\n")
    out = tmp_path / "out"
    r = invoke("allocate", OG1, "--limits", lim, "--vary", "gyro.damping_ratio", "--samples", 4000, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    got = json.loads((out / "allocation.json").read_text())
    assert list(got["inputs"]) == ["gyro.damping_ratio"]
    level = level_passing(4000, 0.95, 1 - 0.1 / 16)
    assert got["inputs"]["gyro.damping_ratio"]["allowed"] == pytest.approx((m - t0 * m / limit) / (2 * level - 1),
                                                                            rel=0.03)
    allocated = api.load_profile(out / "allocated.yaml")
    zeta = next(d for d in allocated.dispersed() if d.path == "gyro.damping_ratio")
    assert zeta.nominal() == pytest.approx(m, rel=1e-9)


@pytest.mark.slow
def test_og1_step_at_60_per_cent_of_its_p95(tmp_path):
    """og1-step, a limit at 60 % of its P95 of ins.position_error_peak (1000 samples, seed 1):
    the accelerometer bias (87 % of its variance) is tightened, the verification passes, and a
    fresh run of allocated.yaml with seed 7, gated until decided, passes with its P95 at
    least 75 % of the limit."""
    p95 = float(np.percentile(api.run(OG1, samples=1000).metrics["ins.position_error_peak"], 95))
    limit = 0.6 * p95
    lim = tmp_path / "limits.yaml"
    lim.write_text(f"limits:\n  - {{metric: ins.position_error_peak, percentile: 95, max: {limit!r}, "
                   "confidence: 0.9}\n")
    out = tmp_path / "out"
    r = invoke("allocate", OG1, "--limits", lim, "--samples", 1000, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    got = json.loads((out / "allocation.json").read_text())
    bias = got["inputs"]["ins.accelerometer_bias"]
    assert bias["ratio"] < 0.7
    again = api.run(out / "allocated.yaml", samples=1000, seed=7, until_decided=True, limits=str(lim))
    verdict = api.gate(again)
    assert verdict.verdict == "pass"
    assert verdict.limits[0].estimate >= 0.75 * limit
    assert invoke("validate", out / "allocated.yaml").exit_code == 0


# ---- the pieces -----------------------------------------------------------------------------------

def test_rewrite_replaces_the_spreads_alone():
    """A block-style normal with a quoted sd, a flow-style uniform: the sd written in its own
    unit and quotes (rounded toward zero to 3 digits), low and high about the centre, every
    other character as it was."""
    text = ("gyro:\n  x_c:            # along the bar\n    dist: normal\n    mean: 3 um\n    sd: \"1 um\"   # 1 sigma\n"
            "  damping_ratio: {dist: uniform, low: 0.8e-4, high: 1.2e-4}  # Table 1\n")
    x_c = Dist("normal", {"mean": 3e-6, "sd": 0.4567e-6}, "gyro.x_c", 2)
    zeta = Dist("uniform", {"low": 0.9e-4, "high": 1.1e-4}, "gyro.damping_ratio", 6)
    out = study.rewrite(text, {"gyro.x_c": x_c, "gyro.damping_ratio": zeta}, "# head\n")
    assert out == ("# head\ngyro:\n  x_c:            # along the bar\n    dist: normal\n    mean: 3 um\n"
                   "    sd: \"0.456 um\"   # 1 sigma\n"
                   "  damping_ratio: {dist: uniform, low: 9.0e-05, high: 0.00011}  # Table 1\n")


def test_rewrite_keeps_a_unit_of_another_kind_than_the_keys():
    """A vibration's amplitude is declared a specific force, but an angle amplitude is an
    angular vibration: its spread is written in nrad, never as a bare number (which the
    reader would take for m/s^2)."""
    text = "motion:\n  vibration:\n    - {axis: x, type: sine, amplitude: {dist: uniform, low: 0 nrad, high: 4 nrad}}\n"
    amp = Dist("uniform", {"low": 1e-9, "high": 3e-9}, "motion.vibration[0].amplitude", 3)
    out = study.rewrite(text, {amp.path: amp})
    assert "amplitude: {dist: uniform, low: 1 nrad, high: 3 nrad}" in out


def closed_form_allocation(tmp_path: Path, failing: set[str]) -> study.Allocation:
    """The closed-form profile allocated over a runner that computes its metric from the
    profile's own draws (the closed form), each stage in `failing` judged FAIL."""
    import dataclasses
    from types import SimpleNamespace

    import pandas as pd

    from oscbudget import gating
    from oscbudget.montecarlo.run import with_overrides
    from oscbudget.sampling import draw

    prof_path, lim_path = closed(tmp_path)
    profile = api.load_profile(prof_path)
    limits = api._limits(str(lim_path), profile)[0]
    named, _ = study.tolerances(profile, ["ins.initial_tilt", "ins.accelerometer_bias"])
    c = (1 - math.cos(math.sqrt(G / R) * T)) * R

    def runner(prof, stage, seed, gated):
        prof = with_overrides(prof, seed=seed)
        s = draw(prof, 0, prof.run.samples)
        y = np.abs(c * (s.values["ins.initial_tilt"] + s.values["ins.accelerometer_bias"] / G))
        metrics = {"ins.position_error_final": y}
        run = SimpleNamespace(profile=prof, metrics=metrics,
                              samples=pd.DataFrame({f"input.{k}": v for k, v in s.values.items()}))
        verdict = gating.judge_run(prof, metrics, limits, "the test")
        if stage in failing:
            verdict = dataclasses.replace(verdict, limits=[dataclasses.replace(v, verdict="fail")
                                                           for v in verdict.limits])
        return run, verdict

    return study.allocate(profile, limits, named, runner, first_look=[0.9])


def test_a_verification_that_does_not_pass_tightens_and_tries_again(tmp_path):
    """The first verification made to fail: the second runs with seed + 2, at a t at least
    RETRY_STEP tighter, and is recorded in iterations."""
    found = closed_form_allocation(tmp_path, {"verify-1"})
    verified = [i for i in found.iterations if i["stage"] == "verify"]
    assert [(i["seed"], i["verdict"]) for i in verified] == [(2, "fail"), (3, "pass")]
    assert verified[1]["t"] <= verified[0]["t"] - study.RETRY_STEP
    assert found.status == "allocated" and found.exit_code == 0
    tilt = found.inputs()["ins.initial_tilt"]
    assert tilt["ratio"] == pytest.approx(math.exp(verified[1]["t"]), rel=0.01)


def test_resume_takes_the_same_steps(tmp_path):
    """An allocation run again with --resume, over the chunks its runs kept in OUTDIR/runs,
    comes to the same allowed spreads by the same steps."""
    prof, lim = closed(tmp_path)
    out = tmp_path / "out"
    assert invoke("allocate", prof, "--limits", lim, "-o", out, "-q").exit_code == 0
    first = json.loads((out / "allocation.json").read_text())
    r = invoke("allocate", prof, "--limits", lim, "-o", out, "-q", "--resume")
    assert r.exit_code == 0, r.output
    again = json.loads((out / "allocation.json").read_text())
    assert again["inputs"] == first["inputs"] and again["iterations"] == first["iterations"]


def test_no_verification_passing_is_said(tmp_path):
    """Every verification made to fail: MAX_VERIFICATIONS of them, status unverified, exit 1,
    and allocated.yaml's first line says it is not verified."""
    found = closed_form_allocation(tmp_path, {f"verify-{k}" for k in range(1, study.MAX_VERIFICATIONS + 1)})
    assert [i["seed"] for i in found.iterations if i["stage"] == "verify"] == [2, 3, 4, 5]
    assert found.status == "unverified" and found.exit_code == 1
    assert found.text.startswith("# NOT VERIFIED: the last of 4 verifications was FAIL")


def test_a_folder_not_oscbudgets_or_a_symlink_to_one_is_refused_untouched(tmp_path):
    prof, lim = closed(tmp_path)
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("mine")
    (tmp_path / "link").symlink_to(theirs)
    for out in (theirs, tmp_path / "link"):
        r = invoke("allocate", prof, "--limits", lim, "-o", out, "-q")
        assert r.exit_code == 2, r.output
        assert "holds no earlier allocation (nothing in it is touched)" in r.output
    assert sorted(p.name for p in theirs.iterdir()) == ["thesis.tex"]


def test_a_folder_another_process_holds_is_refused(tmp_path):
    # a second allocate (or a run) holding the folder's lock, in another process: exit 2, who holds it
    import subprocess
    import sys

    prof, lim = closed(tmp_path)
    out = tmp_path / "out"
    out.mkdir()  # new and empty: allocate may write there, but not while another process holds it
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom oscbudget.results.files import FolderLock\n"
                               "FolderLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)", str(out)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        r = invoke("allocate", prof, "--limits", lim, "-o", out, "-q")
        assert r.exit_code == 2, r.output
        assert "in use by another oscbudget process" in r.output
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()


def test_a_folder_that_cannot_be_made_is_a_clear_error_and_nothing_is_written(tmp_path):
    # the folder's parent is a file (as a read-only disk, the OS refuses the mkdir; a chmod does
    # not stop root, which CI may be): exit 2 naming the folder, and no allocation anywhere
    prof, lim = closed(tmp_path)
    (tmp_path / "afile").write_text("not a folder")
    r = invoke("allocate", prof, "--limits", lim, "-o", tmp_path / "afile" / "out", "-q")
    assert r.exit_code == 2, r.output
    assert "afile" in r.output and "Traceback" not in r.output
    assert (tmp_path / "afile").read_text() == "not a folder"
