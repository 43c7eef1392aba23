"""The seed's tables: printed vs its own formula vs corrected physics, flags where they differ."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import G0, gyro_spec, step_reading

from oscbudget.cli import cli
from oscbudget.studies.paper import reproduce


@pytest.fixture(scope="module")
def rep():
    return reproduce()


#: the seed's Table 1, as printed: A, B, C [1e-6 kg m^2], omega [rad/s], m [kg], k [N m/rad],
#: x_c [1e-5 m]; and its Tables 2 and 3 at a'_Z = g, 4 g [1e-9 rad, 1e-9 rad/s]
TABLE1 = {"OG1": (6.32, 69.76, 65.76, 438.57, 0.0331, 0.446, 0.30),
          "OG2": (7.64, 38.87, 38.98, 296.5, 0.0331, 0.486, 0.30),
          "OG3": (10.10, 38.69, 32.81, 220.9, 0.0331, 0.780, 0.30)}
TABLE2 = {"OG1": (7.713, 30.85), "OG2": (300.80, 1203.4), "OG3": (516.6, 2066.0)}
TABLE3 = {"OG1": (4.482, 17.93), "OG2": (125.39, 501.5), "OG3": (170.35, 681.4)}
ZETA_RATE = 1.3e-3


def _seed(name, a):
    """The seed's eqs. (9) and (11) (the latter with its missing 1/omega put back) with p for
    omega, from Table 1: (displacement [rad], rate [rad/s])."""
    A, B, C, w, m, k, xc = TABLE1[name]
    A, B, C, xc = A * 1e-6, B * 1e-6, C * 1e-6, xc * 1e-5
    p = np.sqrt(k / B + (C - A) * w * w / B)
    return m * xc * a / (B * p * p), 2 * ZETA_RATE * m * xc * a / ((B + C - A) * p), p


@pytest.mark.parametrize("name", TABLE1)
@pytest.mark.parametrize("g", [1, 4])
def test_each_printed_entry_is_compared_with_the_seed_s_formula(rep, name, g):
    # relative difference (printed - formula) / formula, computed here from the three tables;
    # flagged beyond 0.5 % (paper.FLAG_RTOL)
    disp, rate, _ = _seed(name, g * G0)
    for table, printed, formula in (("table2", TABLE2, disp), ("table3", TABLE3, rate)):
        row = rep[table][f"{name} a_z={g}g"]
        rel = (printed[name][g > 1] * 1e-9 - formula) / formula
        assert row["seed_formula"] == pytest.approx(formula, rel=1e-12)
        assert row["rel_diff"] == pytest.approx(rel, rel=1e-9, abs=1e-12)
        assert row["flag"] == (abs(rel) > 0.005)


def test_og1_and_og3_rate_disagree_with_their_formula(rep):
    # what the comparison finds (PHYSICS.md): OG1's displacement entry is an order of
    # magnitude off, OG3's rate entry 9 % off, OG2 and OG3 displacement agree
    t2, t3 = rep["table2"], rep["table3"]
    assert t2["OG1 a_z=1g"]["flag"] and t3["OG3 a_z=1g"]["flag"]
    assert not t2["OG2 a_z=1g"]["flag"] and not t2["OG3 a_z=4g"]["flag"]
    # eq. (11) as printed lacks 1/p: it is p (about omega) times the corrected value [1/s^2]
    _, rate, p = _seed("OG3", G0)
    assert t3["OG3 a_z=1g"]["eq11_as_printed_1_per_s2"] == pytest.approx(rate * p, rel=1e-12)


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
