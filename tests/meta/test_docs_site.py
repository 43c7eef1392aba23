"""The documentation site builds (`mkdocs build --strict`: every page, link and docstring the
API page renders), its generated profile reference names every key the example profiles use,
and the README's example output is what its command prints now (docs/outputs.py writes it)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def _module(name):
    spec = importlib.util.spec_from_file_location(f"docs_{name}", ROOT / "docs" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # a dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def test_the_site_builds_strict(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    page = (tmp_path / "site" / "profile" / "index.html").read_text(encoding="utf-8")
    for heading in ("gyro.errors.bias_instability", "motion.segments[]", "ins.servo", "limits[]", "Metrics"):
        assert heading in page, heading
    assert "## [Unreleased]" not in (tmp_path / "site" / "changelog" / "index.html").read_text(encoding="utf-8")


def _key_paths(node, prefix, out):
    """Every (section path, key) a profile's YAML holds; a list's items are `path[]`, a
    distribution and a PSD are values."""
    if isinstance(node, dict) and "dist" not in node:
        for key, value in node.items():
            out.add((prefix, key))
            path = f"{prefix}.{key}" if prefix else key
            if isinstance(value, dict) and "dist" not in value:
                _key_paths(value, path, out)
            elif isinstance(value, list) and key != "psd":
                for item in value:
                    _key_paths(item, path + "[]", out)
    return out


def test_the_profile_reference_names_every_key_the_examples_use():
    declared = {(path, k.name) for path, keys in _module("hooks").sections() for k in keys}
    used = set()
    for profile in sorted((ROOT / "profiles").glob("*.yaml")):
        _key_paths(yaml.safe_load(profile.read_text(encoding="utf-8")), "", used)
    assert len(used) > 40
    assert used <= declared, sorted(used - declared)


def test_the_readme_example_is_what_the_command_prints():
    outputs = _module("outputs")
    now = outputs.produce(outputs.BLOCKS["run"])
    assert outputs.comparable(outputs.shown("run")) == outputs.comparable(now), (
        "README.md's example output is stale: run `python docs/outputs.py run`")
