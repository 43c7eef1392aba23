"""The Monte-Carlo budget: profile -> samples -> gyro terms -> Schuler loop -> metrics.

`simulate` runs one block of samples (optionally keeping histories); `run_budget` runs the
whole profile in chunks, so memory stays flat in the number of samples.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numba
import numpy as np

from oscbudget import navigation
from oscbudget.chunks import Chunk
from oscbudget.config.profile import run_problems
from oscbudget.config.schema import Dist, MissionProfile, nominal
from oscbudget.engine.analytic import MODEL_CONVENTIONAL, MODEL_OSCILLOGYRO, N_LIN_MOMENTS, propagate
from oscbudget.engine.ode import LANES, N_STATE_FIXED, integrate, step_for
from oscbudget.errors import NumericalError, Problem, ProfileError
from oscbudget.gyro import loop
from oscbudget.gyro.analytic import conventional_vibration_terms, linear_steady_state, vibration_terms
from oscbudget.gyro.checks import check_gyro_physics
from oscbudget.gyro.demod import DROP, filter_modes
from oscbudget.gyro.params import decay_time, gyro_constants
from oscbudget.ins.schuler import MAX_STEP
from oscbudget.metrics import ENGINE_COLUMNS, engine_metric_names
from oscbudget.mission import mission_arrays, psd_at, random_lines, reading_windows
from oscbudget.navigation import NavBlock, NavPlan
from oscbudget.sampling import SampleSet, draw
from oscbudget.stats import OrderedSum

#: the tiers agree to this fraction of each metric (plus, for the reading and the tilt, the
#: bound of _ripple_bound): both peak searches are good to PEAK_RTOL = 1e-3, the ODE tier's
#: integration to 1e-6; the analytic tier leaves out of its reading what the low-pass
#: passes at less than DROP = 2e-4 of its size
TIER_RTOL = 2e-3
#: the final position error is judged to this fraction of the position error's peak as well
FINAL_RTOL = 1e-5
GYRO_KEYS = ("A", "B", "C", "spin_rate", "mass", "stiffness", "damping_ratio", "x_c", "z_c")
#: samples per chunk: bounds memory (the kernel itself needs O(1) per sample)
CHUNK = 20_000
#: memory for one chunk's histories when the navigation layer runs [bytes]
NAV_CHUNK_BYTES = 400e6


@dataclass(frozen=True)
class Histories:
    """Per-sample histories at the output times t (n_out,): W (n, n_out) complex indicated
    error X - i Y [rad or rad/s]; tilt, velocity, position (n, n_out) [rad, m/s, m]."""

    t: np.ndarray
    w: np.ndarray
    tilt: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    w_moments: np.ndarray | None = None  # (n, n_out - 1, N_LIN_MOMENTS) moments of W per interval


@dataclass(frozen=True)
class BlockResult:
    """metrics per sample; agreement (ODE runs only): per compared metric and sample,
    |ode - analytic| over the tolerance (at most 1 where the tiers agree)."""

    samples: SampleSet
    metrics: dict[str, np.ndarray]
    histories: Histories | None
    conventional: Histories | None
    agreement: dict[str, np.ndarray] | None = None
    nav: NavBlock | None = None


@dataclass(frozen=True)
class BudgetResult:
    """A finished run: its effective profile, inputs and metrics per sample (mappings of
    name -> ndarray (N,), read from the run's chunks when asked for), and chunks: (store,
    its chunks in sample order) for writing the samples a chunk at a time."""

    profile: MissionProfile
    inputs: Mapping[str, np.ndarray]
    metrics: Mapping[str, np.ndarray]
    runtime_s: float
    agreement: Mapping[str, np.ndarray] | None = None
    consistency: dict | None = None
    chunks: tuple | None = None

    @property
    def n(self) -> int:
        return self.profile.run.samples

    def blocks(self) -> Iterator[tuple[dict[str, np.ndarray], dict[str, np.ndarray]]]:
        """(inputs, metrics) of one chunk after the other, in sample order."""
        store, tasks = self.chunks
        for t in tasks:
            c = store.load(*t)
            yield c["in"], c["m"]


def output_times(duration: float, step: float) -> np.ndarray:
    """Output grid: 0, step, 2 step, ... and the mission's end [s]."""
    n = int(np.floor(duration / step + 1e-9))
    t = np.arange(n + 1) * step
    return t if abs(t[-1] - duration) <= 1e-9 * duration else np.append(t, duration)


def _gyro_values(profile: MissionProfile, s: SampleSet) -> dict[str, np.ndarray]:
    values = {k: s.get(getattr(profile.gyro, k)) for k in GYRO_KEYS}
    problems = []
    for key, message, i in check_gyro_physics(values):
        par = getattr(profile.gyro, key)
        line = par.line if isinstance(par, Dist) else None
        problems.append(Problem(f"gyro.{key}", line, f"sample {s.index[i]} violates: {message}"))
    for key in ("spin_rate", "mass", "stiffness"):  # A, B, C > 0 are among the physics checks
        bad = np.nonzero(values[key] <= 0)[0]
        if bad.size:
            par = getattr(profile.gyro, key)
            problems.append(Problem(f"gyro.{key}", par.line if isinstance(par, Dist) else None,
                                    f"sample {s.index[bad[0]]} drew {values[key][bad[0]]:g}, must be > 0; bound the distribution"))
    z = values["damping_ratio"]
    bad = np.nonzero((z <= 0) | (z >= 1))[0]
    if bad.size:
        par = profile.gyro.damping_ratio
        problems.append(Problem("gyro.damping_ratio", par.line if isinstance(par, Dist) else None,
                                f"sample {s.index[bad[0]]} drew {z[bad[0]]:g}, must be in (0, 1)"))
    if problems:
        raise ProfileError(problems, profile.source)
    return values


def servo_bandwidth(profile: MissionProfile) -> float:
    """The platform servo's bandwidth [rad/s]: the profile's, or the default for its nominal
    spin rate (gyro.loop.default_servo_bandwidth)."""
    return profile.ins.servo_bandwidth or loop.default_servo_bandwidth(nominal(profile.gyro.spin_rate))


def _loop_modes(profile: MissionProfile, const, samples: SampleSet) -> loop.LoopModes:
    """The closed loop of every sample, refused where a sample's loop is unstable; with its
    eigenvectors where the ODE tier starts in steady state (loop.steady_state needs them)."""
    vectors = profile.run.model == "ode" and profile.motion.start == "steady"
    modes = loop.loop_modes(const, servo_bandwidth(profile), vectors=vectors)
    bad = loop.unstable(modes)
    if bad.size:
        raise ProfileError([Problem("ins.servo_bandwidth", None, f"the platform loop of sample {samples.index[bad[0]]} "
                                    f"is unstable at {servo_bandwidth(profile):.4g} rad/s: the demodulator's delay "
                                    f"allows about {loop.default_servo_bandwidth(float(const.omega[bad[0]])):.3g} "
                                    "rad/s (a 60 deg phase margin)")], profile.source)
    return modes


def nav_plan(profile: MissionProfile) -> NavPlan:
    """The run's navigation plan (navigation.plan), with the gyro tier for the filter's
    model: the analytic tier (the ODE tier for turn rates) without random vibration, whose
    realisation the filter cannot know."""
    table = profile.motion.table
    tier = "ode" if table is not None and table.has_rates else "analytic"
    quiet = dataclasses.replace(profile, motion=dataclasses.replace(profile.motion, random=()),
                                run=dataclasses.replace(profile.run, model=tier))

    def gyro_run(s: SampleSet) -> tuple[np.ndarray, np.ndarray]:
        b = simulate(quiet, s, histories=True, moments=True, navigate=False)
        return b.histories.w, b.histories.w_moments

    return navigation.plan(profile, output_times(profile.motion.duration, profile.run.output_step), gyro_run)


def simulate(profile: MissionProfile, samples: SampleSet, *, histories: bool = False, moments: bool = False,
             navigate: bool = True, plan: NavPlan | None = None, noise: tuple[bool, bool] = (True, True)) -> BlockResult:
    """Run one block of samples through the gyro tier (analytic, or ODE with the analytic tier
    beside it as a check) and the Schuler loop, and the conventional-gyro contrast; then,
    when the profile asks for it (a two_axis platform, aiding, accelerometer noise), through
    the navigation layer, whose metrics replace the single-axis loop's. `plan` is the run's
    navigation plan (made here when not given); noise switches the navigation truth's
    accelerometer and fix noise (navigation.fly)."""
    navigate = navigate and profile.ins.navigated
    keep_nav = histories
    moments = moments or navigate
    histories = histories or moments  # the navigation layer reads the gyro's histories
    g = _gyro_values(profile, samples)
    mode = profile.gyro.mode
    const = gyro_constants(mode=mode, **g)
    mis = mission_arrays(profile, samples)
    if profile.run.model == "analytic" and np.any(mis.rates):
        raise ProfileError(run_problems(profile), profile.source)
    if profile.ins.closed and np.any(mis.rates):
        raise ProfileError([Problem("ins.platform_loop", None, "the motion's case turn rates need ins.platform_loop: "
                                    "open (a servoed platform is isolated from the vehicle's turns)")], profile.source)
    n = len(samples)
    modes = _loop_modes(profile, const, samples) if profile.ins.closed else None
    cpole, cres = (modes.poles, modes.resid) if modes else (np.zeros((n, 0), np.complex128),) * 2
    vib = profile.motion.vibration
    axes = [v.axis for v in vib]
    amp = [samples.get(v.amplitude) for v in vib]
    nu = [samples.get(v.frequency) for v in vib]
    ph = [samples.get(v.phase) for v in vib]
    if profile.motion.random:  # one realisation per sample, as sine lines for both tiers
        for a, b in zip((axes, amp, nu, ph), random_lines(profile, samples, const.omega), strict=True):
            a.extend(b)
    ra, rw = vibration_terms(axes, amp, nu, ph, const.omega, const.mxB, const.mzB)
    mzH = g["mass"] * g["z_c"] / const.H
    cvc, cvk = conventional_vibration_terms(axes, amp, nu, ph, mzH)

    fp, fr = filter_modes(const.omega)
    step = profile.run.output_step
    n_sub = int(np.ceil(step / MAX_STEP - 1e-12))
    h = step / n_sub
    t_out = output_times(profile.motion.duration, step)
    tilt0 = samples.get(profile.ins.initial_tilt)
    bias = samples.get(profile.ins.accelerometer_bias)
    ins = profile.ins

    def run(model: int, rate_mode: bool, mx, mz, keep: bool):
        nh = t_out.size if keep else 0
        metrics = np.zeros((n, len(ENGINE_COLUMNS)))
        hw = np.zeros((n, nh), np.complex128)
        ht, hv, hs = (np.zeros((n, nh)) for _ in range(3))
        hm = np.zeros((n, t_out.size - 1 if keep and moments else 0, N_LIN_MOMENTS), np.complex128)
        closed = modes is not None and model == MODEL_OSCILLOGYRO
        propagate(model, rate_mode, closed, profile.motion.start == "steady", mis.tp, mis.lev, ra, rw, ra.shape[1],
                  mx, mz, const.lam, const.omega, const.b, 1.0 / const.gain, fp, fr, cpole if closed else cpole[:, :0],
                  cres if closed else cres[:, :0], cvc, cvk,
                  ins.gravity, ins.earth_radius, tilt0, bias, h, n_sub, profile.motion.duration,
                  metrics, hw, ht, hv, hs, hm)
        hist = Histories(t_out, hw, ht, hv, hs, hm if moments else None) if keep else None
        return metrics, hist

    agreement = None
    if profile.run.model == "ode":
        m_og, h_og = _run_ode(profile, g, const, modes, mis, (axes, amp, nu, ph), (ra, rw), (fp, fr),
                              tilt0, bias, t_out, histories, moments)
        if not np.any(mis.rates):  # the judge: the analytic tier on the same samples
            m_an, _ = run(MODEL_OSCILLOGYRO, mode == "rate", const.mxB, const.mzB, False)
            ripple = _ripple_bound(g, const, mis, axes, amp)
            agreement = {}
            # the ripple's floor for the reading and tilt, and what it does integrated once
            # (velocity, g ripple / omega) and twice (position, g ripple / omega^2); with the
            # loop closed the servo turns the reading's ripple into a drift ripple
            # beta |G| ripple / |G_d|, which the platform angle and tilt take divided by omega
            g_w = profile.ins.gravity / const.omega
            if modes is not None:
                rate_ripple = servo_bandwidth(profile) * ripple * np.abs(const.gain / const.gain_d)
                tilt_ripple = rate_ripple / const.omega
                gyro_ripple = rate_ripple if mode == "rate" else tilt_ripple
                floors = (gyro_ripple, tilt_ripple, g_w * tilt_ripple, g_w * tilt_ripple / const.omega,
                          g_w * tilt_ripple / const.omega)
            else:
                floors = (ripple, ripple, g_w * ripple, g_w * ripple / const.omega, g_w * ripple / const.omega)
            # a final value can be near zero by cancellation (a whole Schuler period after a
            # step): it is judged against the trajectory's size too, the ODE tier's position
            # accuracy of 2.2e-6 of its peak with a margin (FINAL_RTOL)
            floors = (*floors[:4], floors[4] + FINAL_RTOL * np.abs(m_an[:, 3]))
            for j, name in enumerate(ENGINE_COLUMNS):
                tol = TIER_RTOL * np.abs(m_an[:, j]) + floors[j] + 1e-300
                agreement[name] = np.abs(m_og[:, j] - m_an[:, j]) / tol
    else:
        m_og, h_og = run(MODEL_OSCILLOGYRO, mode == "rate", const.mxB, const.mzB, histories)
    m_cv, h_cv = run(MODEL_CONVENTIONAL, True, 0.0 * mzH, mzH, histories)
    og = engine_metric_names(first_metric(profile))
    metrics = {
        og[0]: m_og[:, 0],
        "gyro.decay_time": decay_time(const.zeta, const.p),
        **({noise_metric(profile): vibration_noise_rms(profile, const, fp, fr, modes)}
           if profile.motion.random else {}),
        **{name: m_og[:, j] for j, name in enumerate(og) if j},
        **{name: m_cv[:, j] for j, name in enumerate(engine_metric_names("conventional.drift_peak", "conventional"))},
    }
    nav = None
    if navigate:
        nav = navigation.fly(profile, samples, plan or nav_plan(profile), h_og.w, h_og.w_moments, h_cv.w_moments,
                             keep=keep_nav, noise=noise)
        metrics.update(nav.metrics)
    _guard(profile, samples, metrics)
    return BlockResult(samples, metrics, h_og, h_cv, agreement, nav)


def line_mean_square(const, fp, fr, axis: str, nu: np.ndarray, modes: loop.LoopModes | None = None) -> np.ndarray:
    """M(nu): the time-mean |W|^2 of the steady reading of a unit sine vibration along `axis`
    at nu [rad/s] (n, k), per sample and frequency: the analytic tier's terms through the
    low-pass and the scale factor, the squared magnitudes of its components summed. With the
    loop closed (modes), of the platform's drift: each half of the forcing at i nu_h through
    the loop's transfer sum_j rho_j / (i nu_h - lam_j), at i (nu_h - omega), left out where
    the demodulator passes it at less than DROP, as gyro.analytic.closed_loop_piece does."""
    n, k = nu.shape
    rep = np.repeat
    one = np.ones(n * k)
    ra, rw = vibration_terms([axis], [one], [nu.ravel()], [0.0 * one], rep(const.omega, k),
                             rep(const.mxB, k), rep(const.mzB, k))
    if modes is not None:
        ms = np.zeros(n * k)
        poles, resid = rep(modes.poles, k, axis=0), rep(modes.resid, k, axis=0)
        fpk, frk = rep(fp, k, axis=0), rep(fr, k, axis=0)
        w = rep(const.omega, k)
        for r in range(ra.shape[1]):
            for a, nuh in ((0.5 * ra[:, r], rw[:, r]), (0.5 * np.conj(ra[:, r]), -rw[:, r])):
                s = 1j * nuh
                t = np.sum(resid / (s[:, None] - poles), axis=1)
                keep = np.abs(np.sum(frk / ((s - 1j * w)[:, None] - fpk), axis=1)) >= DROP
                ms += np.where(keep, np.abs(t * a) ** 2, 0.0)
        return ms.reshape(n, k)
    _, _, _, ms = linear_steady_state(rep(const.lam, k), rep(const.omega, k), rep(const.b, k), rep(const.K, k),
                                      rep(const.mxB, k), rep(const.mzB, k), np.zeros((1, 6)), np.zeros((1, 4)),
                                      ra, rw, rep(fp, k, axis=0), rep(fr, k, axis=0))
    return ms.reshape(n, k) / np.abs(const.gain)[:, None] ** 2


def vibration_noise_rms(profile: MissionProfile, const, fp, fr, modes: loop.LoopModes | None = None,
                        n_grid: int = 1201) -> np.ndarray:
    """The random vibration's expected RMS of the indicated error, in steady state, per sample,
    from the PSD in closed form (the analytic counterpart of the realisations):

        E|W|^2 = sum over vibrations and reading windows of int 2 S(f) M(f) df,

    M from line_mean_square. Near the resonance (nu = p_d axially; p_d - omega and p_d + omega
    laterally, after the spin's modulation) M is a Lorentzian of half-width zeta p: the
    integral is taken in nu = nu_r + zeta p tan(t), uniform in t, which resolves it with
    n_grid points. With the loop closed (modes) the drift's, whose resonance the servo
    widens to about zeta p + beta."""
    total = np.zeros(const.omega.size)
    t01 = (np.arange(n_grid) + 0.5) / n_grid
    width = -const.lam.real + (servo_bandwidth(profile) if modes is not None else 0.0)
    for rv in profile.motion.random:
        wins = reading_windows(rv, const.omega)
        res = [const.lam.imag] if rv.axis == "z" else [np.abs(const.lam.imag - const.omega), const.lam.imag + const.omega]
        for (lo, hi), nu_r in zip(wins, res, strict=True):
            tlo, thi = np.arctan((lo - nu_r) / width), np.arctan((hi - nu_r) / width)
            tt = tlo[:, None] + (thi - tlo)[:, None] * t01[None, :]
            grid = nu_r[:, None] + width[:, None] * np.tan(tt)
            jac = width[:, None] / np.cos(tt) ** 2 * (thi - tlo)[:, None] / n_grid
            m = line_mean_square(const, fp, fr, rv.axis, grid, modes)
            total += np.sum(2.0 * psd_at(rv, grid) * m * jac, axis=1) / (2.0 * np.pi)
    return np.sqrt(total)


def first_metric(profile: MissionProfile) -> str:
    """The gyro's own metric: the angle error peak (displacement) or rate error peak (rate);
    with the loop closed, of the platform's angle or drift that the gyro gives."""
    return "gyro.angle_error_peak" if profile.gyro.mode == "displacement" else "gyro.rate_error_peak"


def noise_metric(profile: MissionProfile) -> str:
    """The random vibration's RMS metric: of the reading (open loop), of the platform's drift
    (closed loop, where the platform angle a random drift gives is a random walk, with no RMS)."""
    return "gyro.rate_noise_rms" if profile.drift_output else "gyro.angle_noise_rms"


def _ripple_bound(g, const, mis, axes, amp) -> np.ndarray:
    """Bound on what the analytic tier leaves out of the reading (per sample, in the indicated
    quantity's unit): the components the low-pass passes at less than DROP, chiefly the static
    deflection m (x_c a_z + z_c a_lat) / (B p^2) at -omega, twice over (2 theta e^{-i psi})."""
    lev = mis.lev
    az = np.abs(lev[..., 0]).max(axis=1)
    alat = np.hypot(lev[..., 2], lev[..., 4]).max(axis=1)
    for axis, a in zip(axes, amp, strict=True):
        if axis == "z":
            az = az + np.abs(a)
        else:
            alat = alat + np.abs(a)
    theta = g["mass"] * (np.abs(g["x_c"]) * az + np.abs(g["z_c"]) * alat) / (g["B"] * const.p**2)
    return 2.0 * DROP * theta / np.abs(const.gain)


def _run_ode(profile, g, const, modes, mis, vib, vib_terms, filt, tilt0, bias, t_out, keep, moments):
    """The ODE tier: eq. (2), the demodulator and the Schuler loop integrated together (with
    modes, gyro.loop.LoopModes, the platform servo too)."""
    axes, amp, nu, ph = vib
    fp, fr = filt
    n = const.omega.size
    rate_mode = profile.gyro.mode == "rate"
    nf = fp.shape[1]

    def full(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n,)))

    y0 = np.zeros((n, N_STATE_FIXED + 2 * nf))
    y0[:, 4] = tilt0
    if profile.motion.start == "steady" and modes is not None:
        lev0 = mis.lev[:, 0, :] if mis.lev.shape[0] == n else np.repeat(mis.lev[:, 0, :], n, axis=0)
        alpha = np.concatenate([(const.mxB * lev0[:, 0])[:, None],
                                (-const.mzB * (lev0[:, 2] - 1j * lev0[:, 4]))[:, None], vib_terms[0]], axis=1)
        slope = np.concatenate([(const.mxB * lev0[:, 1])[:, None],
                                (-const.mzB * (lev0[:, 3] - 1j * lev0[:, 5]))[:, None], 0 * vib_terms[0]], axis=1)
        freq = np.concatenate([0 * const.omega[:, None], const.omega[:, None], vib_terms[1]], axis=1)
        x = loop.steady_state(modes, alpha, slope, freq)
        y0[:, 0:2] = x[:, 0:2]
        y0[:, 6:] = x[:, 2:]
    elif profile.motion.start == "steady":
        q, z, u, _ = linear_steady_state(const.lam, const.omega, const.b, const.K, const.mxB, const.mzB,
                                      mis.lev[:, 0, :], mis.rates[:, 0, :], *vib_terms, fp, fr)
        y0[:, 0] = 2 * q.real
        y0[:, 1] = 2 * (const.lam * q).real
        y0[:, 6::2] = z.real
        y0[:, 7::2] = z.imag
        if not rate_mode:  # aligned to the mean reading, as in the analytic tier
            y0[:, 4] -= -(u / const.gain).imag
    nv = len(axes)
    vaxis = np.array(["xyz".index(a) for a in axes], dtype=np.int64)
    vamp, vnu, vph = (np.stack(x, axis=1) if nv else np.zeros((n, 0)) for x in (amp, nu, ph))
    h = step_for(const.p, const.omega, vnu, profile.motion.duration)
    nh = t_out.size if keep else 0
    metrics = np.zeros((n, len(ENGINE_COLUMNS)))
    hw = np.zeros((n, nh), np.complex128)
    ht, hv, hs = (np.zeros((n, nh)) for _ in range(3))
    hm = np.zeros((n, t_out.size - 1 if keep and moments else 0, N_LIN_MOMENTS), np.complex128)
    ins = profile.ins
    # blocks of up to LANES samples, small enough that every thread gets one
    lanes = int(min(LANES, 8 * -(-n // (8 * numba.get_num_threads()))))
    integrate(lanes, rate_mode, modes is not None, bool(np.any(mis.rates)), mis.tp, mis.lev, mis.rates, vaxis, vamp,
              vnu, vph,
              full(g["B"]), full(g["C"] - g["A"]), full(g["stiffness"]), full(2 * const.zeta * g["B"] * const.p),
              full(g["mass"] * g["x_c"]), full(g["mass"] * g["z_c"]), full(const.omega), full(const.p),
              full(const.zeta), modes.kappa if modes is not None else 1.0 / const.gain, fp, fr,
              y0, ins.gravity, ins.earth_radius, full(bias), h, t_out, metrics, hw, ht, hv, hs, hm)
    return metrics, (Histories(t_out, hw, ht, hv, hs, hm if moments else None) if keep else None)


def _guard(profile: MissionProfile, samples: SampleSet, metrics: dict[str, np.ndarray]) -> None:
    for name, values in metrics.items():
        bad = np.nonzero(~np.isfinite(values))[0]
        if bad.size:
            k = bad[0]
            drawn = ", ".join(f"{p}={v[k]:.6g}" for p, v in samples.values.items()) or "no dispersed inputs"
            raise NumericalError(f"{name} is not finite for sample {samples.index[k]} ({drawn}); "
                                 "the run is stopped and nothing is written")


def with_overrides(profile: MissionProfile, **run: object) -> MissionProfile:
    """The profile with run-section values replaced (command-line options win)."""
    changes = {k: v for k, v in run.items() if v is not None}
    return dataclasses.replace(profile, run=dataclasses.replace(profile.run, **changes)) if changes else profile


def _run_chunk(shared: tuple, task: tuple[int, int]) -> Chunk:
    """One chunk of sample indices, for any backend: its columns by kind (oscbudget.chunks).
    shared = (profile, navigation plan)."""
    profile, plan = shared
    start, stop = task
    block = simulate(profile, draw(profile, start, stop), plan=plan)
    nav = {}
    if block.nav is not None and block.nav.nees is not None:
        nav = navigation.check_sums(block.nav.nees, block.nav.nse, block.nav.nse_free)
    return {"in": block.samples.values, "m": block.metrics, "ag": block.agreement or {}, "nav": nav}


class Columns(Mapping):
    """Per-sample columns of one kind over a run's chunks, read from its store one column at
    a time, when asked for: a run of any size holds one column, not all of them."""

    def __init__(self, store: object, kind: str, names: list[str], tasks: list[tuple[int, int]]) -> None:
        self._store, self._kind, self._names, self._tasks = store, kind, names, tasks

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._names:
            raise KeyError(name)
        return self._store.column(self._kind, name, self._tasks)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def _physical_memory() -> float:
    """The machine's physical memory [bytes] (or 1e18 where the OS does not say)."""
    import os

    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 1e18


def run_budget(profile: MissionProfile, *, chunk: int = CHUNK, progress: Callable[[int], None] | None = None,
               backend: object | None = None, store: object | None = None, resume: bool = False) -> BudgetResult:
    """Run every sample of the profile, in chunks of sample indices, on a backend of
    oscbudget.execution (in this process by default). The numbers do not depend on the
    backend, its worker count or the chunk size.

    Each finished chunk goes to the store as it comes (oscbudget.chunks: a ChunkStore on
    disk, by default a MemoryStore) and is not kept; with resume the chunks already in the
    store are not computed again. The result reads its columns from the store, so it is
    valid while the store holds the run's chunks."""
    from oscbudget.chunks import MemoryStore
    from oscbudget.execution import InProcess

    t0 = time.perf_counter()
    backend = backend or InProcess()
    store = store if store is not None else MemoryStore()
    n = profile.run.samples
    plan = nav_plan(profile) if profile.ins.navigated else None
    if plan is not None:  # the navigation layer holds histories: chunks sized to NAV_CHUNK_BYTES
        per_sample = plan.t.size * navigation.bytes_per_step(plan)
        memory = _physical_memory()
        if per_sample > 0.5 * memory:  # said before the Monte Carlo, not found by a MemoryError after it
            raise ProfileError([Problem("run.output_step", None, f"one sample's navigation histories need "
                                        f"{per_sample / 1e9:.3g} GB ({plan.t.size} output steps); this machine has "
                                        f"{memory / 1e9:.3g} GB: use a longer run.output_step (up to 60 s)")],
                               profile.source)
        chunk = max(1, min(chunk, int(NAV_CHUNK_BYTES // per_sample)))
    if backend.workers > 1:  # enough chunks to keep every worker busy
        chunk = max(1, min(chunk, -(-n // (4 * backend.workers))))
    chunk = store.begin(profile, chunk, resume)
    tasks = [(start, min(n, start + chunk)) for start in range(0, n, chunk)]
    done = {t for t in tasks if resume and store.has(*t)}
    computed = backend.map(_run_chunk, (profile, plan), [t for t in tasks if t not in done])
    names: dict[str, list[str]] | None = None
    checks: dict[str, OrderedSum] = {}
    for t in tasks:  # in task order, so the consistency sums are taken in sample order
        if t in done:
            r = store.load(*t)
        else:
            r = next(computed)
            store.save(*t, r)
        names = names or {kind: list(cols) for kind, cols in r.items()}
        for k, v in r["nav"].items():
            checks.setdefault(k, OrderedSum()).add(v)
        if progress:
            progress(t[1] - t[0])
    next(computed, None)  # let the backend finish (a process pool shuts down)
    consistency = None
    if plan is not None and plan.design is not None:
        consistency = navigation.consistency(plan, {k: v.total for k, v in checks.items()}, n) if checks \
            else {"assessed": False, "reason": "nothing dispersed is observed by the fixes"}
    return BudgetResult(
        profile=profile,
        inputs=Columns(store, "in", names["in"], tasks),
        metrics=Columns(store, "m", names["m"], tasks),
        runtime_s=time.perf_counter() - t0,
        agreement=Columns(store, "ag", names["ag"], tasks) if names["ag"] else None,
        consistency=consistency,
        chunks=(store, tasks),
    )
