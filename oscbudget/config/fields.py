"""Every key a profile may hold, declared once: its kind (a dimension of config.units, or a
choice, a whole number, a section or a list), its default, its bounds, whether it may be
dispersed, and the label reports give it. The reader (config.sections) walks these, the JSON
Schema (config.jsonschema) is drawn from them, and the budget table takes its labels here.

Adding a key is a line here, a field of its dataclass (config.schema) and its physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from oscbudget.config.metrics import METRICS, RADIAL, STATISTICS
from oscbudget.config.presets import PRESETS
from oscbudget.config.units import G0

MAX_SAMPLES = 100_000_000
#: the fastest spin a profile may give [rad/s] (1.6 MHz): beyond it the modal constants lose
#: every digit (p^2 - omega^2 of omega^2 ~ 1e13 in double precision)
MAX_SPIN = 1e7
#: the slowest [rad/s]: a rotor turning once in six seconds is no gyro, and the servo's
#: demodulator (its low-pass at omega / 6) would have no bandwidth left
MIN_SPIN = 1.0
#: the most output steps a mission may have (31 years at 1 s)
MAX_OUTPUT_STEPS = 1e9


class _Marker:
    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name


#: the key must be given
REQUIRED = _Marker("REQUIRED")
#: the key must be given unless gyro.preset gives it (the seed's Table 1)
FROM_PRESET = _Marker("FROM_PRESET")
#: an angle drawn uniform over [0, 2 pi) per sample unless given
ON_THE_CIRCLE = _Marker("uniform over [0, 2 pi) per sample")

#: kinds that are not a dimension of config.units
CHOICE, INTEGER, TEXT, FILE, SECTION, LIST, PSD, METRIC_VALUE = (
    "choice", "integer", "text", "file", "section", "list", "psd", "metric_value")


@dataclass(frozen=True)
class Key:
    """One profile key.

    name : the YAML key;  kind : a dimension of config.units (the value is a quantity in SI),
    or one of CHOICE, INTEGER, TEXT, FILE, SECTION, LIST, PSD, METRIC_VALUE;  doc : one line
    for an engineer;  default : the value when absent, REQUIRED, or FROM_PRESET;  lo, hi
    [SI] : bounds, lo_open and hi_open for a bound excluded;  usual [SI] : the range of
    magnitudes a real instrument or mission has, outside which the reader warns (a bare
    number is SI: `scale_factor: 50` is 5e7 ppm, `earth_radius: 6371` is 6371 m);  nonempty : a
    LIST that may not be empty;  dispersible : may be a distribution;
    choices : a CHOICE's options;  items : a SECTION's keys, or a LIST item's keys;
    label : how the budget table names a dispersed key.
    """

    name: str
    kind: str
    doc: str
    default: Any = None
    lo: float | None = None
    lo_open: bool = False
    hi: float | None = None
    hi_open: bool = False
    usual: tuple[float, float] | None = None
    nonempty: bool = False
    dispersible: bool = False
    choices: tuple[str, ...] = ()
    items: tuple[Key, ...] = ()
    label: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def quantity(self) -> bool:
        return self.kind not in (CHOICE, INTEGER, TEXT, FILE, SECTION, LIST, PSD, METRIC_VALUE)


def _k(name: str, kind: str, doc: str, **kw: Any) -> Key:
    return Key(name, kind, doc, **kw)


def _tolerance(name: str, kind: str, doc: str, label: str = "", **kw: Any) -> Key:
    """A dispersible key: a fixed value or a distribution (label: the budget table's name for
    a key outside a list; a list item's row is named by its key path)."""
    return Key(name, kind, doc, dispersible=True, label=label, **kw)


#: the largest noise coefficients a profile may give, far beyond any gyro (1,000 deg/sqrt(h),
#: 10,000 deg/h, 1,000 deg/h/sqrt(h)): above them the platform's covariances overflow
_DEG = math.pi / 180.0
_DEG_H = _DEG / 3600.0
MAX_ARW, MAX_BIAS_INSTABILITY, MAX_RRW = 1e3 * _DEG / 60.0, 1e4 * _DEG_H, 1e3 * _DEG_H / 60.0

#: the usual magnitudes (Key.usual), past which the reader warns: what the worst real
#: instrument or mission reaches, not what the physics allows. A rate gyro's drift: 1,000
#: deg/h (a MEMS part's bias); a ratio: 10,000 ppm; an angle: 1 deg (a platform's tilt or an
#: axis's misalignment in arcsec or mrad); a specific force: 100 g (a missile's boost); a
#: mass-centre offset: 1 mm (offsets are microns)
USUAL_DRIFT, USUAL_RATIO, USUAL_ANGLE, USUAL_FORCE, USUAL_OFFSET = (
    (0.0, 1e3 * _DEG_H), (0.0, 1e-2), (0.0, _DEG), (0.0, 100 * G0), (0.0, 1e-3))
#: an angular vibration's amplitude (motion.vibration), by kind: a case shakes by microradians,
#: so 1 mrad, or 0.1 rad/s of rate (1 mrad at 16 Hz), is already far past a real mount
USUAL_ANGULAR_VIBRATION = {"rate": (0.0, 0.1), "angle": (0.0, 1e-3)}

BIAS_INSTABILITY = (
    _tolerance("sigma", "angular_rate", "the first-order Gauss-Markov bias's 1 sigma, e.g. '0.005 deg/h'",
               "gyro bias instability", default=REQUIRED, lo=0.0, hi=MAX_BIAS_INSTABILITY, usual=USUAL_DRIFT),
    _k("correlation_time", "time", "its correlation time, e.g. '300 s', at least run.output_step (a shorter one is "
       "white: give it as arw)", default=REQUIRED, lo=0.0, lo_open=True),
)

#: the specification standard's error terms (IEEE Std 813, 952), each of a case input axis;
#: a number or one distribution applies to both axes, each axis its own draw
GYRO_ERRORS = (
    _tolerance("bias", "angular_rate", "fixed drift, e.g. '0.02 deg/h'", "gyro bias", default=0.0, usual=USUAL_DRIFT),
    _tolerance("turn_on_bias", "angular_rate", "run-to-run bias: a number is the 1 sigma of a zero-mean normal, "
               "drawn per sample; a distribution is drawn as given", "gyro turn-on bias", default=0.0,
               usual=USUAL_DRIFT),
    _tolerance("arw", "angle_random_walk", "angle random walk N, sigma_A^2(tau) = N^2/tau; '0.002 deg/sqrt(h)', or "
               "a rate noise density in deg/h/sqrt(Hz), read as the standard's two-sided density (60 deg/h/sqrt(Hz) "
               "= 1 deg/sqrt(h))", "gyro angle random walk", default=0.0, lo=0.0, hi=MAX_ARW, usual=(0.0, 10 * _DEG / 60.0)),
    _k("bias_instability", SECTION, "a wandering bias: {sigma, correlation_time}, first-order Gauss-Markov",
       items=BIAS_INSTABILITY),
    _tolerance("rrw", "rate_random_walk", "rate random walk K, sigma_A^2(tau) = K^2 tau / 3, e.g. '0.01 deg/h/sqrt(h)'",
               "gyro rate random walk", default=0.0, lo=0.0, hi=MAX_RRW, usual=(0.0, 100 * _DEG_H / 60.0)),
    _tolerance("scale_factor", "dimensionless", "scale-factor error of the torquer and pick-off, e.g. '100 ppm'",
               "gyro scale factor", default=0.0, usual=USUAL_RATIO),
    _tolerance("scale_factor_asymmetry", "dimensionless", "half the difference of the scale factor for positive and "
               "negative rates, e.g. '20 ppm'", "gyro scale-factor asymmetry", default=0.0, usual=USUAL_RATIO),
    _tolerance("misalignment", "angle", "each input axis's tilt toward the other input axis and toward the spin axis "
               "(four draws), e.g. '20 arcsec'", "gyro misalignment", default=0.0, usual=USUAL_ANGLE),
    _k("quantisation", "angle", "the output's angle quantum, e.g. '0.1 arcsec' (the reading's, not the platform's)",
       default=0.0, lo=0.0, usual=USUAL_ANGLE),
)

#: the elastic hinge's translational compliance (the rotor's mass centre moves by c m f under
#: its load -m f): the anisoelastic g^2 drift m^2 (c_z - c_r) f_Z f_perp / H_eff; a real
#: hinge's is 1e-8 .. 1e-5 m/N (a translational stiffness of 1e5 .. 1e8 N/m)
USUAL_COMPLIANCE = (0.0, 1e-4)
COMPLIANCE = (
    _tolerance("axial", "compliance", "the hinge's translational compliance along the spin axis c_z, e.g. '1e-7 m/N'",
               "hinge compliance, axial (along the spin axis)", default=0.0, lo=0.0, usual=USUAL_COMPLIANCE),
    _tolerance("radial", "compliance", "its compliance across the spin axis, along the bar, c_r, e.g. '0.1 um/N'",
               "hinge compliance, radial (across the spin axis)", default=0.0, lo=0.0, usual=USUAL_COMPLIANCE),
)

#: the gyro's temperature coefficients (docs/equations.md, "Temperature"): per kelvin of
#: motion.temperature's change from the calibration's temperature; gas damping moves about
#: +0.24 %/K, a hinge's modulus about -2.5e-4/K, an offset some nm/K
USUAL_PER_K, USUAL_OFFSET_PER_K = (0.0, 1e-2), (0.0, 1e-6)
TEMPERATURE_COEFFICIENTS = (
    _tolerance("damping", "per_temperature", "the hinge damping's c (1 + k_d dT), e.g. '0.24 %/K' (gas damping)",
               "damping temperature coefficient", default=0.0, usual=USUAL_PER_K),
    _tolerance("stiffness", "per_temperature", "the hinge stiffness's k (1 + k_s dT), e.g. '-2.5e-4 /K' (the "
               "modulus): it detunes the rotor, p^2 + k k_s dT / B", "stiffness temperature coefficient", default=0.0,
               usual=USUAL_PER_K),
    _tolerance("x_c", "length_per_temperature", "the mass centre's move along the bar, x_c + k_x dT, e.g. '10 nm/K'",
               "x_c temperature coefficient", default=0.0, usual=USUAL_OFFSET_PER_K),
    _tolerance("z_c", "length_per_temperature", "its move along the spin axis, z_c + k_z dT, e.g. '10 nm/K': the "
               "g-drift moves by -m k_z / H_eff per g per K", "z_c temperature coefficient", default=0.0,
               usual=USUAL_OFFSET_PER_K),
    _tolerance("scale_factor", "per_temperature", "a direct scale-factor term k_sf dT on the reading beside "
               "gyro.errors.scale_factor (the torquer's and pick-off's), e.g. '50 ppm/K': on a two_axis platform a "
               "drift k_sf dT w on the Earth's rate w about each case axis, in every mode and loop; zero on a "
               "single_axis platform, which does not turn",
               "scale-factor temperature coefficient", default=0.0, usual=USUAL_PER_K),
)

#: the spin motor's hunting, psi' = omega (1 + h sin(nu t + phi_h)) (gyro.hunting): a synchronous motor's rotor
#: swings about the supply's phase at a fraction of a per cent, at ~ 0.1 .. 10 Hz
SPIN_HUNTING = (
    _tolerance("amplitude", "dimensionless", "the spin rate's swing h, a fraction of the spin rate, e.g. '0.05 %'",
               "spin hunting amplitude", default=REQUIRED, lo=0.0, hi=0.1, usual=(0.0, 1e-2)),
    _tolerance("frequency", "angular_rate", "the hunting's frequency nu, e.g. '1 Hz'", "spin hunting frequency",
               default=REQUIRED, lo=0.0, lo_open=True, usual=(0.1, 100.0)),
    _k("reference", CHOICE, "the demodulator's reference: shaft (a spin pick-off, following the rotor) or drive "
       "(the motor's supply, which the hunting rotor lags and leads)", default="shaft", choices=("shaft", "drive")),
    _tolerance("phase", "angle", "the hunt's phase phi_h at t = 0, psi' = omega (1 + h sin(nu t + phi_h)); uniform "
               "over the circle per sample unless given: a motor's hunt is not synchronised to the mission",
               "spin hunting phase", default=ON_THE_CIRCLE),
)

GYRO = (
    _k("preset", CHOICE, "take A, B, C, spin_rate, mass, stiffness, x_c and the damping from the seed's Table 1",
       choices=tuple(PRESETS)),
    _k("mode", CHOICE, "displacement: the pick-off reads the bar's angle; rate: a damped bar reads the rate",
       default="displacement", choices=("displacement", "rate")),
    _tolerance("A", "inertia", "the bar's moment of inertia about its long axis", "inertia A",
               default=FROM_PRESET, lo=0.0, lo_open=True, usual=(1e-9, 1e-2)),
    _tolerance("B", "inertia", "the bar's moment of inertia about the hinge axis", "inertia B",
               default=FROM_PRESET, lo=0.0, lo_open=True, usual=(1e-9, 1e-2)),
    _tolerance("C", "inertia", "the bar's moment of inertia about the spin axis", "inertia C",
               default=FROM_PRESET, lo=0.0, lo_open=True, usual=(1e-9, 1e-2)),
    _tolerance("spin_rate", "angular_rate", "the rotor's spin rate omega", "spin rate",
               default=FROM_PRESET, lo=MIN_SPIN, hi=MAX_SPIN, usual=(10.0, 1e4)),
    _tolerance("mass", "mass", "the bar's mass m", "bar mass", default=FROM_PRESET, lo=0.0, lo_open=True,
               usual=(1e-4, 1.0)),
    _tolerance("stiffness", "stiffness", "the torsion hinge's stiffness k", "hinge stiffness",
               default=FROM_PRESET, lo=0.0, lo_open=True, usual=(1e-4, 1e3)),
    _tolerance("damping_ratio", "dimensionless", "zeta, below 1 (the preset's: 0.1e-3 displacement, 1.3e-3 rate)",
               "damping ratio", default=FROM_PRESET, lo=0.0, lo_open=True, hi=1.0, hi_open=True),
    _tolerance("x_c", "length", "mass-centre offset along the bar (the seed's x_c)",
               "mass-centre offset x_c (along the bar)", default=FROM_PRESET, usual=USUAL_OFFSET),
    _tolerance("z_c", "length", "mass-centre offset along the spin axis", "mass-centre offset z_c (along the spin axis)",
               default=0.0, usual=USUAL_OFFSET),
    _tolerance("spin_phase", "angle", "the rotor's angle from the case x axis at t = 0 (where the reference "
               "generator's cosine peaks); uniform over the circle per sample unless given: a real spin motor is not "
               "synchronised to the mission", "spin phase", default=ON_THE_CIRCLE),
    _k("errors", SECTION, "the datasheet's error terms beside the unbalance: bias, noise, scale factor, misalignment",
       items=GYRO_ERRORS),
    _k("compliance", SECTION, "the hinge's translational compliance {axial, radial} [m/N]: unequal, the mass "
       "centre moves under load and the drift gains the anisoelastic term m^2 (c_z - c_r) f_Z f_perp / H_eff",
       items=COMPLIANCE),
    _k("temperature_coefficients", SECTION, "per kelvin of motion.temperature: damping, stiffness [1/K], x_c, z_c "
       "[m/K] and a direct scale_factor [1/K]", items=TEMPERATURE_COEFFICIENTS),
    _k("spin_hunting", SECTION, "the spin motor's hunting {amplitude, frequency, reference, phase}: the spin rate "
       "oscillates, psi' = omega (1 + h sin(nu t + phi_h)), modulating the reading (either platform loop)",
       items=SPIN_HUNTING),
)

#: the gyro's physical parameters, in their declared order (the sampling order); the spin
#: phase beside them is where the rotor stands at t = 0, not a property of the gyro
GYRO_PARAMETERS = tuple(k.name for k in GYRO if k.quantity and k.name != "spin_phase")

SEGMENT = (
    _tolerance("until", "time", "the segment ends at this mission time", default=REQUIRED,
               lo=0.0, lo_open=True),
    _tolerance("a_x", "acceleration", "specific force along the case x axis", default=0.0, usual=USUAL_FORCE),
    _tolerance("a_y", "acceleration", "specific force along the case y axis", default=0.0, usual=USUAL_FORCE),
    _tolerance("a_z", "acceleration", "specific force along the case z (spin) axis", default=0.0, usual=USUAL_FORCE),
    _tolerance("ramp", "time", "a linear ramp from the last segment's level over this time", default=0.0, lo=0.0),
)

VIBRATION = (
    _k("axis", CHOICE, "the case axis it shakes", default=REQUIRED, choices=("x", "y", "z")),
    _k("type", CHOICE, "sine: one line; random: a band from its PSD", default=REQUIRED, choices=("sine", "random")),
    _tolerance("amplitude", "acceleration", "the sine's amplitude (type: sine): a specific force along the axis, "
               "'2 g', or an angular vibration about it, an angular rate '0.01 deg/s' or an angle '1 urad' (about x or "
               "y, above the gyro's reading band: it rectifies at twice the spin rate)", lo=0.0, usual=USUAL_FORCE),
    _tolerance("frequency", "angular_rate", "the sine's frequency (type: sine)", lo=0.0, lo_open=True),
    _tolerance("phase", "angle", "the sine's phase; uniform over the circle if not given"),
    _k("psd", PSD, "one-sided PSD breakpoints [[frequency, PSD], ...], log-log between them (type: random): of "
       "the specific force, '0.002 g^2/Hz', or of an angular rate about the axis, '1e-10 (rad/s)^2/Hz' (read near "
       "twice the spin rate only)"),
)

TEMPERATURE = (
    _k("until", "time", "the temperature segment ends at this mission time", default=REQUIRED, lo=0.0, lo_open=True),
    _k("dT", "temperature_change", "the instrument's temperature less its calibration's, e.g. '5 K'", default=0.0,
       usual=(0.0, 100.0)),
    _k("ramp", "time", "a linear ramp from the last segment's dT (0 K before the first) over this time", default=0.0,
       lo=0.0),
)

MOTION = (
    _k("duration", "time", "the mission's length", default=REQUIRED, lo=0.0, lo_open=True),
    _k("start", CHOICE, "steady: the gyro in the first segment since long; rest: it starts at rest at t = 0",
       default="steady", choices=("steady", "rest")),
    _k("segments", LIST, "piecewise-constant specific force (or give file)", items=SEGMENT, nonempty=True),
    _k("file", FILE, "a CSV of t, a_x, a_y, a_z (and rate_x, rate_y) with units in brackets (or give segments)"),
    _k("vibration", LIST, "sine lines and random bands on top of the motion", items=VIBRATION),
    _k("temperature", LIST, "the instrument's temperature change from its calibration, segments {until, dT, ramp} "
       "(or a column 'dT [K]' of motion.file); none: at calibration throughout", items=TEMPERATURE, nonempty=True),
)

FIX = ("every", "sigma")


def _fix(dimension: str, what: str) -> tuple[Key, ...]:
    return (_k("every", "time", "one fix every this long, a multiple of run.output_step", default=REQUIRED,
               lo=0.0, lo_open=True),
            _k("sigma", dimension, f"the {what} fix's white noise, 1 sigma per axis", default=REQUIRED,
               lo=0.0, lo_open=True))


OUTAGE = (
    _k("start", "time", "no fixes from this time", default=REQUIRED, lo=0.0),
    _k("end", "time", "to this time (both ends included)", default=REQUIRED, lo=0.0),
)

AIDING = (
    _k("position_fix", SECTION, "position fixes", items=_fix("length", "position")),
    _k("velocity_fix", SECTION, "velocity fixes", items=_fix("length_rate", "velocity")),
    _k("outages", LIST, "intervals without fixes", items=OUTAGE),
)

#: the slowest integral corner [rad/s]: a loop whose integral acts over years is no servo, and
#: below it the stiffness J omega_m omega_i (1 + beta P_0) leaves floating point
MIN_INTEGRAL_CORNER = 1e-6
#: a platform's inertia [kg m^2]: from a gyro's own case (1e-9, a microgram-metre-squared
#: instrument) to a ship's stable element
MIN_PLATFORM_INERTIA, MAX_PLATFORM_INERTIA = 1e-9, 1e4
#: the platform servo: a torque motor on the platform's inertia with lead compensation (type-2),
#: or the seed-era rate command in proportion to the pick-off (proportional)
SERVO = (
    _k("type", CHOICE, "type-2: a torque motor on the platform's inertia driven through a proportional-integral "
       "compensator, so a constant drift leaves no standing error; proportional: the platform's rate commanded from "
       "the pick-off angle (type 1)",
       default="type-2", choices=("type-2", "proportional")),
    _k("integral_corner", "angular_rate", "type-2: where the integral path takes over from the proportional, the "
       "closed loop's slowest pole; default a tenth of the bandwidth", lo=MIN_INTEGRAL_CORNER),
    _k("inertia", "inertia", "type-2: the platform's moment of inertia about each gimbal axis", default=0.02,
       lo=MIN_PLATFORM_INERTIA, hi=MAX_PLATFORM_INERTIA, usual=(1e-5, 10.0)),
    _tolerance("torque_x", "torque", "type-2: the gimbal's constant disturbance torque about X (bearing friction, "
               "cable and slip-ring restraint), e.g. '1e-4 N*m'", "gimbal torque X", default=0.0, usual=(0.0, 0.1)),
    _tolerance("torque_y", "torque", "type-2: the same about Y", "gimbal torque Y", default=0.0, usual=(0.0, 0.1)),
)

INS = (
    _k("model", CHOICE, "single_axis: one Schuler channel; two_axis: north and east with Earth rate",
       default="single_axis", choices=("single_axis", "two_axis")),
    _k("earth_radius", "length", "the Schuler loop's radius", default=6_371_000.0, lo=0.0, lo_open=True,
       usual=(1e6, 1e8)),
    _k("gravity", "acceleration", "the Schuler loop's gravity", default=G0, lo=0.0, lo_open=True, usual=(1.0, 30.0)),
    _k("latitude", "angle", "for the two_axis platform's Earth rate", default=0.0, lo=-math.pi / 2, hi=math.pi / 2),
    _tolerance("initial_tilt", "angle", "the platform's levelling error at t = 0", "initial tilt", default=0.0,
               usual=USUAL_ANGLE),
    _tolerance("accelerometer_bias", "acceleration", "the level accelerometer's bias", "accelerometer bias",
               default=0.0, usual=(0.0, 0.1 * G0)),
    _k("accelerometer_noise", "acceleration_density", "velocity random walk of the level accelerometers",
       default=0.0, lo=0.0),
    _tolerance("accelerometer_scale_factor", "dimensionless", "the level accelerometers' scale-factor error, e.g. "
               "'100 ppm', on the horizontal specific force", "accelerometer scale factor", default=0.0,
               usual=USUAL_RATIO),
    _tolerance("accelerometer_misalignment", "angle", "each level accelerometer's tilt toward the vertical, e.g. "
               "'20 arcsec', on the vertical specific force", "accelerometer misalignment", default=0.0,
               usual=USUAL_ANGLE),
    _k("gyro_x_axis", CHOICE, "which platform axis the gyro's x input axis points along (two_axis)",
       default="east", choices=("east", "north", "west", "south")),
    _k("aiding", SECTION, "position and velocity fixes for the Kalman filter", items=AIDING),
    _k("platform_loop", CHOICE, "closed: the servo nulls the gyro's pick-off; open: the seed's assumption",
       default="closed", choices=("closed", "open")),
    _k("servo_bandwidth", "angular_rate", "the platform servo's bandwidth: its proportional gain, the loop's crossover for a "
       "free rotor (closed loop); default the fastest with a 60 deg phase margin against the demodulator's delay",
       lo=0.0, lo_open=True),
    _k("servo", SECTION, "the platform servo (closed loop): its law, integral corner, the platform's inertia and the "
       "gimbal's disturbance torques", items=SERVO),
)

RUN = (
    _k("samples", INTEGER, "Monte-Carlo samples", default=1000, lo=1, hi=MAX_SAMPLES),
    _k("seed", INTEGER, "the random seed: the same seed gives the same numbers", default=0, lo=0, hi=2**63 - 1),
    _k("model", CHOICE, "analytic: the linear closed form; ode: the full eq. (2) integrated",
       default="analytic", choices=("analytic", "ode")),
    _k("output_step", "time", "the step of the platform's output grid", default=1.0, lo=0.0, lo_open=True),
    _k("design", CHOICE, "random: independent draws; sobol: a scrambled Sobol' sequence; saltelli: the random "
       "draws, each sample also run as Saltelli's B and A_B rows for first- and total-order Sobol' indices "
       "(k + 2 runs a sample for k dispersed inputs)", default="random", choices=("random", "sobol", "saltelli")),
    _k("ode_tolerance", "dimensionless", "the ODE tier's integration error at the output times, relative to the "
       "peak of the reading, e.g. 1e-6: the step is the longest that meets it on the run's first samples; "
       "absent: the fixed step of 1.3 rad of the fastest frequency", lo=1e-11, hi=1e-3),
    _k("budget_samples", INTEGER, "the samples of the budget table's one-at-a-time runs (the run's first ones); "
       "1,000 puts a row's 1-sigma error at 2.2 %", default=1000, lo=2, hi=MAX_SAMPLES),
)

LIMIT = (
    _k("metric", CHOICE, "a result name (DESIGN.md)", default=REQUIRED, choices=tuple(METRICS)),
    _k("percentile", "percentile", "the percentile the limit holds, in per cent: 95 or '95%' (P95); or give "
       "statistic", lo=0.0, lo_open=True, hi=99.999),
    _k("statistic", CHOICE, "in place of a percentile, a navigation statistic of a horizontal radial error ("
       + ", ".join(RADIAL) + "): " + "; ".join(f"{s.name} {s.meaning}" for s in STATISTICS.values()),
       choices=tuple(STATISTICS)),
    _k("max", METRIC_VALUE, "the percentile (or statistic) must lie below this, in the metric's unit (a cep_rate's "
       "in m/s or nmi/h)"),
    _k("min", METRIC_VALUE, "the percentile (or statistic) must lie above this, in the metric's unit (a cep_rate's "
       "in m/s or nmi/h)"),
    _k("confidence", "fraction", "the confidence a pass or fail needs: 0.9 or '90%'", default=0.9, lo=0.0,
       lo_open=True, hi=0.9999),
)

ROOT = (
    _k("name", TEXT, "the profile's name, shown in reports", default=REQUIRED),
    _k("gyro", SECTION, "the gyro's design and its build tolerances", default=REQUIRED, items=GYRO),
    _k("motion", SECTION, "the mission's specific force and vibration", default=REQUIRED, items=MOTION),
    _k("ins", SECTION, "the platform and its navigation", items=INS),
    _k("run", SECTION, "the Monte-Carlo run", items=RUN),
    _k("limits", LIST, "percentile (or navigation statistic) limits the gate checks", items=LIMIT),
)

LIMITS_FILE = (_k("limits", LIST, "percentile (or navigation statistic) limits the gate checks", default=REQUIRED,
                  items=LIMIT),)


def names(keys: tuple[Key, ...]) -> tuple[str, ...]:
    """The keys' names, in their declared order.

    Parameters
    ----------
    keys : tuple of Key
        A section's declarations.

    Returns
    -------
    tuple of str
    """
    return tuple(k.name for k in keys)


def key(keys: tuple[Key, ...], name: str) -> Key:
    """The declaration of a key by its name.

    Parameters
    ----------
    keys : tuple of Key
        A section's declarations.
    name : str
        The key.

    Returns
    -------
    Key
    """
    return next(k for k in keys if k.name == name)


def labels() -> dict[str, str]:
    """Report labels of the dispersible keys outside lists.

    Returns
    -------
    dict
        Key path ('gyro.A') -> label.
    """
    out: dict[str, str] = {}

    def walk(keys: tuple[Key, ...], prefix: str) -> None:
        for k in keys:
            if k.kind == SECTION:
                walk(k.items, f"{prefix}{k.name}.")
            elif k.dispersible:
                out[f"{prefix}{k.name}"] = k.label

    walk(tuple(s for s in ROOT if s.kind == SECTION), "")
    return out
