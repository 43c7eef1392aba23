"""Angular vibration: a case rate about x or y at twice the spin rate reads as a steady rate.

The oracle is the closed form derived from eq. (2)'s turn terms (docs/physics.md, "Angular
vibration"): the half of a rate line at nu - omega forces the bar at omega, as a steady rate
does, with the weight (B + C - A) omega - B nu, so a line Omega0 sin(2 psi + chi) about X reads
as the steady rate W = -i kappa Omega0 e^{i chi} (about Y: kappa Omega0 e^{i chi}), W = X - i Y,
kappa = (C - A - B) / (2 (B + C - A)). It was checked independently against a direct scipy
integration of eq. (2) (to 6e-6 for OG3, 6e-11 for OG1); here the analytic tier is held to it
and the ODE tier, which integrates eq. (2) with the line's rate and its exact derivative, is
held to both.
"""

from __future__ import annotations

import numpy as np
import pytest

from oscbudget.api import load_profile
from oscbudget.config.presets import PRESETS
from oscbudget.engine.vibration import line_mean_square
from oscbudget.errors import ProfileError
from oscbudget.gyro.demod import filter_modes
from oscbudget.gyro.params import gyro_constants
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import draw

OMEGA0 = 1e-3  # the line's rate amplitude [rad/s]: the bar swings 4e-4 rad in OG3's rate mode
PHASE, SPIN_PHASE = 0.3, 1.1
CHI = PHASE - 2 * SPIN_PHASE


def kappa(preset):
    p = PRESETS[preset]
    return (p["C"] - p["A"] - p["B"]) / (2 * (p["B"] + p["C"] - p["A"]))


def test_kappa_is_the_issues_figure_for_og1_and_og3():
    # |C - A - B| / (2 (B + C - A)) from the seed's Table 1: 0.1301 (OG3) and 0.0399 (OG1)
    assert abs(kappa("OG3")) == pytest.approx(0.13013, abs=1e-5)
    assert abs(kappa("OG1")) == pytest.approx(0.03994, abs=1e-5)


def _profile(preset, mode, loop, lines, model="analytic", duration=60.0, samples=1):
    w = PRESETS[preset]["spin_rate"]
    vib = "\n".join(f"    - {{axis: {ax}, type: sine, amplitude: {amp}, frequency: {k * w!r} rad/s, phase: {ph!r}}}"
                    for ax, amp, k, ph in lines)
    damping = "damping_ratio: 1.3e-3, " if mode == "rate" else ""
    text = f"""name: angular vibration
gyro: {{preset: {preset}, mode: {mode}, {damping}x_c: 0 um, z_c: 0 um, spin_phase: {SPIN_PHASE!r}}}
motion:
  duration: {duration!r} s
  segments: [{{until: {duration!r} s}}]
  vibration:
{vib}
ins: {{platform_loop: {loop}}}
run: {{samples: {samples}, seed: 1, model: {model}, output_step: 1 s}}
"""
    return load_profile(text)


def _reading(prof):
    out = simulate(prof, draw(prof, 0, prof.run.samples), histories=True, navigate=False)
    return out.histories.w[:, -1], out


def _expected(preset, axis, amplitude=OMEGA0):
    k = kappa(preset)
    return (-1j if axis == "x" else 1.0) * k * amplitude * np.exp(1j * CHI)


@pytest.mark.parametrize("preset", ["OG3", "OG1"])
@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_analytic_tier_reads_the_closed_form_rate_open_loop(preset, axis):
    # a rate gyro open loop, in its steady state: the closed form to 1e-9 (both exact, linear)
    w, _ = _reading(_profile(preset, "rate", "open", [(axis, f"{OMEGA0} rad/s", 2.0, PHASE)]))
    assert w[0] == pytest.approx(_expected(preset, axis), rel=1e-9)


@pytest.mark.parametrize("mode", ["rate", "displacement"])
def test_the_servoed_platform_drifts_at_minus_the_rectified_rate(mode):
    # the type-2 servo hands a steady drift on whole (F = 1): the platform turns at -W_eq
    w, _ = _reading(_profile("OG3", mode, "closed", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)]))
    assert w[0] == pytest.approx(-_expected("OG3", "x"), rel=1e-9)


def test_coning_in_the_spins_sense_reads_twice_and_against_it_nothing():
    # (Omega_X, Omega_Y) = Omega0 (cos, sin)(2 psi + chi): W_eq = 2 kappa Omega0 e^{i chi};
    # the opposite sense forces the bar at 3 omega and is not read (below 1e-6 of kappa Omega0)
    spin_sense = [("x", f"{OMEGA0} rad/s", 2.0, PHASE + np.pi / 2), ("y", f"{OMEGA0} rad/s", 2.0, PHASE)]
    w, _ = _reading(_profile("OG3", "rate", "open", spin_sense))
    assert w[0] == pytest.approx(2 * kappa("OG3") * OMEGA0 * np.exp(1j * CHI), rel=1e-9)
    against = [("x", f"{OMEGA0} rad/s", 2.0, PHASE + np.pi / 2), ("y", f"{OMEGA0} rad/s", 2.0, PHASE + np.pi)]
    w, _ = _reading(_profile("OG3", "rate", "open", against))
    assert abs(w[0]) < 1e-6 * abs(kappa("OG3")) * OMEGA0


def test_an_angle_amplitude_is_its_rate_nu_theta0_a_quarter_period_ahead():
    # theta0 sin(nu t + phi) is the rate nu theta0 sin(nu t + phi + pi/2): the same reading to 1e-12
    w2 = 2.0 * PRESETS["OG3"]["spin_rate"]
    w_angle, _ = _reading(_profile("OG3", "rate", "open", [("y", "1 urad", 2.0, PHASE)]))
    w_rate, _ = _reading(_profile("OG3", "rate", "open", [("y", f"{w2 * 1e-6!r} rad/s", 2.0, PHASE + np.pi / 2)]))
    assert w_angle[0] == pytest.approx(w_rate[0], rel=1e-12)
    # 11.86 deg/h per urad at 2 omega for OG3 (the issue's 11.9): 2 omega |kappa|
    assert abs(w_angle[0]) * 180 / np.pi * 3600 == pytest.approx(11.86, abs=0.01)


def test_near_twice_the_spin_rate_the_reading_turns_at_the_offset():
    # at nu = 2 omega + delta the lower sideband is read as a rate vector turning at delta, of
    # magnitude |kappa(nu)| Omega0 |D(omega) / D(omega + delta)|, kappa(nu) = ((B + C - A) omega -
    # B nu) / (2 (B + C - A) omega), D(W) = p^2 - W^2 + 2 i zeta p W: a Lorentzian of half-width
    # zeta p. With delta = 2 zeta p: the magnitude to 1e-3 (the low-pass's gain at delta, 1 - 1e-4,
    # is left out), the turn between outputs to 1e-6, and no mean over a whole turn
    p = PRESETS["OG3"]
    c = _constants("OG3")
    w, zp = p["spin_rate"], float(c.zeta[0] * c.p[0])
    delta = 2 * zp
    k = 2 + delta / w
    prof = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", k, PHASE)], duration=44.0)
    out = simulate(prof, draw(prof, 0, 1), histories=True, navigate=False)
    hist = out.histories.w[0]
    H, nu = p["B"] + p["C"] - p["A"], k * w
    kap_nu = (H * w - p["B"] * nu) / (2 * H * w)
    D = lambda W: float(c.p[0]) ** 2 - W**2 + 2j * zp * W  # noqa: E731
    assert np.abs(hist) == pytest.approx(abs(kap_nu) * OMEGA0 * abs(D(w) / D(w + delta)), rel=1e-3)
    assert hist[1:] / hist[:-1] == pytest.approx(np.exp(1j * delta * 1.0), rel=1e-6)
    turn = int(round(2 * np.pi / delta))
    assert abs(np.mean(hist[:turn])) < 0.05 * abs(hist[0])


def _constants(preset, mode="rate"):
    p = PRESETS[preset]
    one = np.ones(1)
    return gyro_constants(mode=mode, A=p["A"] * one, B=p["B"] * one, C=p["C"] * one, spin_rate=p["spin_rate"] * one,
                          mass=p["mass"] * one, stiffness=p["stiffness"] * one, damping_ratio=1.3e-3 * one,
                          x_c=0.0 * one, z_c=0.0 * one)


@pytest.mark.parametrize(("preset", "mode"), [("OG3", "rate"), ("OG1", "displacement")])
@pytest.mark.parametrize("loop", ["open", "closed"])
def test_the_datasheet_row_is_the_closed_form_in_every_mode_and_loop(preset, mode, loop):
    # the equivalent input rate: the steady reading of a 2 omega rate line over that of a steady
    # rate, both the analytic tier's (the issue asks 2 %; both are exact: 1e-9)
    from oscbudget.studies.datasheet import coefficients
    prof = _profile(preset, mode, loop, [("x", f"{OMEGA0} rad/s", 2.0, PHASE)], duration=10.0, samples=2)
    rows = {c.key: c for c in coefficients(prof, draw(prof, 0, 2), rate_table=False)}
    assert rows["rectification_angular"].values == pytest.approx(abs(kappa(preset)), rel=1e-9)
    w2 = 2 * PRESETS[preset]["spin_rate"]
    assert rows["rectification_angular_angle"].values == pytest.approx(w2 * abs(kappa(preset)), rel=1e-9)


def test_random_angular_vibration_reads_kappa_through_the_hinges_lorentzian():
    # a flat PSD S of the case rate about x reads, per axis, kappa^2 S B_n with B_n ~ zeta p / 2 Hz
    # (the rotor's Lorentzian about nu = omega + p_d): the RMS of |W| is |kappa| sqrt(S zeta p), to
    # 1 % (the low-pass and kappa(nu)'s slope across the band are left out of that estimate)
    from oscbudget.studies.datasheet import coefficients
    prof = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)], duration=10.0, samples=1)
    rows = {c.key: c for c in coefficients(prof, draw(prof, 0, 1), rate_table=False)}
    c = _constants("OG3")
    assert np.ravel(rows["random_angular"].values)[0] == pytest.approx(
        abs(kappa("OG3")) * np.sqrt(c.zeta[0] * c.p[0]), rel=0.01)


def test_a_unit_line_at_2_omega_and_a_steady_rate_in_line_mean_square():
    # the row's two readings one by one: the steady unit rate reads 1 (rate mode, calibrated),
    # the 2 omega line kappa^2 as a mean square
    c = _constants("OG3")
    fp, fr = filter_modes(c.omega)
    steady = line_mean_square(c, fp, fr, "ry", np.zeros((1, 1)), phase=np.pi / 2)
    assert steady[0, 0] == pytest.approx(1.0, rel=1e-9)
    at_2w = line_mean_square(c, fp, fr, "ry", 2 * c.omega[:, None])
    assert at_2w[0, 0] == pytest.approx(kappa("OG3") ** 2, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(("mode", "loop", "rtol"), [("rate", "open", 5e-5), ("rate", "closed", 1e-6)])
def test_the_ode_tier_integrating_eq_2_reads_the_closed_form(mode, loop, rtol):
    # the ODE tier takes the line's rate and its exact derivative into eq. (2) with every
    # nonlinear term: open loop it meets the closed form to 5e-5 (the bar swings 4e-4 rad: the
    # softening and the parametric terms move the reading by 1.5e-5), closed loop to 1e-6 (the
    # servo nulls the swing); and it agrees with the analytic tier within the tiers' judge
    prof = _profile("OG3", mode, loop, [("x", f"{OMEGA0} rad/s", 2.0, PHASE)], model="ode")
    w, out = _reading(prof)
    sign = -1.0 if loop == "closed" else 1.0
    assert w[0] == pytest.approx(sign * _expected("OG3", "x"), rel=rtol)
    assert out.agreement is not None
    assert max(float(np.max(a)) for a in out.agreement.values()) <= 1.0


def test_the_profile_refuses_what_it_cannot_model():
    base = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)]).text
    line = next(s for s in base.splitlines() if "type: sine" in s)
    cases = {
        "{axis: z, type: sine, amplitude: 1 urad, frequency: 70 Hz}": "motion.vibration[0].axis",
        "{axis: x, type: sine, amplitude: 1 kg, frequency: 70 Hz}": "motion.vibration[0].amplitude",
        "{axis: x, type: sine, amplitude: 0.01 deg/s, frequency: 5 Hz}": "motion.vibration[0].frequency",
        # a dispersion reaching into the reading band (32.6 Hz): 70 Hz +- 10 Hz puts 1e-4 below it
        "{axis: x, type: sine, amplitude: 0.01 deg/s, frequency: {dist: normal, mean: 70 Hz, sd: 10 Hz}}":
            "motion.vibration[0].frequency",
        "{axis: z, type: random, psd: [[60 Hz, 1e-10 (rad/s)^2/Hz], [80 Hz, 1e-10 (rad/s)^2/Hz]]}":
            "motion.vibration[0].axis",
        "{axis: x, type: random, psd: [[60 Hz, 1e-10 (rad/s)^2/Hz], [80 Hz, 1e-3 g^2/Hz]]}":
            "motion.vibration[0].psd[1][1]",
    }
    for entry, key in cases.items():
        with pytest.raises(ProfileError) as err:
            load_profile(base.replace(line, "    - " + entry))
        assert f"{key} (line 7)" in str(err.value), entry


def test_a_profile_reads_each_kind_and_a_bare_number_stays_a_force():
    base = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)]).text
    line = next(s for s in base.splitlines() if "type: sine" in s)
    kinds = {"2 g": "force", "3.0": "force", "0.01 deg/s": "rate", "1 arcsec": "angle",
             "{dist: normal, mean: 1 urad, sd: 0.1 urad}": "angle"}
    for amp, kind in kinds.items():
        prof = load_profile(base.replace(line, f"    - {{axis: x, type: sine, amplitude: {amp}, frequency: 70 Hz}}"))
        assert prof.motion.vibration[0].kind == kind, amp
    narrow = "    - {axis: x, type: sine, amplitude: 1 urad, frequency: {dist: normal, mean: 70.3 Hz, sd: 0.5 Hz}}"
    assert load_profile(base.replace(line, narrow)).motion.vibration[0].kind == "angle"
    psd = "    - {axis: y, type: random, psd: [[60 Hz, 0.01 (deg/h)^2/Hz], [80 Hz, 0.01 (deg/h)^2/Hz]]}"
    rv = load_profile(base.replace(line, psd)).motion.random[0]
    assert rv.kind == "rate" and rv.psd[0] == pytest.approx(0.01 * (np.pi / 180 / 3600) ** 2, rel=1e-12)


@pytest.mark.parametrize("amp, warned", [("0.5 rad", True), ("2 mrad", True), ("0.5 mrad", False),
                                         ("10 deg/s", True), ("1 deg/s", False), ("20 g", False)])
def test_an_angular_amplitude_past_a_real_mount_is_warned_of_by_its_own_kind(amp, warned):
    # 0.5 rad at 2 omega passed silently (the force's usual range, 100 g, was applied to rad);
    # the angle's usual is 1 mrad, the rate's 0.1 rad/s = 5.73 deg/s
    base = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)]).text
    line = next(s for s in base.splitlines() if "type: sine" in s)
    prof = load_profile(base.replace(line, f"    - {{axis: x, type: sine, amplitude: {amp}, frequency: 70 Hz}}"))
    said = [w for w in prof.warnings if "motion.vibration[0].amplitude" in w]
    assert bool(said) == warned, (amp, prof.warnings)


def test_a_dispersed_angular_amplitude_is_a_budget_row_and_a_sobol_factor():
    # the line's amplitude, an angle drawn per sample, is a contributor and a Saltelli factor;
    # each sample's reading is its own |kappa| 2 omega theta0 (to 1e-9)
    from oscbudget.sampling import saltelli_factors
    from oscbudget.studies.breakdown import contributors
    base = _profile("OG3", "rate", "open", [("x", f"{OMEGA0} rad/s", 2.0, PHASE)], samples=4).text
    line = next(s for s in base.splitlines() if "type: sine" in s)
    w2 = 2.0 * PRESETS["OG3"]["spin_rate"]
    prof = load_profile(base.replace(line, f"    - {{axis: x, type: sine, amplitude: {{dist: uniform, low: 0.5 urad, "
                                           f"high: 1.5 urad}}, frequency: {w2!r} rad/s, phase: 0.3}}"))
    assert "motion.vibration[0].amplitude" in saltelli_factors(prof)
    assert "motion.vibration[0].amplitude" in {c.key for c in contributors(prof)}
    samples = draw(prof, 0, 4)
    theta0 = samples.get(prof.motion.vibration[0].amplitude)
    w, _ = _reading(prof)
    assert np.abs(w) == pytest.approx(abs(kappa("OG3")) * w2 * theta0, rel=1e-9)
