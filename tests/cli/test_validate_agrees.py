"""`validate`, the JSON Schema and `run` accept and refuse the same profiles: a distribution
reaching past a field's bound, a limit on a metric the run does not give, the option that acts
only with another, empty lists, a dimensionless parameter given as a string. And what a
profile may legitimately be: 35,000 segments are not an alias bomb, and the spin, the output
steps and the numbers a run takes are bounded before any numerics see them."""

from __future__ import annotations

import copy
from pathlib import Path

import jsonschema
import pytest
import yaml
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.config import fields as F
from oscbudget.config import load_profile, read_profile
from oscbudget.config.jsonschema import profile_schema
from oscbudget.montecarlo.run import metric_names, nav_plan, simulate, with_overrides
from oscbudget.sampling import draw

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = jsonschema.Draft202012Validator(profile_schema())
BASE = {
    "name": "agree", "gyro": {"preset": "OG1"},
    "motion": {"duration": 60.0, "segments": [{"until": 60.0, "a_z": 9.80665}]},
    "run": {"samples": 4, "seed": 1},
}


def _validate(tmp_path, doc):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(cli, ["validate", str(f)], catch_exceptions=False)
    return r.exit_code == 0, r.output


def _schema(doc):
    return not list(VALIDATOR.iter_errors(doc))


def _with(section, key, value):
    doc = copy.deepcopy(BASE)
    doc.setdefault(section, {})[key] = value
    return doc


def _keys():
    """Every quantity key of the gyro, ins and run sections with a bound, and its bounds."""
    for section, keys in (("gyro", F.GYRO), ("ins", F.INS), ("run", F.RUN)):
        for k in keys:
            if k.quantity and (k.lo is not None or k.hi is not None) and k.name != "servo_bandwidth":
                yield section, k


CASES = []
for _section, _k in _keys():
    for _bound, _open in ((_k.lo, _k.lo_open), (_k.hi, _k.hi_open)):
        if _bound is None:
            continue
        _step = abs(_bound) * 1e-3 if _bound else 1e-3
        for _v in (_bound - _step, _bound, _bound + _step):
            CASES.append((_section, _k.name, float(_v)))
        if _k.dispersible:
            CASES.append((_section, _k.name, {"dist": "uniform", "low": float(_bound - _step),
                                               "high": float(_bound + 2 * _step)}))


@pytest.mark.parametrize("section, key, value", CASES, ids=lambda x: str(x))
def test_the_schema_and_validate_agree_at_every_bound(tmp_path, section, key, value):
    """Each bounded key at its bound, just inside and just outside, in SI numbers, and a
    uniform straddling it: where the value alone decides, both say the same."""
    doc = _with(section, key, value)
    ok, output = _validate(tmp_path, doc)
    own = [line for line in output.splitlines() if f"{section}.{key} (" in line and "at the nominal values" not in line
           and "output steps" not in line]
    if not ok and not own:
        pytest.skip(f"refused for another reason: {output}")  # a check that ties it to other keys
    assert _schema(doc) == ok, output


@pytest.mark.parametrize("edit, ok", [
    (lambda d: d.__setitem__("limits", []), True),                                    # schema refused these
    (lambda d: d["motion"].__setitem__("vibration", []), True),
    (lambda d: d.setdefault("ins", {}).__setitem__("aiding", {"position_fix": {"every": 10.0, "sigma": 5.0},
                                                                "outages": []}), True),
    (lambda d: d["gyro"].__setitem__("x_c", {"dist": "lognormal", "median": 3e-6, "gsd": "1.5"}), True),
    (lambda d: d["gyro"].__setitem__("damping_ratio", 1.0), False),                   # and accepted this
    (lambda d: d["gyro"].__setitem__("damping_ratio", {"dist": "uniform", "low": 0.8, "high": 1.1}), False),
    (lambda d: d.__setitem__("limits", [{"metric": "ins.tilt_peak", "percentile": 0.95, "max": 1.0}]), False),
    (lambda d: d.__setitem__("limits", [{"metric": "ins.tilt_peak", "percentile": "95%", "max": 1.0,
                                         "confidence": "90%"}]), True),
    (lambda d: d.__setitem__("limits", [{"metric": "ins.tilt_peak", "percentile": 95, "max": 1.0,
                                         "confidence": 90}]), False),
    (lambda d: d["motion"].__setitem__("segments", []), False),
    # and what a second look found
    (lambda d: d.__setitem__("limits", [{"metric": "ins.tilt_peak", "percentile": "95", "max": 1.0,
                                         "confidence": "0.9"}]), True),
    (lambda d: d.__setitem__("limits", [{"metric": "ins.tilt_peak", "percentile": 95}]), False),
    (lambda d: d["gyro"].__setitem__("x_c", {"dist": "tolerance", "nominal": 3e-6, "tol": 1e-6, "sigma": 0}), False),
    (lambda d: d["gyro"].__setitem__("x_c", {"dist": "lognormal", "median": 3e-6, "gsd": 0.5}), False),
])
def test_the_issues_cases_agree(tmp_path, edit, ok):
    doc = copy.deepcopy(BASE)
    edit(doc)
    got, output = _validate(tmp_path, doc)
    assert got == ok, output
    assert _schema(doc) == ok, list(VALIDATOR.iter_errors(doc))


def test_arw_dispersed_past_its_bound_is_refused_as_a_number_there_is(tmp_path):
    """ARW uniform 500 .. 2000 deg/sqrt(h) passed where a plain 1500 was refused."""
    for arw in ("1500 deg/sqrt(h)", {"dist": "uniform", "low": "500 deg/sqrt(h)", "high": "2000 deg/sqrt(h)"}):
        ok, output = _validate(tmp_path, _with("gyro", "errors", {"arw": arw}))
        assert not ok and "gyro.errors.arw" in output and "1000 deg/sqrt(h)" in output, output


# ----------------------------------------------------------------------------- limits a run cannot give


@pytest.mark.parametrize("path", sorted((ROOT / "profiles").glob("*.yaml")) + [ROOT / "tests" / "data" / "rate_table.yaml"],
                         ids=lambda p: p.stem)
def test_the_metrics_a_run_gives_are_known_before_it_runs(path):
    """metric_names against one simulated sample, the independent oracle: the same names in
    the same order, for every example's platform, mode, aiding and vibration."""
    prof = with_overrides(load_profile(path), samples=1)
    got = simulate(prof, draw(prof, 0, 1), plan=nav_plan(prof) if prof.navigated else None).metrics
    assert list(got) == metric_names(prof)


@pytest.mark.parametrize("metric, why", [
    ("gyro.angle_error_peak", "a rate gyro gives gyro.rate_error_peak"),
    ("nav.aided_position_error_peak", "it needs ins.aiding"),
    ("ins.position_error_peak_north", "ins.model: two_axis"),
    ("gyro.rate_noise_rms", "random vibration"),
])
def test_a_limit_on_a_metric_the_run_does_not_give_is_refused_by_validate_and_before_the_run(tmp_path, metric, why):
    text = (ROOT / "profiles" / "og2-rate.yaml").read_text()
    text = text[:text.index("limits:")] if "limits:" in text else text
    f = tmp_path / "p.yaml"
    f.write_text(text + f"limits:\n  - {{metric: {metric}, percentile: 95, max: 1}}\n")
    r = CliRunner().invoke(cli, ["validate", str(f)])
    assert r.exit_code == 2 and "limits[0].metric" in r.output and why in r.output, r.output
    out = tmp_path / "res"
    r = CliRunner().invoke(cli, ["run", str(f), "-o", str(out), "--no-report", "-q"])
    assert r.exit_code == 2 and why in r.output and not out.exists(), r.output


def test_junit_or_limits_without_gate_is_refused_before_the_run(tmp_path):
    out = tmp_path / "res"
    for option in ("--junit", "--limits"):
        r = CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "og1-step.yaml"), "-o", str(out), "--no-report",
                                     option, str(tmp_path / "x")])
        assert r.exit_code == 2 and "act with --gate" in r.output and not out.exists(), r.output


# ----------------------------------------------------------------------------- what a profile may be


def test_35000_segments_are_a_profile_and_an_alias_bomb_is_not(tmp_path):
    segs = "\n".join(f"    - {{until: {i + 1} s, a_z: {1 + (i % 3)} g}}" for i in range(35_000))
    f = tmp_path / "long.yaml"
    f.write_text(f"name: long\ngyro: {{preset: OG1}}\nmotion:\n  duration: 35000 s\n  segments:\n{segs}\n"
                 "run: {samples: 2}\n")
    prof, problems = read_profile(f)
    assert not problems and len(prof.motion.segments) == 35_000, problems[:3]
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n" for p, c in zip("abcdef", "bcdefg", strict=True))
    (tmp_path / "bomb.yaml").write_text(bomb)
    _, problems = read_profile(tmp_path / "bomb.yaml")
    assert problems and "alias bomb" in problems[0].message


@pytest.mark.parametrize("key, value, words", [
    ("spin_rate", 1e300, "must be <= 1e+07 rad/s"),   # LinAlgError in validate
    ("spin_rate", 1e-300, "must be >= 1 rad/s"),
    ("spin_rate", "1e300 rad/s", "must be <= 1e+07 rad/s"),
])
def test_a_spin_no_rotor_has_is_refused_naming_the_bound(tmp_path, key, value, words):
    ok, output = _validate(tmp_path, _with("gyro", key, value))
    assert not ok and f"gyro.{key}" in output and words in output, output


def test_more_output_steps_than_a_run_takes_are_refused(tmp_path):
    """A 1e-300 s output step: 'Maximum allowed size exceeded' in numpy, exit 4."""
    ok, output = _validate(tmp_path, _with("run", "output_step", 1e-300))
    assert not ok and "run.output_step" in output and "more than the 1e+09 a run takes" in output, output


@pytest.mark.parametrize("name, code", [("a\\ud800 b", "U+D800"), ("a\\u202e b", "U+202E"), ("a\\u2028 b", "U+2028"),
                                        ("a\\x1b[31m b", "U+001B")])
def test_a_name_that_is_not_one_line_of_text_is_refused(tmp_path, name, code):
    """A lone surrogate was exit 4 (UnicodeEncodeError) in validate and run; a bidi override
    or a line separator passed."""
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(BASE).replace("name: agree", f'name: "{name}"'))
    r = CliRunner().invoke(cli, ["validate", str(f)], catch_exceptions=False)
    # libyaml refuses a surrogate's escape itself; PyYAML's own loader leaves it to the reader
    assert r.exit_code == 2 and (code in r.output or "invalid Unicode character escape" in r.output), r.output


def test_every_bad_segment_is_reported(tmp_path):
    doc = copy.deepcopy(BASE)
    doc["motion"]["segments"] = [{"until": 10.0, "a_z": "1 kg"}, {"until": 30.0, "a_z": "4 kg"},
                                 {"until": 20.0, "a_z": 1.0}, {"until": 60.0, "a_z": 1.0}]
    ok, output = _validate(tmp_path, doc)
    assert not ok and "segments[0].a_z" in output and "segments[1].a_z" in output and "segments[2].until" in output


def test_pyyamls_own_loader_leaves_no_lone_surrogate_either(monkeypatch):
    import oscbudget.config.yamltree as tree

    monkeypatch.setattr(tree, "_LOADER", yaml.SafeLoader)
    with pytest.raises(tree.YamlProblem, match=r"lone surrogate \(U\+D800\)"):
        tree.parse_yaml('name: "a\\ud800 b"\n')
