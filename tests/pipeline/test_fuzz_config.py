"""Fuzz the profile loader: any input gives a profile or a list of problems, never an exception."""

from __future__ import annotations

import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from oscbudget.config import read_profile
from oscbudget.errors import NumericalError, ProfileError
from oscbudget.montecarlo.run import run_budget, with_overrides

KEYS = ["name", "gyro", "motion", "ins", "run", "limits", "preset", "mode", "A", "B", "C", "x_c", "z_c",
        "spin_rate", "mass", "stiffness", "damping_ratio", "duration", "start", "segments", "until", "a_z",
        "a_x", "ramp", "vibration", "axis", "type", "amplitude", "frequency", "dist", "mean", "sd", "low",
        "high", "samples", "seed", "output_step", "design", "metric", "percentile", "max", "file"]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["OG1", "OG9", "rate", "1 g", "3 um", "70 Hz", "-1 kg*m^2", "nan", "1e-6", "10 s",
                     "normal", "uniform", "z", "sine", "random", "rest", "", "[", "{", "x.csv"]),
    st.text(max_size=12),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=5)), max_leaves=25)


def check(text: str, run: bool = False) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "p.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        profile, problems = read_profile(path)
        assert (profile is None) == bool(problems)
        for p in problems:
            assert p.path and p.message
        if run and profile is not None and profile.motion.duration < 1e5:
            # a profile that validates runs, or stops with one of our errors
            try:
                result = run_budget(with_overrides(profile, samples=2))
            except (ProfileError, NumericalError):
                return
            assert all(v.size == 2 for v in result.metrics.values())


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(VALUES)
def test_generated_structures_never_raise(value):
    check(yaml.safe_dump(value))


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(["gyro", "motion", "run", "ins", "limits"]), VALUES, max_size=5))
def test_generated_profiles_with_a_valid_core_never_raise(extra):
    base = {"name": "fuzz", "gyro": {"preset": "OG1"},
            "motion": {"duration": "10 s", "segments": [{"until": "10 s", "a_z": "1 g"}]}}
    base.update(extra)
    check(yaml.safe_dump(base), run=True)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_text_never_raises(text):
    check(text)
