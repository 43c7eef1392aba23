"""One sign convention: IEEE Std 1431/813's model equation, output = input rate + drift, so a
drift D turns a platform servoed to the gyro at -D.

The oracle is the physics of the run itself: a lateral force on an offset z_c makes the rotor
drift, and the platform follows it (loop closed) or is driven by the reading (open). A
gyro.errors bias equal to the datasheet's coefficient times that force must drift the platform
the same way, to the share the coefficient carries (1e-3: the datasheet's coefficient is the
steady one, the run starts steady)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from oscbudget.config import load_profile
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import draw
from oscbudget.studies.datasheet import coefficients

G0 = 9.80665
PROFILE = """name: sign
gyro: {{preset: OG3, mode: {mode}, z_c: {zc} um, spin_phase: 0 deg{errors}}}
motion:
  duration: 600 s
  segments:
    - {{until: 600 s, a_z: 1 g, a_y: 1 g}}
ins: {{model: {model}, platform_loop: {loop}}}
run: {{samples: 1, seed: 1, model: analytic, output_step: 1 s}}
"""


def _position(tmp_path, name, **keys):
    path = tmp_path / f"{name}.yaml"
    path.write_text(PROFILE.format(**keys))
    prof = load_profile(path)
    b = simulate(prof, draw(prof, 0, 1), histories=True)
    if b.nav is not None and b.nav.histories is not None:
        x = b.nav.histories["x"][0, -1]
        return x[list(range(2))] if keys["model"] == "two_axis" else x[:1]
    return b.histories.position[0, -1:]


def _coefficient(tmp_path, loop, mode, key):
    """The datasheet's g-drift about Y per f_Y [rad/s per m/s^2]: g_drift_x the instrument's,
    platform_g_drift the servoed platform's (loop closed)."""
    path = tmp_path / "d.yaml"
    path.write_text(PROFILE.format(mode=mode, zc=0.3, errors="", model="single_axis", loop=loop))
    prof = load_profile(path)
    sheet = {c.key: c for c in coefficients(prof, draw(prof, 0, 1), rate_table=False)}
    return float(sheet[key].values[0])


@pytest.mark.parametrize("loop", ["closed", "open"])
@pytest.mark.parametrize("mode", ["rate", "displacement"])
def test_a_bias_of_the_datasheets_g_drift_drifts_the_platform_as_the_force_does(tmp_path, loop, mode):
    if mode == "displacement" and loop == "open":
        pytest.skip("an open-loop displacement gyro reads an angle: its g-drift is not a bias")
    physics = _position(tmp_path, "physics", mode=mode, zc=0.3, errors="", model="single_axis", loop=loop)
    assert abs(physics[0]) > 100.0  # kilometres in ten minutes: a real drift

    def biased(key):  # the force is 1 g along y: the coefficient about Y per f_Y, times 1 g
        d = _coefficient(tmp_path, loop, mode, key) * G0
        return _position(tmp_path, "bias", mode=mode, zc=0.0, errors=f", errors: {{bias: {d!r} rad/s}}",
                         model="single_axis", loop=loop)[0]

    # the instrument's coefficient: the same way, by the share the servo keeps of it
    # (tuned OG3: 0.95; open loop all of it, to the settling the steady start leaves, 2 %)
    ratio = biased("g_drift_x") / physics[0]
    assert 0.9 < ratio < 1.1, ratio
    if loop == "closed":  # the servoed platform's coefficient: exactly (2 %)
        assert biased("platform_g_drift") == pytest.approx(physics[0], rel=2e-2)


@pytest.mark.parametrize("mode", ["rate", "displacement"])
def test_the_report_traces_carry_the_error_terms(tmp_path, mode):
    # a bias-only run drew a gyro trace of zeros beside a position error of kilometres. The
    # trace is the gyro's drift in the standard's sign (about Y: W = X - i Y = -i D): for a
    # rate gyro the bias itself, for a displacement gyro its angle, D t (closed forms, 1e-9)
    from oscbudget.studies.traces import traces

    path = tmp_path / "bias.yaml"
    path.write_text(PROFILE.format(mode=mode, zc=0.0, errors=", x_c: 0 um, errors: {bias: 1 deg/h}",
                                   model="single_axis", loop="open").replace("a_y: 1 g", "a_y: 0 g"))
    tr = traces(load_profile(path))
    d = math.radians(1.0) / 3600.0
    want = -1j * d * (1.0 if mode == "rate" else tr["t"])
    assert np.max(np.abs(tr["w"][0] - want)) <= 1e-9 * np.max(np.abs(want))
    assert np.max(np.abs(tr["nav_position"])) > 100.0
