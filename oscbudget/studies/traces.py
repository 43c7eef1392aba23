"""The sample traces a report draws: histories of the first samples, thinned while computing."""

from __future__ import annotations

import numpy as np

from oscbudget.config.schema import MissionProfile
from oscbudget.montecarlo.run import nav_plan, simulate, with_overrides
from oscbudget.montecarlo.tiers import output_times
from oscbudget.navigation.flight import platform_sign
from oscbudget.navigation.plan import bytes_per_step
from oscbudget.sampling import draw

#: samples whose histories a report draws
TRACE_SAMPLES = 100
#: time points kept per trace (evenly strided)
TRACE_POINTS = 1500
#: memory the traces of a navigated run may take while they are computed [bytes]
TRACE_BYTES = 300e6


def traces(profile: MissionProfile) -> dict[str, np.ndarray]:
    """Histories of the first TRACE_SAMPLES samples at no more than about TRACE_POINTS
    times, for the report's figures: the gyro's drift in the standard's sign (output = input +
    drift: the reading open loop, minus the platform's rate closed) with the error terms'
    drift or angle added (their white noise, ARW, aside: it has no value at an instant), the
    single-axis loop's tilt and position, the conventional gyro's position, and with the
    navigation layer the platform's horizontal position error unaided and aided and the filter's horizontal sigma.

    Thinned while computing, so memory does not grow with the mission: without the
    navigation layer the gyro tiers and the single-axis loop are exact at their output times
    whatever the step, so the traces come from a run at `stride` times the output step (its
    times are every stride-th of the run's); the navigation layer draws its noise per output
    step, so there the run's own grid is kept and as many samples are traced as TRACE_BYTES
    holds.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    dict
        Name -> array [SI] (t [s], w [rad or rad/s], tilt [rad], position [m], ...).
    """
    n = min(profile.run.samples, TRACE_SAMPLES)
    t_run = output_times(profile.motion.duration, profile.run.output_step)
    stride = max(1, -(-t_run.size // TRACE_POINTS))
    plan = nav_plan(profile) if profile.navigated else None
    if plan is None:
        coarse = with_overrides(profile, output_step=profile.run.output_step * stride)
        b = simulate(coarse, draw(profile, 0, n), histories=True)
        sl = slice(None)
    else:
        per_sample = t_run.size * (bytes_per_step(plan) + 2 * 8 * plan.design.dim if plan.design else
                                   bytes_per_step(plan) + 8 * plan.model.dim)
        n = max(1, min(n, int(TRACE_BYTES // per_sample)))
        b = simulate(profile, draw(profile, 0, n), histories=True, plan=plan)
        sl = slice(None, None, stride)
    h, hc = b.histories, b.conventional
    assert h is not None and hc is not None  # histories=True
    w = -platform_sign(profile.ins.closed) * h.w[:, sl]
    out = {"t": h.t[sl], "w": w, "tilt": h.tilt[:, sl], "position": h.position[:, sl],
           "conventional_position": hc.position[:, sl]}
    if plan is not None and b.nav is not None and b.nav.histories is not None:
        x, xhat = b.nav.histories["x"], b.nav.histories.get("xhat")
        assert x is not None  # histories=True
        x = x[:, sl]
        e = plan.errors
        if e is not None:  # the error terms' drift (or angle) about each axis, W = X - i Y
            for j, ax in enumerate(e.axes):
                states = [e.const[j], *e.markov[j:j + 1], *e.walk[j:j + 1]] if e.rate_mode else [e.angle[j]]
                term = x[:, :, states].sum(axis=2)
                out["w"] = out["w"] + (term if ax == "x" else -1j * term)
        pos = list(plan.model.pos)
        out["nav_position"] = x[:, :, pos]
        if xhat is not None and plan.cov is not None:
            out["nav_aided_error"] = x[:, :, pos] - xhat[:, sl][:, :, pos]
            P = plan.cov.P[sl]
            out["nav_sigma"] = np.sqrt(sum(P[:, i, i] for i in pos))
    return out
