"""Reproduce the seed's Tables 2 and 3 and its INS claims from its Table 1, and correct them.

For every entry: the value printed in the seed, the value its own formula gives from Table 1
(the "seed convention": eq. (9) and the dimensionally corrected eq. (11), evaluated with p
because OG1 and OG2 are not tuned), the relative difference (flagged beyond FLAG_RTOL), and
the value oscbudget reports with corrected physics (calibrated scale factor, detuning, the
instrument's demodulator and its low-pass), from the analytic tier itself. No input is adjusted to make a row agree.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from oscbudget.config.presets import DAMPING, PRESETS
from oscbudget.config.schema import GyroSpec, InsSpec, MissionProfile, MotionSpec, RunSpec, Segment, ServoSpec
from oscbudget.config.units import G0
from oscbudget.gyro.params import LN20, natural_frequency
from oscbudget.montecarlo.run import simulate
from oscbudget.results.files import write_atomic
from oscbudget.sampling import SampleSet

R_EARTH = 6_371_000.0
#: flag beyond 0.5 %: well above the rounding of the printed digits and of g = 9.81 for 9.80665
FLAG_RTOL = 0.005
GYROS = ("OG1", "OG2", "OG3")

#: the seed's Table 2 (displacement, rad) and Table 3 (rate, rad/s), x 1e-9, for a'_z = g, 4 g
PRINTED = {
    "table2": {"OG1": (7.713, 30.85), "OG2": (300.80, 1203.4), "OG3": (516.6, 2066.0)},
    "table3": {"OG1": (4.482, 17.93), "OG2": (125.39, 501.5), "OG3": (170.35, 681.4)},
}
PRINTED_SCHULER = 1.2508e-3          # the seed's sqrt(g/R) [1/s]
PRINTED_ATTENUATION = (5.1e-5, 2.01e-4)
PRINTED_THETA_I = 0.232e-6           # Fig. 3: OG1, a_z = 2 g, zeta = 0.1e-3 [rad]


def step_profile(gyro: str, mode: str, accel: float, duration: float, step: float = 1.0,
                 loop: str = "open", servo: str = "type-2") -> MissionProfile:
    """The seed's case: the gyro at rest, a_z = accel applied at t = 0, nothing else;
    with the platform loop open (the seed's picture) unless loop = 'closed', servoed by the
    type-2 servo (the default) or the proportional law.

    Parameters
    ----------
    gyro : str
        OG1, OG2 or OG3.
    mode : str
        displacement or rate.
    accel : float
        The step [m/s^2].
    duration : float
        [s].
    step : float
        The output step [s].
    loop : str
        open or closed.
    servo : str
        type-2 or proportional (gyro.loop.Servo), with loop = 'closed'.

    Returns
    -------
    MissionProfile
    """
    t = PRESETS[gyro]
    spec = GyroSpec(preset=gyro, mode=mode, A=t["A"], B=t["B"], C=t["C"], spin_rate=t["spin_rate"],
                    mass=t["mass"], stiffness=t["stiffness"], damping_ratio=DAMPING[mode], x_c=t["x_c"], z_c=0.0)
    motion = MotionSpec(duration=duration, start="rest",
                        segments=(Segment(until=duration, a_x=0.0, a_y=0.0, a_z=accel, ramp=0.0),),
                        table=None, vibration=())
    ins = InsSpec(model="single_axis", earth_radius=R_EARTH, gravity=G0, latitude=0.0,
                  initial_tilt=0.0, accelerometer_bias=0.0, platform_loop=loop, servo=ServoSpec(kind=servo))
    run = RunSpec(samples=1, seed=0, model="analytic", output_step=step, design="random", budget_samples=1000)
    return MissionProfile(name=f"{gyro} {mode} step", source="<paper>", sha256="", text="",
                          gyro=spec, motion=motion, ins=ins, run=run)


def _one(profile: MissionProfile) -> dict[str, float]:
    block = simulate(profile, SampleSet(index=np.arange(1), values={}))
    return {k: float(v[0]) for k, v in block.metrics.items()}


def _row(printed: float, seed_value: float, corrected: float) -> dict:
    rel = (printed - seed_value) / seed_value
    return {"printed": printed, "seed_formula": seed_value, "rel_diff": rel,
            "flag": abs(rel) > FLAG_RTOL, "oscbudget": corrected}


def _claim(claim: str, printed: float, computed: float, note: str, *, flag: bool | None = None,
           rel_diff: float | None = None) -> dict:
    """A claim of the seed against oscbudget's number: flagged where they differ by more
    than FLAG_RTOL, unless flag says otherwise; rel_diff is (printed - computed) / computed
    unless given."""
    rel = (printed - computed) / computed if rel_diff is None else rel_diff
    return {"claim": claim, "printed": printed, "computed": computed, "rel_diff": rel,
            "flag": abs((printed - computed) / computed) > FLAG_RTOL if flag is None else flag, "note": note}


def _gyro(name: str, duration: float, out: dict) -> None:
    """One gyro's rows of Tables 2 and 3, its constants and its INS cases, into out."""
    t = PRESETS[name]
    A, B, C, w, m, k, xc = (t[x] for x in ("A", "B", "C", "spin_rate", "mass", "stiffness", "x_c"))
    p = float(natural_frequency(A, B, C, k, w))
    p_d = p * math.sqrt(1.0 - DAMPING["displacement"] ** 2)
    out["gyros"][name] = {"p": p, "omega": w, "detuning_rad_s": p_d - w,
                          "tuned_stiffness": (A + B - C) * w * w, "H_eff": (B + C - A) * w}
    for j, g in enumerate((1, 4)):
        a = g * G0
        key = f"{name} a_z={g}g"
        disp = _one(step_profile(name, "displacement", a, 2.0, 0.01))
        rate = _one(step_profile(name, "rate", a, 2.0, 0.01))
        seed2 = m * xc * a / (B * p * p)
        seed3 = 2 * DAMPING["rate"] * m * xc * a / ((B + C - A) * p)
        out["table2"][key] = _row(PRINTED["table2"][name][j] * 1e-9, seed2, disp["gyro.angle_error_peak"])
        out["table3"][key] = _row(PRINTED["table3"][name][j] * 1e-9, seed3, rate["gyro.rate_error_peak"])
        out["table3"][key]["eq11_as_printed_1_per_s2"] = 2 * DAMPING["rate"] * m * xc * a / (B + C - A)
    for mode in ("displacement", "rate"):
        z = DAMPING[mode]
        out["gyros"][name][f"decay_time_{mode}"] = {"seed_eq12_omega": LN20 / (z * w), "oscbudget_p": LN20 / (z * p)}
        ins = _one(step_profile(name, mode, G0, duration, 1.0))
        ins_cl = _one(step_profile(name, mode, G0, duration, 1.0, loop="closed"))
        ins_pr = _one(step_profile(name, mode, G0, duration, 1.0, loop="closed", servo="proportional"))
        seed_amp = G0 / w**2 * (out["table2" if mode == "displacement" else "table3"][f"{name} a_z=1g"]["printed"])
        out["ins"][f"{name} {mode}"] = {
            "duration_s": duration,
            "seed_attenuation_estimate_m": seed_amp,
            "open_loop_position_error_peak_m": ins["ins.position_error_peak"],
            "open_loop_position_error_final_m": ins["ins.position_error_final"],
            "closed_loop_position_error_peak_m": ins_cl["ins.position_error_peak"],
            "closed_loop_position_error_final_m": ins_cl["ins.position_error_final"],
            "closed_loop_tilt_peak_rad": ins_cl["ins.tilt_peak"],
            "proportional_position_error_peak_m": ins_pr["ins.position_error_peak"],
            "proportional_position_error_final_m": ins_pr["ins.position_error_final"],
            "conventional_position_error_peak_m": ins["conventional.position_error_peak"],
            "conventional_drift_peak_rad_s": ins["conventional.drift_peak"],
        }


def _claims(out: dict, ws: float) -> list[dict]:
    """The seed's other claims against oscbudget's numbers (out holds the INS cases)."""
    att = [G0 / PRESETS[n]["spin_rate"] ** 2 for n in GYROS]
    theta_i = _theta_i()
    og3 = out["ins"]["OG3 displacement"]
    og1 = PRESETS["OG1"]
    implied = og1["mass"] * og1["x_c"] * G0 / ((og1["B"] + og1["C"] - og1["A"]) * og1["spin_rate"])
    return [
        _claim("Schuler frequency sqrt(g/R) [1/s]", PRINTED_SCHULER, ws,
               f"R = 6371 km, g = 9.80665 m/s^2; the printed value implies R = {G0 / PRINTED_SCHULER**2 / 1000:.0f} km"),
        _claim("attenuation factor g/omega^2, lowest", PRINTED_ATTENUATION[0], min(att),
               "arithmetic right; but it applies to a tilt at omega, which demodulation removes"),
        _claim("attenuation factor g/omega^2, highest", PRINTED_ATTENUATION[1], max(att), ""),
        _claim("Fig. 3 initial amplitude theta_i, OG1, 2 g [rad]", PRINTED_THETA_I, theta_i,
               f"eq. (6) with Table 1 and p; the printed value is {PRINTED_THETA_I / theta_i:.4f} x this "
               "(sqrt 2 = 1.4142), unexplained"),
        _claim("Sec. 4: displacement mode leaves a negligible position error (OG3, 1 g, one Schuler period) [m]",
               og3["seed_attenuation_estimate_m"], og3["closed_loop_position_error_peak_m"],
               f"holds only open loop ({og3['open_loop_position_error_peak_m']:.3g} m): on a servoed platform the "
               "case follows the rotor, the damping has no relative motion to act on, and the step's error stays "
               f"on the platform as a tilt ({og3['closed_loop_tilt_peak_rad']:.3g} rad at its peak), about 2 R "
               "times it in position", flag=True),
        _claim("Sec. 4: a conventional gyro's error grows linearly under the same mass unbalance "
               "(OG1, a_z = 1 g: the implied drift m x_c a_z / H) [rad/s]",
               implied, out["ins"]["OG1 displacement"]["conventional_drift_peak_rad_s"],
               "a wheel gyro drifts from pendulosity, an offset along its spin axis, under a force across it "
               "(precessing 90 deg from the torque); a radial offset like x_c turns with a wheel, a rotating "
               "unbalance with no drift, and a_z along the spin axis gives none: the contrast needs z_c and a "
               "lateral force, where the oscillogyro drifts alike (rel. diff: computed against implied)",
               flag=True, rel_diff=-1.0),
    ]


def reproduce(schuler_duration: float | None = None) -> dict:
    """Every comparison with the seed as plain data: Tables 2 and 3 printed, by the seed's
    formula and by oscbudget's physics, its claims, and the INS cases.

    Parameters
    ----------
    schuler_duration : float, optional
        The INS cases' length [s]; None: one Schuler period.

    Returns
    -------
    dict
        [SI].
    """
    ws = math.sqrt(G0 / R_EARTH)
    period = 2 * math.pi / ws
    out: dict = {"table2": {}, "table3": {}, "gyros": {}, "claims": [], "ins": {}}
    for name in GYROS:
        _gyro(name, schuler_duration or period, out)
    out["claims"] = _claims(out, ws)
    out["schuler_period_s"] = period
    return out


def _theta_i() -> float:
    t = PRESETS["OG1"]
    p = float(natural_frequency(t["A"], t["B"], t["C"], t["stiffness"], t["spin_rate"]))
    z = DAMPING["displacement"]
    return t["mass"] * t["x_c"] * 2 * G0 / (t["B"] * p * p) / math.sqrt(1 - z * z)


def to_markdown(rep: dict) -> str:
    """The reproduction as Markdown tables (values in SI; tables in units of 1e-9).

    Parameters
    ----------
    rep : dict
        reproduce()'s result.

    Returns
    -------
    str
        Markdown.
    """
    lines = ["# The seed's results, reproduced from its Table 1", ""]
    for table, title, unit in (("table2", "Table 2: displacement error (phi_er)max", "rad"),
                               ("table3", "Table 3: rate error (Omega_er)max", "rad/s")):
        lines += [f"## {title} [1e-9 {unit}]", "",
                  "| entry | printed | seed formula | rel. diff | flag | oscbudget (corrected) |",
                  "|---|---:|---:|---:|:---:|---:|"]
        for key, r in rep[table].items():
            lines.append(f"| {key} | {r['printed'] * 1e9:.4g} | {r['seed_formula'] * 1e9:.4g} | "
                         f"{r['rel_diff']:+.1%} | {'DISAGREES' if r['flag'] else 'ok'} | {r['oscbudget'] * 1e9:.4g} |")
        lines.append("")
    lines += ["Seed formula: Table 2 = m x_c a / (B p^2) (eq. 9 with p for omega); Table 3 = "
              "2 zeta m x_c a / ((B+C-A) p), eq. (11) with its missing 1/omega restored (as printed it is in 1/s^2).",
              "oscbudget: the analytic tier's peak indicated error for the seed's case (at rest, a_z applied at t = 0), "
              "divided by the calibrated scale factor, with detuning, read through the instrument's demodulator "
              "(its low-pass reads a detuned gyro's beat a few per cent low: OG1 4 %). Every case is at spin phase 0: "
              "the rotor along the case x axis at t = 0 (psi = omega t, the seed's theta = -phi cos(omega t)). A "
              "profile draws the phase per sample (gyro.spin_phase): where the rotor stands at a step sets the "
              "direction of its response, so a single-axis result spreads over the phase.", "",
              "## Claims", "", "| claim | printed | computed | rel. diff | flag | note |", "|---|---:|---:|---:|:---:|---|"]
    for c in rep["claims"]:
        lines.append(f"| {c['claim']} | {c['printed']:.5g} | {c['computed']:.5g} | {c['rel_diff']:+.1%} | "
                     f"{'DISAGREES' if c['flag'] else 'ok'} | {c['note']} |")
    lines += ["", f"## Navigation error over one Schuler period ({rep['schuler_period_s']:.0f} s), a_z = 1 g step at t = 0", "",
              "| gyro, mode | seed: (g/omega^2) x error [m] | open loop (the seed's picture) peak / final [m] | "
              "closed loop (type-2 servo) peak / final [m] | proportional servo peak / final [m] | "
              "conventional gyro peak [m] |",
              "|---|---:|---:|---:|---:|---:|"]
    for key, r in rep["ins"].items():
        lines.append(f"| {key} | {r['seed_attenuation_estimate_m']:.3g} | {r['open_loop_position_error_peak_m']:.3g} / "
                     f"{r['open_loop_position_error_final_m']:.3g} | {r['closed_loop_position_error_peak_m']:.3g} / "
                     f"{r['closed_loop_position_error_final_m']:.3g} | {r['proportional_position_error_peak_m']:.3g} / "
                     f"{r['proportional_position_error_final_m']:.3g} | {r['conventional_position_error_peak_m']:.3g} |")
    lines += ["", "## The gyros", "", "| gyro | p [rad/s] | omega [rad/s] | detuning [rad/s] | tuned k [N m/rad] | "
              "decay time disp. seed / oscbudget [s] | decay time rate seed / oscbudget [s] |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, g in rep["gyros"].items():
        d, r = g["decay_time_displacement"], g["decay_time_rate"]
        lines.append(f"| {name} | {g['p']:.2f} | {g['omega']:.2f} | {g['detuning_rad_s']:+.2f} | {g['tuned_stiffness']:.3f} | "
                     f"{d['seed_eq12_omega']:.1f} / {d['oscbudget_p']:.1f} | {r['seed_eq12_omega']:.1f} / {r['oscbudget_p']:.1f} |")
    return "\n".join(lines) + "\n"


def paper_context(rep: dict) -> dict:
    """The reproduction for the paper templates (numbers formatted as in every report).

    Parameters
    ----------
    rep : dict
        reproduce()'s result.

    Returns
    -------
    dict
    """
    from oscbudget import __version__
    from oscbudget.report.content import num

    tables = []
    for table, title, unit in (("table2", "Table 2: displacement error (phi_er)max", "rad"),
                               ("table3", "Table 3: rate error (Omega_er)max", "rad/s")):
        tables.append({"title": title, "unit": unit, "rows": [
            {"key": k, "printed": num(r["printed"] * 1e9), "seed": num(r["seed_formula"] * 1e9),
             "rel": f"{r['rel_diff']:+.1%}", "flag": r["flag"], "corrected": num(r["oscbudget"] * 1e9)}
            for k, r in rep[table].items()]})
    claims = [{"claim": c["claim"], "printed": num(c["printed"]), "computed": num(c["computed"]),
               "rel": f"{c['rel_diff']:+.1%}", "flag": c["flag"], "note": c["note"]} for c in rep["claims"]]
    ins = [{"key": k, "seed": num(r["seed_attenuation_estimate_m"]),
            "open": f"{num(r['open_loop_position_error_peak_m'])} / {num(r['open_loop_position_error_final_m'])}",
            "closed": f"{num(r['closed_loop_position_error_peak_m'])} / {num(r['closed_loop_position_error_final_m'])}",
            "proportional": (f"{num(r['proportional_position_error_peak_m'])} / "
                             f"{num(r['proportional_position_error_final_m'])}"),
            "conventional": num(r["conventional_position_error_peak_m"])}
           for k, r in rep["ins"].items()]
    gyros = [{"name": n, "p": f"{g['p']:.2f}", "omega": f"{g['omega']:.2f}", "detuning": f"{g['detuning_rad_s']:+.2f}",
              "k": f"{g['tuned_stiffness']:.3f}",
              "decay_d": f"{g['decay_time_displacement']['seed_eq12_omega']:.1f} / {g['decay_time_displacement']['oscbudget_p']:.1f}",
              "decay_r": f"{g['decay_time_rate']['seed_eq12_omega']:.1f} / {g['decay_time_rate']['oscbudget_p']:.1f}"}
             for n, g in rep["gyros"].items()]
    note = ("Seed formula: Table 2 = m x_c a / (B p^2) (eq. 9 with p for omega); Table 3 = 2 zeta m x_c a / ((B+C-A) p), "
            "eq. (11) with its missing 1/omega restored (as printed it is in 1/s^2). oscbudget: the analytic tier's peak "
            "indicated error for the seed's case, divided by the calibrated scale factor, with detuning, read through "
            "the instrument's demodulator. Every case is run at spin phase 0 (the rotor along the case x axis "
            "at t = 0, psi = omega t, the seed's theta = -phi cos(omega t)); a profile draws the phase per sample, "
            "and the single-axis results depend on it (the step's response is read in the direction the rotor "
            "stands at the step).")
    return {"version": __version__, "flag_pct": f"{FLAG_RTOL:.1%}", "tables": tables, "claims": claims, "ins": ins,
            "gyros": gyros, "formula_note": note}


def _step_figure() -> str:
    from oscbudget.report.figures import step_response

    curves = {}
    for name in GYROS:
        h = simulate(step_profile(name, "displacement", G0, 1.0, 0.0005), SampleSet(index=np.arange(1), values={}),
                     histories=True).histories
        assert h is not None
        curves[name] = (h.t, h.w[0])
    return step_response(curves)


def write_paper(rep: dict, outdir: str | Path, templates: str | Path | None = None) -> None:
    """paper.json, paper.md, and paper.html and paper.pdf from the paper templates.

    Parameters
    ----------
    rep : dict
        reproduce()'s result.
    outdir : str or Path
        Where to write them.
    templates : str or Path, optional
        Templates to use instead of the shipped ones.
    """
    from oscbudget.report import render_pair, write_pair

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (("paper.json", json.dumps(rep, indent=2) + "\n"), ("paper.md", to_markdown(rep))):
        write_atomic(out / name, text)
    fig = _step_figure()
    ctx = paper_context(rep)
    ctx["figure"] = fig
    html, typ = render_pair("paper", ctx, templates)
    write_pair(out, "paper", html, typ, {"step.svg": fig})
