"""The validated profile as frozen dataclasses, SI throughout: what every layer below the
reader takes. Each value is a float or a `Dist` (oscbudget.config.distributions); the keys, units,
bounds and defaults of each field are declared once, in config.fields."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass, replace

import numpy as np

from oscbudget.config.distributions import Dist, Param, nominal

__all__ = ["Aiding", "Compliance", "Dist", "FixSpec", "GyroErrors", "GyroSpec", "InsSpec", "Limit", "MissionProfile", "MotionSpec",
           "MotionTable", "Param", "RandomVibration", "RunSpec", "Segment", "SpinHunting", "TemperatureCoefficients",
           "TemperatureSegment", "Vibration", "nominal"]


@dataclass(frozen=True)
class GyroErrors:
    """The datasheet's error terms (config.fields.GYRO_ERRORS), SI, per carried case input
    axis (`axes`: x and y, or y alone on a single_axis platform, which reads the Y axis).

    bias, turn_on_bias, scale_factor, scale_factor_asymmetry : one Param per axis [rad/s, -];
    misalignment : two per axis, toward the other input axis, then toward the spin axis [rad];
    arw [rad/sqrt(s)], rrw [rad/s^1.5], bias_instability [rad/s] : the noises' coefficients,
    shared by the axes (each axis its own realisation); correlation_time [s] : the
    Gauss-Markov bias's; quantisation [rad] : the reading's angle quantum."""

    axes: tuple[str, ...]
    bias: tuple[Param, ...]
    turn_on_bias: tuple[Param, ...]
    scale_factor: tuple[Param, ...]
    scale_factor_asymmetry: tuple[Param, ...]
    misalignment: tuple[Param, ...]
    arw: Param = 0.0
    rrw: Param = 0.0
    bias_instability: Param = 0.0
    correlation_time: float = 0.0
    quantisation: float = 0.0

    def carried(self, axes: tuple[str, ...]) -> GyroErrors:
        """The terms of the given axes only.

        Parameters
        ----------
        axes : tuple of str
            Axes of self.axes to keep.

        Returns
        -------
        GyroErrors
        """
        keep = [self.axes.index(a) for a in axes]
        two = [j for a in keep for j in (2 * a, 2 * a + 1)]
        return replace(self, axes=axes, bias=tuple(self.bias[j] for j in keep),
                       turn_on_bias=tuple(self.turn_on_bias[j] for j in keep),
                       scale_factor=tuple(self.scale_factor[j] for j in keep),
                       scale_factor_asymmetry=tuple(self.scale_factor_asymmetry[j] for j in keep),
                       misalignment=tuple(self.misalignment[j] for j in two))

    @property
    def noises(self) -> dict[str, Param]:
        """The noise sources the platform draws per sample, by name: coefficient."""
        out = {"gyro_arw": self.arw, "gyro_bias_instability": self.bias_instability, "gyro_rrw": self.rrw}
        return {k: v for k, v in out.items() if isinstance(v, Dist) or v > 0}


@dataclass(frozen=True)
class Compliance:
    """The hinge's translational compliance (config.fields.COMPLIANCE), SI: axial c_z along
    the spin axis, radial c_r across it [m/N]."""

    axial: Param = 0.0
    radial: Param = 0.0


@dataclass(frozen=True)
class TemperatureCoefficients:
    """The gyro's temperature coefficients (config.fields.TEMPERATURE_COEFFICIENTS), SI, per
    kelvin of motion.temperature: damping k_d and stiffness k_s [1/K] (c (1 + k_d dT),
    k (1 + k_s dT)), the offsets' k_x, k_z [m/K] and a direct scale factor k_sf [1/K]."""

    damping: Param = 0.0
    stiffness: Param = 0.0
    x_c: Param = 0.0
    z_c: Param = 0.0
    scale_factor: Param = 0.0

    @property
    def given(self) -> bool:
        """Whether any coefficient is nonzero or dispersed."""
        return any(isinstance(v, Dist) or v != 0 for v in (self.damping, self.stiffness, self.x_c, self.z_c,
                                                           self.scale_factor))


@dataclass(frozen=True)
class SpinHunting:
    """The spin motor's hunting (config.fields.SPIN_HUNTING), SI: psi' = omega (1 + amplitude
    sin(frequency t + phase)), amplitude [-], frequency [rad/s], phase [rad] (a profile draws it
    uniform over the circle per sample unless it gives one; built in code it is 0); reference:
    the demodulator's, shaft or drive (gyro.hunting)."""

    amplitude: Param
    frequency: Param
    reference: str = "shaft"
    phase: Param = 0.0


@dataclass(frozen=True)
class GyroSpec:
    """The gyro section (config.fields.GYRO), SI. spin_phase [rad] is the rotor's angle from the
    case x axis at t = 0: a profile draws it uniform over the circle per sample unless it gives
    one; built in code (oscbudget paper) it is 0, the seed's theta = -phi cos(omega t)."""

    preset: str | None
    mode: str
    A: Param
    B: Param
    C: Param
    spin_rate: Param
    mass: Param
    stiffness: Param
    damping_ratio: Param
    x_c: Param
    z_c: Param
    spin_phase: Param = 0.0
    errors: GyroErrors | None = None
    #: last, so that a profile without it draws as before (the sampling order)
    compliance: Compliance = field(default_factory=Compliance)
    #: last, as the compliance
    temperature_coefficients: TemperatureCoefficients = field(default_factory=TemperatureCoefficients)
    #: None: the spin rate is steady; last, so that a profile without it draws as before
    spin_hunting: SpinHunting | None = None


@dataclass(frozen=True)
class Segment:
    until: Param
    a_x: Param
    a_y: Param
    a_z: Param
    ramp: Param


@dataclass(frozen=True)
class TemperatureSegment:
    """One of motion.temperature's segments (config.fields.TEMPERATURE): the change dT [K]
    from the calibration's temperature held until `until` [s], reached by a linear ramp [s]
    from the last segment's (0 K before the first)."""

    until: float
    dT: float
    ramp: float = 0.0


@dataclass(frozen=True)
class MotionTable:
    """A sampled specific-force (and, optionally, case turn-rate) history from CSV, SI,
    linearly interpolated between rows. rate_x, rate_y are zero unless the file has them."""

    path: str
    t: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    a_z: np.ndarray
    rate_x: np.ndarray
    rate_y: np.ndarray
    has_rates: bool
    sha256: str = ""  # of the file's bytes: part of the profile's hash
    #: the instrument's temperature change from its calibration [K] (a 'dT' column), or None
    dT: np.ndarray | None = None


@dataclass(frozen=True)
class RandomVibration:
    """Random vibration along a case axis (kind force) or about it (kind rate: an angular
    vibration) from its one-sided PSD: breakpoints nu [rad/s] and psd [(m/s^2)^2/Hz or
    (rad/s)^2/Hz], straight lines between them on log-log axes, nothing outside."""

    axis: str
    nu: tuple[float, ...]
    psd: tuple[float, ...]
    path: str
    kind: str = "force"


@dataclass(frozen=True)
class Vibration:
    """A sine line, amplitude sin(frequency t + phase): of the specific force along a case
    axis (kind force [m/s^2]), or of the case's angular rate (kind rate [rad/s]) or angle
    (kind angle [rad]) about it, an angular vibration."""

    axis: str
    amplitude: Param
    frequency: Param  # angular frequency [rad/s]
    phase: Param
    kind: str = "force"


@dataclass(frozen=True)
class MotionSpec:
    duration: float
    start: str
    segments: tuple[Segment, ...] | None
    table: MotionTable | None
    vibration: tuple[Vibration, ...]
    random: tuple[RandomVibration, ...] = ()
    #: motion.temperature's segments, or None (the table's dT column, or at calibration)
    temperature: tuple[TemperatureSegment, ...] | None = None

    @property
    def has_temperature(self) -> bool:
        """Whether the mission leaves the calibration's temperature anywhere."""
        if self.temperature is not None:
            return any(s.dT != 0 for s in self.temperature)
        return self.table is not None and self.table.dT is not None and bool((self.table.dT != 0).any())

    @property
    def temperature_range(self) -> tuple[float, float]:
        """The least and greatest change from the calibration's temperature over the mission
        [K], the calibration (0 K, where the mission starts) included."""
        if self.temperature is not None:
            levels = [0.0, *(s.dT for s in self.temperature)]
        elif self.table is not None and self.table.dT is not None:
            levels = [0.0, *self.table.dT.tolist()]
        else:
            levels = [0.0]
        return min(levels), max(levels)


@dataclass(frozen=True)
class FixSpec:
    """Position or velocity fixes: one every `every` [s] (a multiple of the output step),
    each axis with white noise of standard deviation sigma [m or m/s]."""

    every: float
    sigma: float
    line: int


@dataclass(frozen=True)
class Aiding:
    position_fix: FixSpec | None
    velocity_fix: FixSpec | None
    outages: tuple[tuple[float, float], ...]  # no fixes with start <= t <= end [s]


@dataclass(frozen=True)
class ServoSpec:
    """The platform servo (ins.servo; gyro.loop.Servo): its law, the lead's integral corner
    (None: a tenth of the bandwidth) [rad/s], the platform's inertia about each gimbal
    axis [kg m^2] and the gimbal's constant disturbance torques about X and Y [N m]."""

    kind: str = "type-2"
    integral_corner: float | None = None
    inertia: float = 0.02
    torque_x: Param = 0.0
    torque_y: Param = 0.0


@dataclass(frozen=True)
class InsSpec:
    """The platform. With two_axis, initial_tilt and accelerometer_bias are the north
    channel's; the east channel draws its own values from the same distributions
    (initial_tilt_east, accelerometer_bias_east, sample columns '... .east_channel')."""

    model: str
    earth_radius: float
    gravity: float
    latitude: float
    initial_tilt: Param
    accelerometer_bias: Param
    gyro_x_axis: str = "east"
    initial_tilt_east: Param = 0.0
    accelerometer_bias_east: Param = 0.0
    accelerometer_noise: float = 0.0  # velocity random walk N: sigma_v(t) = N sqrt(t) [m/s^1.5]
    aiding: Aiding | None = None
    #: closed: the platform is servoed to null the gyro's pick-off (gyro.loop); open: the
    #: seed's assumption, the platform held by something else while the gyro reads
    platform_loop: str = "closed"
    servo_bandwidth: float | None = None  # [rad/s]; None: gyro.loop.default_servo_bandwidth
    #: the level accelerometers' scale factor [-] and tilt toward the vertical [rad], the
    #: north channel's (the east's drawn apart, as the bias is)
    accelerometer_scale_factor: Param = 0.0
    accelerometer_misalignment: Param = 0.0
    accelerometer_scale_factor_east: Param = 0.0
    accelerometer_misalignment_east: Param = 0.0
    servo: ServoSpec = ServoSpec()

    @property
    def accelerometer_terms(self) -> bool:
        """Whether the accelerometers have a scale factor or misalignment."""
        return any(isinstance(p, Dist) or p != 0.0 for p in (self.accelerometer_scale_factor,
                                                              self.accelerometer_misalignment))

    @property
    def closed(self) -> bool:
        return self.platform_loop == "closed"

    @property
    def navigated(self) -> bool:
        """Whether the INS layer (ins.linear, ins.kalman) runs beyond the engines' loop."""
        return (self.model == "two_axis" or self.aiding is not None or self.accelerometer_noise > 0
                or self.accelerometer_terms)


@dataclass(frozen=True)
class RunSpec:
    samples: int
    seed: int
    model: str
    output_step: float
    design: str
    budget_samples: int
    ode_tolerance: float | None = None
    #: the ODE tier's step in radians of the fastest frequency, chosen for ode_tolerance
    #: (tiers.resolve_step); None: not chosen yet
    step_phase: float | None = None
    #: its error measured on the run's first samples, relative to their peak readings
    step_error: float | None = None


@dataclass(frozen=True)
class Limit:
    """A limit the gate judges: a percentile of a metric, or a navigation statistic of a
    radial one (config.metrics.STATISTICS), below max and/or above min [SI], at confidence.

    percentile [%] is the statistic's own for cep50 and cep95 (50, 95), None for drms,
    twice_drms and cep_rate; statistic None for a percentile limit. line : its line."""

    metric: str
    percentile: float | None
    max: float | None
    min: float | None
    confidence: float
    line: int
    statistic: str | None = None


@dataclass(frozen=True)
class MissionProfile:
    """A validated, frozen mission profile (SI throughout).

    Attributes
    ----------
    name : str
        The profile's name.
    source : str
        The file it was read from (``<text>`` for a profile given as its text).
    sha256 : str
        The hash of its bytes and of every file it reads (motion.file).
    text : str
        The profile's YAML text.
    gyro : GyroSpec
        The gyro section.
    motion : MotionSpec
        The motion section.
    ins : InsSpec
        The platform section.
    run : RunSpec
        The run section.
    limits : tuple of Limit
        The limits the gate judges.
    warnings : tuple of str
        Values it takes that an engineer would want to hear of (past a key's usual magnitude).
    """

    name: str
    source: str
    sha256: str
    text: str
    gyro: GyroSpec
    motion: MotionSpec
    ins: InsSpec
    run: RunSpec
    limits: tuple[Limit, ...] = field(default=())
    #: values it takes that an engineer would want to hear of (past a key's usual magnitude)
    warnings: tuple[str, ...] = field(default=())

    @property
    def drift_output(self) -> bool:
        """Whether the gyro tiers hand the platform a drift, which it integrates: a rate gyro's
        reading with the loop open, or in either mode the servo's rate with the loop closed.
        Otherwise (a displacement gyro, open loop) an angle, which offsets the tilt."""
        return self.ins.closed or self.gyro.mode == "rate"

    @property
    def navigated(self) -> bool:
        """Whether the INS layer (ins.linear, ins.kalman) runs beyond the engines' loop: as
        the platform asks (InsSpec.navigated), or for the gyro's datasheet error terms."""
        return self.ins.navigated or self.gyro.errors is not None

    @property
    def random_sources(self) -> tuple[str, ...]:
        """The random sources each sample draws a realisation of from its own streams
        (streams.random_vibration, streams.navigation_noise), by name: random_vibration,
        accelerometer_noise, the gyro's noises (GyroErrors.noises) and fix_noise."""
        out = ["random_vibration"] if self.motion.random else []
        out += ["accelerometer_noise"] if self.ins.accelerometer_noise > 0 else []
        out += list(self.gyro.errors.noises) if self.gyro.errors is not None else []
        out += ["fix_noise"] if self.ins.aiding is not None else []
        return tuple(out)

    def dispersed(self) -> list[Dist]:
        """Every dispersed parameter, in the profile's order (the sampling order): the
        fields of gyro, motion (segments, then vibration) and ins, as the dataclasses declare
        them.

        Returns
        -------
        list of Dist
            The distributions, one per dispersed parameter.
        """
        out: list[Dist] = []
        for section in (self.gyro, self.motion, self.ins):
            _collect(section, out)
        return out


def _collect(x: object, out: list[Dist]) -> None:
    if isinstance(x, Dist):
        out.append(x)
    elif isinstance(x, tuple):
        for item in x:
            _collect(item, out)
    elif is_dataclass(x) and not isinstance(x, MotionTable | RandomVibration):
        for f in fields(x):
            _collect(getattr(x, f.name), out)
