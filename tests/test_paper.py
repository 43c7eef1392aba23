"""The seed's tables: printed vs its own formula vs corrected physics, flags where they differ."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import G0, gyro_spec, step_reading

from oscbudget.cli import cli
from oscbudget.config.presets import PRESETS
from oscbudget.paper import reproduce


@pytest.fixture(scope="module")
def rep():
    return reproduce()


def test_table2_agrees_for_og2_og3_and_not_for_og1(rep):
    t2 = rep["table2"]
    assert not t2["OG2 a_z=1g"]["flag"] and not t2["OG3 a_z=4g"]["flag"]
    assert t2["OG1 a_z=1g"]["flag"] and t2["OG1 a_z=1g"]["rel_diff"] == pytest.approx(-0.906, abs=0.002)


def test_table3_og3_is_off_by_nine_percent(rep):
    r = rep["table3"]["OG3 a_z=1g"]
    assert r["flag"] and r["rel_diff"] == pytest.approx(-0.087, abs=0.002)
    # eq. (11) as printed lacks 1/omega: numerically omega = 220.9 times the corrected value
    assert r["eq11_as_printed_1_per_s2"] == pytest.approx(r["seed_formula"] * PRESETS["OG3"]["spin_rate"], rel=1e-3)


@pytest.mark.parametrize("table,mode", [("table2", "displacement"), ("table3", "rate")])
def test_corrected_error_is_eq6_read_through_the_demodulator(rep, table, mode):
    # independent of the kernel: the peak of the closed-form reading (eq. 6 over the calibrated
    # gain, through the demodulator's low-pass) on a 0.1 ms grid; tolerance 1.5e-3, the
    # kernel's peak search being good to PEAK_RTOL = 1e-3
    t = np.arange(0, 2.0, 1e-4)
    for name in ("OG1", "OG2", "OG3"):
        expected = np.max(np.abs(step_reading(gyro_spec(name, mode), G0, t)))
        assert rep[table][f"{name} a_z=1g"]["oscbudget"] == pytest.approx(expected, rel=1.5e-3)


def test_tuned_rate_error_is_the_corrected_eq11(rep):
    # OG3 is tuned: 2 zeta m x_c a / ((B+C-A) omega), to O(zeta) = 0.2 %, less what the
    # envelope loses while the demodulator's low-pass settles (1 %): tolerance 1.5 %
    assert rep["table3"]["OG3 a_z=1g"]["oscbudget"] == pytest.approx(rep["table3"]["OG3 a_z=1g"]["seed_formula"], rel=1.5e-2)


def test_schuler_constant_and_fig3_are_flagged(rep):
    claims = {c["claim"]: c for c in rep["claims"]}
    assert claims["Schuler frequency sqrt(g/R) [1/s]"]["flag"]
    assert not claims["attenuation factor g/omega^2, lowest"]["flag"]
    assert claims["Fig. 3 initial amplitude theta_i, OG1, 2 g [rad]"]["flag"]


def test_paper_command_writes_its_files(tmp_path):
    r = CliRunner().invoke(cli, ["paper", "-o", str(tmp_path)])
    assert r.exit_code == 0 and "DISAGREES" in r.output
    data = json.loads((tmp_path / "paper.json").read_text())
    assert set(data) >= {"table2", "table3", "claims", "ins"}
    assert (tmp_path / "paper.md").read_text().startswith("# The seed's results")
