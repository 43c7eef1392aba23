"""The budget inverted: how tight must the named tolerances be for every limit to hold?

For each tolerance named (a dispersed input of the profile, normal, uniform or a datasheet
``tolerance``), the largest spread, the sd, the half-width of a uniform or the ±tol, such
that every limit passes the gate. The spreads move together on one common scale t <= 0,

    s_i(t) = s_i,now exp(t / w_i),

w_i the tolerance's cost weight (default 1): a tolerance that is dear to tighten (large w)
moves less. Nothing is loosened: a profile whose limits already hold comes back unchanged
(t = 0).

The search draws once at today's spreads and reweights those samples exactly to a trial t:
sample j's weight is the likelihood ratio of the trial spreads to the drawn ones,

    normal (and tolerance), sd s0 -> s1:  w = (s0 / s1) exp(-(x - m)^2 (1/s1^2 - 1/s0^2) / 2)
    uniform, half-width h0 -> h1:          w = h0 / h1 inside |x - m| <= h1, 0 outside

(the product over the named inputs), and a limit's percentile at t is the weighted
percentile (`weighted_quantile`). t is found by bisection. Where the weights' effective
sample size (`effective_samples`) would fall below ESS_FRACTION of the samples, the samples
are drawn again at the t where it reaches that fraction, and the search goes on from there.

The percentile is aimed at the level at which the verification gate passes: a max limit
passes when the upper one-sided bound of its percentile, the order statistic of rank u at
the first look's confidence, lies below the limit; with the limit at level F of the
distribution the count of samples below it is Binomial(N, F), so the gate passes 9 times in
10 (gating.DECIDE_POWER) where P(B >= u) = 0.9 (`pass_level`). The search sets the weighted
quantile at that level, not the percentile itself, to the limit: the margin the gate's
confidence needs, and no more.

Then it verifies: a fresh run of the allocated profile (the text written, read back) with
its own seed, gated with until_decided. Where the gate does not pass, t is tightened by at
least RETRY_STEP (further where that run's own samples, reweighted, say so) and verified
again, at most MAX_VERIFICATIONS times.

Where no allocation can meet a limit, the floor: the run with every named input at its
nominal value (spread 0). A limit the gate fails there cannot be met by tightening the
named tolerances; the floor is named: the deterministic part (every input nominal, every
random source off) where that alone breaks the limit, else the largest row of the floor's
budget table among the inputs not named.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import optimize
from scipy import stats as sps

from oscbudget.analyses.stats import order_bounds
from oscbudget.config import fields as F
from oscbudget.config.schema import Dist, Limit, MissionProfile
from oscbudget.config.units import DIMENSIONS, UnitProblem, to_si
from oscbudget.errors import Problem, ProfileError, RunError

#: the kinds whose spread is scaled and reweighted exactly: the parameter that is the spread
SPREAD = {"normal": "sd", "uniform": "half-width", "tolerance": "tol"}
#: below this fraction of the samples, the reweighted samples' effective size calls for a new draw
ESS_FRACTION = 0.25
#: the tightest trial: every spread at this fraction of today's, to the power 1 / w_i
TIGHTEST = 1e-3
#: the bisection stops when its bracket in t is narrower than this (0.2 % in the spreads)
T_TOLERANCE = 0.002
#: a verification that does not pass tightens t by at least this much (5 % in a spread of weight 1)
RETRY_STEP = 0.05
#: verifications before giving up
MAX_VERIFICATIONS = 4
#: new draws the search may make
MAX_DRAWS = 6
#: the probability with which the first look of the verification should pass
PASS_POWER = 0.9
#: significant digits of a spread written into allocated.yaml (rounded toward zero: never looser)
DIGITS = 3


# ---- the tolerances -------------------------------------------------------------------------

@dataclass(frozen=True)
class Tolerance:
    """A tolerance the allocation may tighten: a budget row (studies.breakdown.contributors)
    of one or more distributions (the two channels of a tilt), each scaled alike.

    key : the row's key (``gyro.x_c``);  label : its name in the budget table;
    dists : its distributions, as today;  weight : its cost weight w [-];  unit : the SI
    unit of its spread."""

    key: str
    label: str
    dists: tuple[Dist, ...]
    weight: float = 1.0
    unit: str = ""

    @property
    def kind(self) -> str:
        """What its spread is: sd, half-width or tol."""
        return SPREAD[self.dists[0].kind]

    @property
    def now(self) -> float:
        """Today's spread [SI]."""
        return spread(self.dists[0])

    @property
    def line(self) -> int:
        return self.dists[0].line


def spread(d: Dist) -> float:
    """A distribution's spread: the sd of a normal, the half-width of a uniform, the tol of a
    tolerance [SI].

    Parameters
    ----------
    d : Dist
        A normal, uniform or tolerance distribution.

    Returns
    -------
    float
        The spread [SI].
    """
    p = d.params
    return {"normal": lambda: p["sd"], "uniform": lambda: 0.5 * (p["high"] - p["low"]),
            "tolerance": lambda: p["tol"]}[d.kind]()


def log_weight(x: np.ndarray, d: Dist, k: float) -> np.ndarray:
    """The log of the density ratio of `d` with its spread times k to `d` itself, at the
    values x drawn from `d` (-inf where the new density is 0).

    Parameters
    ----------
    x : numpy.ndarray
        Values drawn from d [SI].
    d : Dist
        A normal, uniform or tolerance distribution.
    k : float
        The spread's factor, 0 < k [-].

    Returns
    -------
    numpy.ndarray
        Shaped as x [-].
    """
    m = d.nominal()
    if d.kind == "uniform":
        h = 0.5 * (d.params["high"] - d.params["low"])
        return np.where(np.abs(x - m) <= k * h, -math.log(k), -np.inf)
    sd = d.params["sd"] if d.kind == "normal" else d.params["tol"] / d.params["sigma"]
    if sd == 0:
        return np.zeros_like(x, dtype=float)
    z2 = ((x - m) / sd) ** 2
    return -math.log(k) - 0.5 * z2 * (1.0 / k**2 - 1.0)


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The q-quantile of weighted samples: the least value whose cumulative weight, as a
    fraction of the total, reaches q (the weighted empirical distribution's inverse).

    Parameters
    ----------
    values : numpy.ndarray
        (n,) [any unit].
    weights : numpy.ndarray
        (n,) non-negative, not all zero [-].
    q : float
        0 <= q <= 1 [-].

    Returns
    -------
    float
        In the unit of values.
    """
    order = np.argsort(values, kind="stable")
    v, w = np.asarray(values, dtype=float)[order], np.asarray(weights, dtype=float)[order]
    c = np.cumsum(w)
    j = int(np.searchsorted(c, q * c[-1], side="left"))
    return float(v[min(j, v.size - 1)])


def effective_samples(weights: np.ndarray) -> float:
    """Kish's effective sample size of weighted samples, (sum w)^2 / sum w^2.

    Parameters
    ----------
    weights : numpy.ndarray
        The samples' weights, non-negative [-].

    Returns
    -------
    float
        The effective number of samples [-].
    """
    w = np.asarray(weights, dtype=float)
    s2 = float(np.sum(w * w))
    return float(np.sum(w)) ** 2 / s2 if s2 > 0 else 0.0


def factors(tolerances: Sequence[Tolerance], t: float) -> dict[str, float]:
    """Each tolerance's spread factor at the common scale t: exp(t / w_i).

    Parameters
    ----------
    tolerances : sequence of Tolerance
        The tolerances, each with its cost weight w_i.
    t : float
        The common scale, t <= 0 [-].

    Returns
    -------
    dict
        Key -> factor [-].
    """
    return {tol.key: math.exp(t / tol.weight) for tol in tolerances}


def pass_level(n: int, percentile: float, confidence: float, upper: bool = True) -> float:
    """The level F of the distribution at which a limit on a percentile passes the gate
    with probability PASS_POWER on n samples at the confidence: for a max limit (upper), the
    F with P(Binomial(n, F) >= u) = PASS_POWER, u the rank of the percentile's upper bound
    (analyses.stats.order_bounds); for a min limit the mirror, from the lower bound's rank.

    Parameters
    ----------
    n : int
        The verification's samples at its first look [-].
    percentile : float
        The limit's percentile, 0 to 100 [-].
    confidence : float
        The confidence the first look judges at [-].
    upper : bool
        A max limit (True) or a min limit.

    Returns
    -------
    float
        The level, 0 to 1 [-]; 1 (or 0) where n samples give no bound at all.
    """
    p = percentile / 100.0
    lo, hi = order_bounds(n, p, confidence)
    if upper:
        if hi is None:
            return 1.0
        return float(optimize.brentq(lambda f: sps.binom.sf(hi - 1, n, f) - PASS_POWER, p, 1.0, xtol=1e-9))
    if lo is None:
        return 0.0
    return float(optimize.brentq(lambda f: sps.binom.cdf(lo - 1, n, f) - PASS_POWER, 0.0, p, xtol=1e-9))


@dataclass(frozen=True)
class Target:
    """A limit as the search aims at it: the metric's quantile at `level` inside max / min."""

    metric: str
    level_max: float | None
    level_min: float | None
    max: float | None
    min: float | None


def shortfall(metrics: Mapping[str, np.ndarray], weights: np.ndarray, targets: Sequence[Target]) -> float:
    """How far the worst target is outside its limit, as a fraction of the limit (<= 0:
    every target met), on the weighted samples.

    Parameters
    ----------
    metrics : mapping of str to numpy.ndarray
        Each metric over the samples [SI].
    weights : numpy.ndarray
        The samples' weights [-].
    targets : sequence of Target
        The limits.

    Returns
    -------
    float
        [-].
    """
    worst = -math.inf
    for tg in targets:
        v = np.asarray(metrics[tg.metric], dtype=float)
        if tg.max is not None and tg.level_max is not None:
            worst = max(worst, (weighted_quantile(v, weights, tg.level_max) - tg.max) / _scale(tg.max))
        if tg.min is not None and tg.level_min is not None:
            worst = max(worst, (tg.min - weighted_quantile(v, weights, tg.level_min)) / _scale(tg.min))
    return worst


def _scale(x: float) -> float:
    return abs(x) if x != 0 else 1.0


@dataclass(frozen=True)
class Draw:
    """Samples to reweight: each named distribution's drawn values by its path, the metrics,
    and the spreads' factors (against today's) they were drawn at."""

    inputs: Mapping[str, np.ndarray]
    metrics: Mapping[str, np.ndarray]
    at: Mapping[str, float]

    @property
    def n(self) -> int:
        return int(next(iter(self.metrics.values())).size)


def weights(draw: Draw, tolerances: Sequence[Tolerance], t: float) -> np.ndarray:
    """The samples' weights at the common scale t (a likelihood ratio, normalised to a mean
    of 1 over the samples where it is not all 0), from the factors they were drawn at.

    Parameters
    ----------
    draw : Draw
        The samples.
    tolerances : sequence of Tolerance
        The named tolerances (today's distributions).
    t : float
        The common scale, t <= the draw's own [-].

    Returns
    -------
    numpy.ndarray
        (n,) [-].
    """
    logw = np.zeros(draw.n)
    want = factors(tolerances, t)
    for tol in tolerances:
        k_drawn = draw.at[tol.key]
        for d in tol.dists:
            drawn = _scaled(d, k_drawn)
            logw += log_weight(np.asarray(draw.inputs[d.path], dtype=float), drawn, want[tol.key] / k_drawn)
    top = np.max(logw)
    return np.exp(logw - top) if np.isfinite(top) else np.zeros(draw.n)


def _scaled(d: Dist, k: float) -> Dist:
    """d with its spread times k about its centre."""
    p = dict(d.params)
    if d.kind == "uniform":
        m, h = d.nominal(), 0.5 * (p["high"] - p["low"])
        p["low"], p["high"] = m - k * h, m + k * h
    else:
        p["sd" if d.kind == "normal" else "tol"] *= k
    return Dist(d.kind, p, d.path, d.line)


@dataclass(frozen=True)
class Found:
    """What one search over a draw found: t (the answer, or the next draw's), the
    reweighted estimate's shortfall there, the effective samples, and why it stopped:
    ``met`` (t meets the targets), ``draw`` (draw again at t: the weights thin out before
    the targets are met) or ``none`` (not met at the tightest trial)."""

    t: float
    shortfall: float
    ess: float
    why: str


def search(draw: Draw, tolerances: Sequence[Tolerance], targets: Sequence[Target], t_drawn: float,
           t_tightest: float) -> Found:
    """The largest t <= t_drawn at which the draw, reweighted, meets every target, by
    bisection; or the t at which its effective samples reach ESS_FRACTION, to draw again.

    Parameters
    ----------
    draw : Draw
        Samples drawn at t_drawn.
    tolerances : sequence of Tolerance
        The named tolerances.
    targets : sequence of Target
        The limits.
    t_drawn : float
        The common scale the draw was made at [-].
    t_tightest : float
        The tightest t tried [-].

    Returns
    -------
    Found
        t, the shortfall and effective samples there, and why the search stopped.
    """
    floor = ESS_FRACTION * draw.n

    def at(t: float) -> tuple[float, float]:
        w = weights(draw, tolerances, t)
        ess = effective_samples(w)
        return (shortfall(draw.metrics, w, targets) if ess > 0 else math.inf), ess

    short, ess = at(t_drawn)
    if short <= 0:
        return Found(t_drawn, short, ess, "met")
    lo = t_tightest  # the bracket's tight end; the loose end hi is not met
    hi = t_drawn
    ok_lo, ess_lo = at(lo)
    if ess_lo < floor:  # the weights thin out before the tightest trial: where they reach the floor
        a, b = lo, hi  # the effective samples below the floor at a, not at b
        while b - a > T_TOLERANCE:
            m = 0.5 * (a + b)
            a, b = (m, b) if at(m)[1] < floor else (a, m)
        short_b, ess_b = at(b)
        if short_b > 0:
            return Found(b, short_b, ess_b, "draw")
        lo, ok_lo, ess_lo = b, short_b, ess_b
    if ok_lo > 0:
        return Found(lo, ok_lo, ess_lo, "none")
    while hi - lo > T_TOLERANCE:
        m = 0.5 * (lo + hi)
        lo, hi = (m, hi) if at(m)[0] <= 0 else (lo, m)
    short, ess = at(lo)
    return Found(lo, short, ess, "met")


# ---- the profile's text ---------------------------------------------------------------------

def dispersed_nodes(text: str) -> dict[str, yaml.MappingNode]:
    """Every distribution mapping (a mapping with a ``dist`` key) of a profile's YAML text,
    by its key path as the profile's reader writes it (``gyro.x_c``, ``motion.segments[1].a_z``).

    Parameters
    ----------
    text : str
        The profile's YAML.

    Returns
    -------
    dict
        Key path -> its YAML mapping node (whose marks locate it in the text).
    """
    out: dict[str, yaml.MappingNode] = {}

    def walk(node: yaml.Node, path: str) -> None:
        if isinstance(node, yaml.MappingNode):
            keys = {k.value: v for k, v in node.value if isinstance(k, yaml.ScalarNode)}
            if "dist" in keys:
                out[path] = node
                return
            for k, v in node.value:
                walk(v, f"{path}.{k.value}" if path else str(k.value))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                walk(v, f"{path}[{i}]")

    root = yaml.compose(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    if root is not None:
        walk(root, "")
    return out


def node_of(path: str, nodes: Mapping[str, yaml.MappingNode]) -> yaml.MappingNode | None:
    """The YAML mapping a distribution comes from: its own path, or the longest one its path
    extends (``ins.initial_tilt.east_channel``, a gyro error's ``.x``); None where the profile
    does not write it (the default spin phase)."""
    best = None
    for p in nodes:
        if (path == p or path.startswith(p + ".")) and (best is None or len(p) > len(best)):
            best = p
    return nodes[best] if best is not None else None


def dimension(path: str) -> str | None:
    """The dimension (config.units) of the profile key at a key path, list indices and
    channel suffixes aside; None where it is not found."""
    parts = [re.sub(r"\[\d+\]$", "", p) for p in path.split(".")]
    keys: tuple[F.Key, ...] = F.ROOT
    kind = None
    for name in parts:
        k = next((k for k in keys if k.name == name), None)
        if k is None:
            break
        kind, keys = k.kind, k.items
    return kind if kind in DIMENSIONS else None


def unit_of(path: str) -> str:
    """The SI unit of the profile key at a key path ('' where it has none)."""
    dim = dimension(path)
    unit = DIMENSIONS[dim][1] if dim else ""
    return "" if unit == "-" else unit


def rounded(x: float, digits: int = DIGITS) -> float:
    """x to `digits` significant digits, toward zero (a spread written never exceeds the one
    found)."""
    if x == 0 or not math.isfinite(x):
        return x
    q = 10.0 ** (math.floor(math.log10(abs(x))) - digits + 1)
    n = x / q
    r = math.trunc(n + math.copysign(1e-9 * abs(n), n)) * q  # 10.7 held as 10.6999999... is 10.7
    return float(f"{r:.{digits - 1}e}")


_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S.*?)?\s*$")


def written(value_si: float, node: yaml.ScalarNode, path: str, digits: int, down: bool = False) -> str:
    """A value as the profile wrote the one it replaces: in the unit of node's text where
    that is a number and a unit (``0.62 um``), else a bare SI number (which every field
    takes); the text's quotes kept. down: rounded toward zero to `digits` in that unit."""
    m = _NUMBER_UNIT.match(node.value) if node.tag.endswith(":str") or node.style else None
    if m and m.group(2):
        per = _unit_size(m.group(2), path)
        x = value_si / per
        out = f"{_number(rounded(x, digits) if down else x, digits)} {m.group(2)}"
        return f"{node.style}{out}{node.style}" if node.style in ("'", '"') else out
    return _number(rounded(value_si, digits) if down else value_si, digits)


def _unit_size(unit: str, path: str) -> float:
    """One of a unit the profile wrote, in SI: in the key's dimension, else in the first
    dimension that reads it (a key of several kinds: a vibration's amplitude is a specific
    force, an angle or an angular rate). Never a bare number in its place, which the reader
    would take for another kind (an angle amplitude in SI would become a specific force)."""
    dim = dimension(path)
    for d in ([dim] if dim else []) + [d for d in DIMENSIONS if d not in (dim, "percentile", "fraction")]:
        try:
            per = to_si(f"1 {unit}", d)
        except UnitProblem:
            continue
        if per > 0:
            return per
    raise RunError(f"{path}: cannot write a spread in its unit {unit!r}; write the distribution's values in one "
                   "unit oscbudget reads (as '3 um')")


def _number(x: float, digits: int) -> str:
    """x to `digits` significant digits, as YAML reads a float (a mantissa with a point:
    PyYAML takes a bare 1e-05 for text)."""
    text = f"{x:.{digits}g}"
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}.0e{exponent}" if e and "." not in mantissa else text


def rewrite(text: str, changes: Mapping[str, Dist], header: str = "") -> str:
    """The profile's text with each changed distribution's spread written in place (its sd
    or tol to DIGITS in the text's unit, rounded toward zero; a uniform's low and high to 10
    digits), every other character as it was (comments, order, layout), and a header of
    comment lines first.

    Parameters
    ----------
    text : str
        The profile's YAML.
    changes : mapping of str to Dist
        Key path -> the distribution to write (the kind it has in the text).
    header : str
        Comment lines to put first (each starting with '#').

    Returns
    -------
    str
        The new text.
    """
    nodes = dispersed_nodes(text)
    edits: dict[int, tuple[int, str]] = {}  # start index -> (end index, new text)
    for path, d in changes.items():
        node = node_of(path, nodes)
        if node is None:
            continue
        scalars = {k.value: v for k, v in node.value if isinstance(k, yaml.ScalarNode) and isinstance(v, yaml.ScalarNode)}
        if d.kind == "uniform":
            put = {"low": d.params["low"], "high": d.params["high"]}
            digits = 10  # the centre kept, to far more digits than the half-width's own
        else:
            put = {"sd" if d.kind == "normal" else "tol": d.params["sd" if d.kind == "normal" else "tol"]}
            digits = DIGITS
        for name, value in put.items():
            s = scalars[name]
            edits[s.start_mark.index] = (s.end_mark.index, written(value, s, path, digits, d.kind != "uniform"))
    out, at = [], 0
    for start in sorted(edits):
        end, new = edits[start]
        out += [text[at:start], new]
        at = end
    out.append(text[at:])
    body = "".join(out)
    return (header if not header or header.endswith("\n") else header + "\n") + body


def at_scale(tolerances: Sequence[Tolerance], t: float, zero: bool = False) -> dict[str, Dist]:
    """The distributions of the named tolerances at the common scale t, a uniform's
    half-width rounded to DIGITS toward zero (an sd or a tol is rounded as `rewrite` writes
    it, in its unit); zero: each spread 0, the floor (a uniform's half-width there is 1e-6
    of its own, the reader taking no empty interval).

    Parameters
    ----------
    tolerances : sequence of Tolerance
        The named tolerances, as today.
    t : float
        The common scale [-].
    zero : bool
        The floor's distributions instead.

    Returns
    -------
    dict
        Key path -> Dist.
    """
    k = factors(tolerances, t)
    out = {}
    for tol in tolerances:
        for d in tol.dists:
            s = spread(d)
            if zero:
                new = 1e-6 * s if d.kind == "uniform" else 0.0
            else:  # a uniform's half-width rounded here, its low and high then written about the centre
                new = rounded(s * k[tol.key]) if d.kind == "uniform" else s * k[tol.key]
            out[d.path] = _scaled(d, new / s if s > 0 else 1.0)
    return out


def as_written(text: str, d: Dist, value: float) -> str:
    """A spread of d as the profile's text writes d's spread (its sd, tol, or a uniform's
    high), 4 significant digits: ``50 ug``, ``2.0e-05``.

    Parameters
    ----------
    text : str
        The profile's YAML.
    d : Dist
        The distribution.
    value : float
        The spread [SI].

    Returns
    -------
    str
        The spread with the profile's unit.
    """
    node = node_of(d.path, dispersed_nodes(text))
    name = {"normal": "sd", "tolerance": "tol", "uniform": "high"}[d.kind]
    scalar = next((v for k, v in node.value if k.value == name), None) if node is not None else None
    if not isinstance(scalar, yaml.ScalarNode):
        return _number(value, 4)
    return written(value, scalar, d.path, 4).strip("'\"")


def header_lines(text: str, tolerances: Sequence[Tolerance], allowed: Mapping[str, Dist] | None, note: str) -> str:
    """allocated.yaml's header: what changed, each spread from today's to the allowed one, in
    the profile's units."""
    lines = ["# oscbudget allocate: " + note]
    for tol in tolerances:
        d = tol.dists[0]
        new = spread(allowed[d.path]) if allowed else tol.now
        if new != tol.now:
            lines.append(f"#   {tol.key} {tol.kind}: {as_written(text, d, tol.now)} -> {as_written(text, d, new)} "
                         f"(x {new / tol.now:.3g}, line {tol.line} of the profile)")
    lines.append("#")
    return "\n".join(lines) + "\n"


# ---- what is named -------------------------------------------------------------------------

def tolerances(profile: MissionProfile, vary: Sequence[str] = (), cost: Mapping[str, float] | None = None
               ) -> tuple[list[Tolerance], list[str]]:
    """The tolerances the allocation tightens: those named by vary (default every dispersed
    input the profile writes whose kind can be scaled), each with its cost weight.

    Parameters
    ----------
    profile : MissionProfile
        The profile.
    vary : sequence of str
        Budget-row keys (``gyro.x_c``); empty: every one that can be.
    cost : mapping of str to float, optional
        Key -> cost weight w > 0 (default 1 each).

    Returns
    -------
    tolerances : list of Tolerance
        The tolerances to tighten.
    skipped : list of str
        What was left out of the default and why (one line each).

    Raises
    ------
    ProfileError
        A key that is not a dispersed input, a kind that cannot be scaled, a bad weight.
    """
    from oscbudget.studies.breakdown import contributors

    cost = dict(cost or {})
    nodes = dispersed_nodes(profile.text)
    rows = {c.key: c for c in contributors(profile) if c.source is None}
    by_path = {d.path: d for d in profile.dispersed()}
    listed = ", ".join(rows) or "none"
    problems: list[Problem] = []
    for key in [*vary, *cost]:
        if key not in rows:
            problems.append(Problem(key, None, f"not a dispersed input of {profile.source}; expected one of: {listed}"))
    for key, w in cost.items():
        if not (isinstance(w, int | float) and math.isfinite(w) and w > 0):
            problems.append(Problem(key, None, f"a cost weight is a number above 0, got {w!r}"))
    if problems:
        raise ProfileError(problems, source="allocate")
    out, skipped = [], []
    for key in (vary or list(rows)):
        c = rows[key]
        dists = tuple(by_path[p] for p in c.paths)
        kinds = {d.kind for d in dists}
        missing = [d.path for d in dists if node_of(d.path, nodes) is None]
        zero = [d.path for d in dists if d.kind in SPREAD and spread(d) == 0]
        phase = any(d.path.endswith("phase") for d in dists)
        why = ("it is a phase, where a turn or a line stands at t = 0, not a tolerance to tighten" if phase
               else f"its kind {'/'.join(sorted(kinds))} has no spread to scale (expected normal, uniform or tolerance)"
               if not kinds <= set(SPREAD) else "it is not written in the profile" if missing
               else "its spread is 0 already" if zero else None)
        if why and vary:
            problems.append(Problem(key, dists[0].line or None, why))
        elif why:
            skipped.append(f"{key}: {why}; it keeps its spread")
        else:
            out.append(Tolerance(key, c.label, dists, float(cost.get(key, 1.0)), unit_of(dists[0].path)))
    if problems:
        raise ProfileError(problems, source="allocate")
    return out, skipped


#: a tolerance whose budget-table share of every limited metric's variance is below this reaches none
SHARE_FLOOR = 1e-3


def reaching(named: Sequence[Tolerance], budget: Mapping[str, Any], limits: Sequence[Limit]
             ) -> tuple[list[Tolerance], list[str]]:
    """The tolerances that reach a limited metric: whose row of the budget table (the run at
    today's spreads, one at a time) holds SHARE_FLOOR or more of its variance. Tightening
    the others would cost and change nothing; they keep their spreads. All are kept where a
    limited metric is not in the table.

    Parameters
    ----------
    named : sequence of Tolerance
        The tolerances.
    budget : mapping
        The budget table (studies.breakdown.budget_table).
    limits : sequence of Limit
        The limits.

    Returns
    -------
    kept : list of Tolerance
        Those that reach a limited metric.
    dropped : list of str
        One line per tolerance left out, and why.
    """
    metrics = sorted({lim.metric for lim in limits})
    if not set(metrics) <= set(budget.get("metrics", ())):
        return list(named), []
    share = {r["key"]: max(r["share"][m] for m in metrics) for r in budget["rows"]}
    kept = [t for t in named if share.get(t.key, 1.0) >= SHARE_FLOOR]
    dropped = [f"{t.key}: {share[t.key]:.2%} of the variance of {', '.join(metrics)} in the budget table (below "
               f"{SHARE_FLOOR:.1%}): tightening it would change nothing; it keeps its spread"
               for t in named if t not in kept]
    return kept, dropped


def targets(limits: Sequence[Limit], n: int, first_look: Sequence[float]) -> list[Target]:
    """The limits as the search aims at them, for a verification of n samples whose first
    look judges each limit at its confidence in first_look (its share of 1 - confidence:
    gating.spending and gating.spent).

    Parameters
    ----------
    limits : sequence of Limit
        The limits, on percentiles.
    n : int
        The verification's first look's samples [-].
    first_look : sequence of float
        Each limit's confidence at that look [-].

    Returns
    -------
    list of Target
        One per limit.

    Raises
    ------
    RunError
        A limit on a statistic that is not a percentile (drms, twice_drms, cep_rate).
    """
    out = []
    for lim, c in zip(limits, first_look, strict=True):
        if lim.percentile is None:
            raise RunError(f"{lim.metric} {lim.statistic} (line {lim.line}): allocate meets limits on percentiles "
                           "(cep50 and cep95 included); give the limit as a percentile")
        out.append(Target(lim.metric, pass_level(n, lim.percentile, c, True) if lim.max is not None else None,
                          pass_level(n, lim.percentile, c, False) if lim.min is not None else None, lim.max, lim.min))
    return out


# ---- the allocation --------------------------------------------------------------------------

#: runner(profile, stage, seed, gated) -> (run, verdict): the stage's run (api.Run) and its gate
Runner = Callable[[MissionProfile, str, int, bool], tuple[Any, Any]]


@dataclass
class Allocation:
    """What `allocate` found (oscbudget.api.allocate returns it).

    Attributes
    ----------
    profile : MissionProfile
        The profile as given.
    status : str
        ``allocated`` (verified), ``unchanged`` (the limits hold today), ``floor`` (no
        allocation can meet a limit) or ``unverified`` (no verification passed).
    tolerances : list of Tolerance
        The named tolerances, today's.
    allowed : dict or None
        Key path -> the allowed distribution (None for a floor).
    text : str or None
        allocated.yaml's text (None for a floor).
    limits : list of dict
        Each limit with its estimate before and after.
    iterations : list of dict
        Each search, draw and verification, in order.
    verification : dict or None
        The last verification: its verdict, samples, seed and estimates.
    floor : dict or None
        What sets the floor, and by how much, where no allocation can meet a limit.
    skipped : list of str
        The dispersed inputs left out of the default, and why.
    limits_source : str
        Where the limits came from (the profile or a limits file).
    """

    profile: MissionProfile
    status: str
    tolerances: list[Tolerance]
    allowed: dict[str, Dist] | None
    text: str | None
    limits: list[dict]
    iterations: list[dict]
    verification: dict | None
    floor: dict | None = None
    skipped: list[str] = field(default_factory=list)
    limits_source: str = ""

    @property
    def exit_code(self) -> int:
        """0 allocated or unchanged; 3 the floor (no allocation can meet a limit); the last
        verification's gate code (1 fail, 3 inconclusive) where none passed."""
        if self.status in ("allocated", "unchanged"):
            return 0
        if self.status == "floor":
            return 3
        return 1 if (self.verification or {}).get("verdict") == "fail" else 3

    def write(self, outdir: str | Path, templates: str | Path | None = None) -> list[Path]:
        """Write allocation.json, allocated.yaml (none for a floor) and report.html /
        report.pdf into outdir (oscbudget.report.allocate.write_allocation).

        Parameters
        ----------
        outdir : str or Path
            The folder: new, empty, or an earlier allocation's.
        templates : str or Path, optional
            A folder with allocate.html.j2 and allocate.typ.j2 instead of the shipped ones.

        Returns
        -------
        list of Path
            The files written.
        """
        from oscbudget.report.allocate import write_allocation

        return write_allocation(self, outdir, templates)

    def inputs(self) -> dict[str, dict]:
        """allocation.json's inputs: per tolerance key, today's spread, the allowed one, the unit.

        Returns
        -------
        dict
            Key -> {now, allowed, unit, spread, ratio, cost, line, label, as_written} [SI].
        """
        out = {}
        for tol in self.tolerances:
            allowed = spread(self.allowed[tol.dists[0].path]) if self.allowed else None
            d = tol.dists[0]
            out[tol.key] = {"now": tol.now, "allowed": allowed, "unit": tol.unit, "spread": tol.kind,
                            "ratio": allowed / tol.now if allowed is not None else None, "cost": tol.weight,
                            "line": tol.line, "label": tol.label,
                            "as_written": {"now": as_written(self.profile.text, d, tol.now),
                                           "allowed": None if allowed is None else
                                           as_written(self.profile.text, d, allowed)}}
        return out

    def as_dict(self) -> dict:
        """The content of allocation.json.

        Returns
        -------
        dict
            status, profile, limits_source, inputs, limits, iterations, verification, floor,
            skipped, rule [SI].
        """
        from oscbudget import __version__

        return {"oscbudget_version": __version__, "status": self.status,
                "profile": {"name": self.profile.name, "source": self.profile.source, "sha256": self.profile.sha256},
                "limits_source": self.limits_source, "inputs": self.inputs(), "limits": self.limits,
                "iterations": self.iterations, "verification": self.verification, "floor": self.floor,
                "skipped": self.skipped, "rule": RULE}

    def table(self) -> str:
        """The allocation as plain text: each tolerance now and allowed, each limit before and after.

        Returns
        -------
        str
            Two tables, one row a line, the spreads in the profile's units.
        """
        head = f"{'tolerance':34s} {'spread':10s} {'now':>12s} {'allowed':>12s} {'ratio':>7s} {'cost':>5s}"
        lines = [head, "-" * len(head)]
        for key, e in self.inputs().items():
            a = e["as_written"]["allowed"] or "-"
            r = "-" if e["ratio"] is None else f"{e['ratio']:.3g}"
            lines.append(f"{key:34s} {e['spread']:10s} {e['as_written']['now']:>12s} {a:>12s} {r:>7s} {e['cost']:5.3g}")
        lines.append("")
        head = f"{'limit':44s} {'before':>11s} {'after':>11s}  verdict"
        lines += [head, "-" * len(head)]
        for lim in self.limits:
            after = lim.get("after") or {}
            a = "-" if after.get("estimate") is None else f"{after['estimate']:.4g}"
            lines.append(f"{lim['metric'] + ' ' + lim['spec'] + ' ' + lim['unit']:44s} {lim['before']['estimate']:11.4g} {a:>11s}  "
                         f"{after.get('verdict', lim['before']['verdict'])}")
        return "\n".join(lines)

    def message(self) -> str:
        """What the allocation came to, in a line.

        Returns
        -------
        str
            The status and the verification's seed and samples, or what sets the floor.
        """
        v = self.verification or {}
        if self.status == "unchanged":
            return (f"the limits already hold at today's spreads ({v.get('samples')} samples, seed {v.get('seed')}): "
                    "nothing changed")
        if self.status == "allocated":
            return (f"allocated: verified by a fresh run of {v['samples']} samples, seed {v['seed']}: PASS "
                    f"({len([i for i in self.iterations if i['stage'] == 'verify'])} verification(s))")
        if self.status == "floor":
            assert self.floor is not None
            return self.floor["message"]
        return (f"not verified: {MAX_VERIFICATIONS} verifications, the last {v.get('verdict', '?').upper()} "
                f"({v.get('samples')} samples, seed {v.get('seed')}); see allocation.json's iterations")


RULE = (f"spreads s_i = s_i,now exp(t / w_i), one common t <= 0, w_i the cost weight; t by bisection on today's "
        f"samples reweighted exactly (likelihood ratio), drawn again where their effective size falls below "
        f"{ESS_FRACTION:g} of the samples; each limit's quantile aimed at the level at which the verification's "
        f"first look passes {PASS_POWER:.0%} of the time; verified by a fresh run gated until decided, seed + k for "
        f"verification k; a verification that does not pass tightens t by at least {RETRY_STEP:g}, at most "
        f"{MAX_VERIFICATIONS} verifications; spreads written to {DIGITS} significant digits, rounded down")


def _limit_entries(limits: Sequence[Limit], verdicts: Sequence[Any]) -> list[dict]:
    out = []
    for lim, v in zip(limits, verdicts, strict=True):
        out.append({"metric": lim.metric, "percentile": lim.percentile, "statistic": lim.statistic, "max": lim.max,
                    "min": lim.min, "confidence": lim.confidence, "line": lim.line, "unit": v.unit, "spec": v.spec,
                    "before": _judged(v)})
    return out


def _judged(v: Any) -> dict:
    return {"estimate": v.estimate, "lower": v.lower, "upper": v.upper, "verdict": v.verdict, "samples": v.samples,
            "confidence": v.confidence}


def _draw(run: Any, tolerances: Sequence[Tolerance], at: Mapping[str, float]) -> Draw:
    table = run.samples
    inputs = {d.path: table[f"input.{d.path}"].to_numpy(dtype=float) for tol in tolerances for d in tol.dists}
    return Draw(inputs, {k: np.asarray(v, dtype=float) for k, v in run.metrics.items()}, dict(at))


def _verification(verdict: Any, run: Any, seed: int) -> dict:
    return {"verdict": verdict.verdict, "samples": run.profile.run.samples, "seed": seed,
            "estimates": {v.metric: v.estimate for v in verdict.limits},
            "limits": [{"metric": v.metric, "spec": v.spec, "unit": v.unit, **_judged(v), "margin": v.margin,
                        "message": v.message()} for v in verdict.limits]}


def allocate(profile: MissionProfile, limits: Sequence[Limit], named: Sequence[Tolerance], runner: Runner, *,  # noqa: C901, PLR0913  (the allocation's steps in their order, today, floor, search, verifications, each a few lines; its settings by keyword)
             first_look: Sequence[float], by_default: bool = False, skipped: Sequence[str] = (), limits_source: str = "",
             say: Callable[[str], None] = lambda _: None) -> Allocation:
    """The allocation (the module's rule), its runs made by runner.

    Parameters
    ----------
    profile : MissionProfile
        The profile, as read from its file (its text is rewritten).
    limits : sequence of Limit
        The limits to meet (percentiles).
    named : sequence of Tolerance
        The tolerances to tighten (`tolerances`).
    runner : callable
        ``runner(profile, stage, seed, gated) -> (run, verdict)``: the stage's run (an
        oscbudget.api.Run; gated: grown until decided) and its gate verdict.
    first_look : sequence of float
        The confidence the verification's first look judges each limit at (its share of
        1 - confidence) [-].
    by_default : bool
        Whether named is every input that can be scaled (none was asked for): those that do not
        reach a limited metric (`reaching`) keep their spreads.
    skipped : sequence of str
        The inputs left out of the default, for the record.
    limits_source : str
        Where the limits come from, for the record.
    say : callable
        Called with a line as each stage begins.

    Returns
    -------
    Allocation
        What it found, and how.
    """
    import dataclasses

    from oscbudget.config.profile import load_profile

    seed = profile.run.seed
    n = profile.run.samples
    record: dict[str, Any] = {"skipped": list(skipped), "limits_source": limits_source}

    def load(text: str) -> MissionProfile:  # read back as the reader reads a file; the run as asked
        return dataclasses.replace(load_profile(profile.source, text=text), run=profile.run)

    def profile_at(t: float) -> MissionProfile:
        return load(rewrite(profile.text, at_scale(named, t)))

    say(f"allocate: the run at today's spreads ({n} samples, seed {seed}), gated until decided")
    run0, v0 = runner(profile, "today", seed, True)
    entries = _limit_entries(limits, v0.limits)
    iterations: list[dict] = [{"stage": "today", "t": 0.0, "samples": run0.profile.run.samples, "seed": seed,
                               "verdict": v0.verdict}]
    if v0.verdict == "pass":
        text = header_lines(profile.text, named, None, "the limits already hold at these spreads: nothing changed") \
            + profile.text
        for e in entries:
            e["after"] = e["before"]
        return Allocation(profile, "unchanged", list(named), {d.path: d for tol in named for d in tol.dists}, text,
                          entries, iterations, _verification(v0, run0, seed), **record)
    if by_default:  # of every input by default, those that reach a limited metric
        named, dropped = reaching(named, run0.budget, limits)
        record["skipped"] += dropped
    if not named:  # today's run is the floor
        return Allocation(profile, "floor", [], None, None, entries, iterations, None,
                          floor=_floor(profile, run0, v0, named), **record)

    say("allocate: the floor, every named tolerance at its nominal value")
    floor_text = rewrite(profile.text, at_scale(named, 0.0, zero=True))
    floor_prof = load(floor_text)
    run_f, v_f = runner(floor_prof, "floor", seed, False)
    iterations.append({"stage": "floor", "samples": run_f.profile.run.samples, "seed": seed, "verdict": v_f.verdict,
                       "estimates": {v.metric: v.estimate for v in v_f.limits}})
    for e, v in zip(entries, v_f.limits, strict=True):
        e["floor"] = _judged(v)
    if v_f.verdict == "fail":
        return Allocation(profile, "floor", list(named), None, None, entries, iterations, None,
                          floor=_floor(floor_prof, run_f, v_f, named), **record)

    tg = targets(limits, n, first_look)
    t_tightest = math.log(TIGHTEST) * max(tol.weight for tol in named)
    draw, t_drawn = _draw(run0, named, factors(named, 0.0)), 0.0

    def searched(draw: Draw, t_drawn: float) -> float:
        """The search's t, drawing again where the weights thin out (at most MAX_DRAWS times)."""
        for j in range(MAX_DRAWS + 1):
            found = search(draw, named, tg, t_drawn, t_tightest)
            iterations.append({"stage": "search", "from_t": t_drawn, "t": found.t, "factors": factors(named, found.t),
                               "effective_samples": found.ess, "outcome": found.why,
                               "shortfall": found.shortfall if math.isfinite(found.shortfall) else None})
            if found.why != "draw" or j == MAX_DRAWS:
                break
            say(f"allocate: the reweighted samples thin out at t = {found.t:.3g}: drawing again there")
            prof = profile_at(found.t)
            run, _ = runner(prof, f"draw-{j + 1}", seed, False)
            draw, t_drawn = _draw(run, named, _drawn_at(_named_in(prof, named), named)), found.t
            iterations.append({"stage": "draw", "t": found.t, "samples": run.profile.run.samples, "seed": seed})
        return found.t

    t = searched(draw, t_drawn)
    verification = None
    for k in range(1, MAX_VERIFICATIONS + 1):
        body = rewrite(profile.text, at_scale(named, t))
        allowed = _named_in(load(body), named)  # as written: the spreads the verification runs
        note = (f"the spreads of {len(named)} tolerance(s) tightened to meet the limits of {limits_source}, "
                f"checked by a fresh run from {n} samples, grown until decided, seed {seed + k} (its verdict: "
                "allocation.json)")
        text = header_lines(profile.text, named, allowed, note) + body
        prof = load(text)
        say(f"allocate: verification {k}, a fresh run of the allocated profile, seed {seed + k}, gated until decided")
        run_v, v = runner(prof, f"verify-{k}", seed + k, True)
        verification = _verification(v, run_v, seed + k)
        iterations.append({"stage": "verify", "t": t, "factors": factors(named, t), "samples": run_v.profile.run.samples,
                           "seed": seed + k, "verdict": v.verdict, "estimates": verification["estimates"]})
        if v.verdict == "pass":
            for e, lv in zip(entries, v.limits, strict=True):
                e["after"] = _judged(lv)
            return Allocation(profile, "allocated", list(named), allowed, text, entries, iterations, verification,
                              **record)
        say(f"allocate: verification {k} is {v.verdict.upper()}: tightening")
        again = search(_draw(run_v, named, _drawn_at(allowed, named)), named, tg, t, t_tightest)
        t = min(again.t, t - RETRY_STEP) if again.why == "met" else t - RETRY_STEP
        if t < t_tightest:
            break
    for e, lv in zip(entries, v.limits, strict=True):
        e["after"] = _judged(lv)
    text = (f"# NOT VERIFIED: the last of {len([i for i in iterations if i['stage'] == 'verify'])} verifications was "
            f"{v.verdict.upper()}: these spreads are not shown to meet the limits\n") + text
    return Allocation(profile, "unverified", list(named), allowed, text, entries, iterations, verification, **record)


def _named_in(profile: MissionProfile, named: Sequence[Tolerance]) -> dict[str, Dist]:
    """The named tolerances' distributions as a profile holds them, by key path."""
    paths = {d.path for tol in named for d in tol.dists}
    return {d.path: d for d in profile.dispersed() if d.path in paths}


def _drawn_at(dists: Mapping[str, Dist], named: Sequence[Tolerance]) -> dict[str, float]:
    """Each tolerance's spread factor against today's in the distributions given."""
    return {tol.key: spread(dists[tol.dists[0].path]) / tol.now for tol in named}


def _floor(floor: MissionProfile, run: Any, verdict: Any, named: Sequence[Tolerance]) -> dict:
    """What sets the floor of each limit the floor's run fails: the deterministic part (every
    input nominal, every random source off) where it alone breaks the limit, else the
    largest row of the floor's budget table (the inputs not named)."""
    import dataclasses

    from oscbudget.montecarlo.run import nav_plan, simulate
    from oscbudget.sampling import SampleSet

    quiet = dataclasses.replace(floor, motion=dataclasses.replace(floor.motion, random=()))
    one = SampleSet(np.array([0]), {d.path: np.array([d.nominal()]) for d in floor.dispersed()})
    plan = nav_plan(quiet) if quiet.navigated else None
    det = simulate(quiet, one, plan=plan, noise=frozenset()).metrics
    budget = run.budget
    names = ", ".join(t.key for t in named) or "any tolerance allocate can scale (normal, uniform or tolerance)"
    at = "with the named tolerances at their nominal values" if named else "at today's spreads, none of which reaches it,"
    out = []
    for v in verdict.limits:
        if v.verdict != "fail":
            continue
        bound = v.max if v.max is not None else v.min
        d = float(np.asarray(det[v.metric])[0]) if v.metric in det else None
        rows = [r for r in budget["rows"] if v.metric in r["sigma"] and r["sigma"][v.metric] > 0]
        top = max(rows, key=lambda r: r["sigma"][v.metric], default=None)
        breaks = d is not None and ((v.max is not None and d >= v.max) or (v.min is not None and d <= v.min))
        if breaks or top is None:
            source = {"source": "deterministic", "label": "the deterministic part (every input at its nominal value, "
                      "the random sources off)", "value": d}
            why = f"the deterministic part alone gives {d:.4g} {v.unit}" if d is not None else "nothing dispersed is left"
        else:
            source = {"source": top["key"], "label": top["label"], "sigma": top["sigma"][v.metric],
                      "share": top["share"].get(v.metric), "deterministic": d}
            why = (f"{top['label']} ({top['key']}, not named) sets it: 1-sigma {top['sigma'][v.metric]:.4g} {v.unit}, "
                   f"{top['share'].get(v.metric, 0):.0%} of the floor's variance"
                   + (f"; the deterministic part gives {d:.4g} {v.unit}" if d is not None else ""))
        out.append({"metric": v.metric, "spec": v.spec, "unit": v.unit, "estimate": v.estimate, "lower": v.lower,
                    "limit": bound, "over": v.estimate - bound, "times": v.estimate / bound if bound else None,
                    **source, "message": (f"{v.metric} {v.spec} {v.unit} cannot be met by tightening {names}: {at} "
                                          f"its estimate is {v.estimate:.4g} "
                                          f"{v.unit} (lower bound {v.lower if v.lower is None else f'{v.lower:.4g}'}), "
                                          f"{v.estimate - bound:+.4g} {v.unit} past the limit; {why}")})
    return {"limits": out, "message": "; ".join(e["message"] for e in out)}
