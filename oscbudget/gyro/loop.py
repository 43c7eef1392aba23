"""The platform loop: a stabilised platform servoed to null its gyro's pick-off.

On a stabilised platform the gyro is what holds the platform: a servo turns the platform (the
gyro's case) so that the demodulated pick-off reads zero, and the case follows the rotor. The
servo drives the case's inertial rate, W = Omega_X - i Omega_Y about the case axes, from the
pick-off angle

.. math:: e = e^{i\\Delta\\tau_d}\\, e^{-i\\psi} \\sum_k \\zeta_k / G_d ,

G_d the displacement scale factor (gyro.params), zeta_k the demodulator's low-pass modes in the
case frame (gyro.demod). The factor e^{i Delta tau_d} is the servo's cross-coupling: a detuned
rotor's free motion beats at Delta = p_d - omega, which the demodulator's delay tau_d turns by
Delta tau_d before the servo sees it; the servo turns its gain back by as much (a rotation
between its two axes, calibrated per instrument like G_d). Without it OG1's beat
(-25.9 rad/s) alone takes 65 deg of the loop's phase and no bandwidth keeps 30 deg of margin.

**Two laws** (Servo; docs/equations.md derives both). *type-2*, the default, is what a platform
engineer builds: a DC torque motor on the platform's inertia J against its damping J omega_m,
driven through a proportional-integral compensator, J W' = -J omega_m (W + beta e + k_I int e)
+ T, T the gimbal's disturbance torque; its integral gain k_I = omega_i (1 / P_0 + beta) is
turned by the gyro's static gain P_0 (static_gain), which puts the loop's slowest pole at
-omega_i whatever the rotor's detuning. Its gain is unbounded at DC, so a constant drift leaves
no standing error. *proportional*, the earlier law, commands the rate, W = -beta e (type 1).
Either is a small state-space system in the case frame (ServoMatrices).

**The loop is linear and time-invariant in the case frame.** With Y = W e^{i omega t} the
turn forcing of the linearised hinge equation, Re[(K omega W - i W') e^{i omega t}], is
Re[(K - 1) omega Y - i Y']; the low-pass modes obey zeta_k' = (s_k + i omega) zeta_k +
2 r_k theta, and the servo's states carried like them, sigma = x_s e^{i psi}, obey
sigma' = (A + i omega) sigma + b sum zeta_k + g T e^{i psi} / J. The whole loop is then a real
system over x = (theta, theta', Re zeta_k, Im zeta_k, Re sigma_j, Im sigma_j) (loop_matrix),
driven by the forcing f/B of the unbalance and vibration and by the gimbal torque. Diagonalised,
x = V y, it is a bank of first-order complex modes y_j' = lam_j y_j + (V^-1 e_theta')_j f/B
with the output Y = sum_j (C V)_j y_j: poles lam_j and residues rho_j = (C V)_j
(V^-1 e_theta')_j, the same form as the demodulator's own low-pass, so the analytic tier passes
every piece of the forcing through it exactly (engine.gyro_analytic.closed_loop_piece).

**What the loop keeps** (the final-value theorem; docs/equations.md). In the demodulated frame
the pick-off angle's response to a case rate W is P(s) W, P(0) = P_0; the servo closes
W = -C(s) (e_open + P W), C(0) = beta (proportional) or unbounded (type-2). So

.. math:: \\int_0^\\infty W\\,dt = -\\frac{U(0)}{G_r}\\,F, \\qquad F = \\frac{C(0) P_0}{1 + C(0) P_0}:

the type-2 servo takes on the whole of the open loop's error (F = 1); the proportional law the
share beta_c G_r / (G_d + beta_c G_r) (OG1: |F| = 0.72 at 12 rad/s, arg F = -136 deg, the
detuned rotor's spring against a type-1 loop). A constant gimbal torque leaves the type-2
loop no pick-off angle and turns the platform by T / S (stiffness).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oscbudget.gyro.demod import filter_modes, group_delay
from oscbudget.gyro.params import GyroConstants

#: the phase the demodulator's delay may take at the servo's crossover: a 60 deg margin
SERVO_LAG = math.pi / 6.0
#: the type-2 servo's integral corner, by default, and its torque motor's corner lie this
#: factor below and above the bandwidth
SPREAD = 10.0
#: the servo laws: a torque motor on the platform's inertia driven through a proportional-
#: integral compensator (type 2), or the rate command in proportion to the pick-off (type 1)
SERVO_TYPES = ("type-2", "proportional")
#: samples diagonalised at a time
BLOCK = 1024


def default_servo_bandwidth(spin_rate: float) -> float:
    """The default servo bandwidth: the fastest loop whose crossover keeps a 60 deg
    phase margin against the demodulator's delay, SERVO_LAG / tau_d (about omega / 36).

    The loop W -> pick-off -> low-pass -> servo is, well inside the low-pass's band, an
    integrator (the rotor's angle relative to the case) times the filter's delay e^{-s tau_d}
    times beta: it crosses over at beta with the phase -90 deg - beta tau_d. The type-2 servo's
    integral corner and motor corner, a decade either side, take atan(1 / 10) each of that
    margin (Servo.phase_margin).

    Parameters
    ----------
    spin_rate : float
        The nominal spin rate [rad/s].

    Returns
    -------
    float
        beta [rad/s].
    """
    return SERVO_LAG / float(group_delay(np.array([spin_rate]))[0])


@dataclass(frozen=True)
class Servo:
    """The platform servo as a platform engineer specifies it (docs/equations.md).

    kind : 'type-2' or 'proportional';  bandwidth : beta, the proportional path's gain and
    the loop's crossover for a free rotor [rad/s];  integral_corner : omega_i (type-2), where
    the integral path takes over and the closed loop's slowest pole [rad/s];  inertia : J, the
    platform's about each gimbal axis [kg m^2] (type-2).

    type-2: a DC torque motor on the platform's inertia, J W' = -D W + T_m + T, its back-EMF
    and bearings' damping D = J omega_m (the motor's corner omega_m = SPREAD beta), driven
    through a proportional-integral compensator on the pick-off angle e,
    T_m = -J omega_m (beta e + k_I int e dt), k_I = omega_i (1 / P_0 + beta) with P_0 the
    gyro's static pick-off angle per platform rate (static_gain), calibrated per instrument
    like the cross-coupling. proportional: W = -beta e, no inertia (type 1)."""

    kind: str
    bandwidth: float
    integral_corner: float = 0.0
    inertia: float = 1.0

    @property
    def states(self) -> int:
        """The servo's complex states: (W, int e dt) for type-2, none for proportional."""
        return 0 if self.kind == "proportional" else 2

    @property
    def motor_corner(self) -> float:
        """omega_m = D / J = SPREAD beta [rad/s] (type-2)."""
        return SPREAD * self.bandwidth if self.states else math.inf

    @property
    def phase_margin(self) -> float:
        """The phase margin at the crossover beta for a free rotor, after the demodulator's
        delay at the default bandwidth: 60 deg less what the integral and motor corners take
        [rad]."""
        if not self.states:
            return math.pi / 2.0 - SERVO_LAG
        return (math.pi / 2.0 - SERVO_LAG - math.atan(self.integral_corner / self.bandwidth)
                - math.atan(self.bandwidth / self.motor_corner))


def make_servo(kind: str, spin_rate: float, bandwidth: float | None = None, integral_corner: float | None = None,
               inertia: float = 1.0) -> Servo:
    """The servo with its defaults filled in: the bandwidth default_servo_bandwidth's for
    the nominal spin rate, the integral corner a SPREAD-th of the bandwidth.

    Parameters
    ----------
    kind : str
        'type-2' or 'proportional'.
    spin_rate : float
        The nominal spin rate [rad/s].
    bandwidth, integral_corner : float or None
        beta and omega_i [rad/s]; None: the default.
    inertia : float
        The platform's inertia about each gimbal axis [kg m^2].

    Returns
    -------
    Servo
    """
    beta = bandwidth or default_servo_bandwidth(spin_rate)
    if kind == "proportional":
        return Servo(kind, beta)
    return Servo(kind, beta, integral_corner or beta / SPREAD, inertia)


@dataclass(frozen=True)
class ServoMatrices:
    """The servo as a state-space system over its complex states x_s in the case frame (the
    demodulated frame), driven by u = e^{-i psi} sum zeta_k, the demodulated filter sum:
    x_s' = A x_s + b u + g T / J, W = c x_s + d u. A (n, S, S), b (n, S), d (n,) per
    sample (the cross-coupling and the static gain turn them); c, g (S,). T = T_X - i T_Y the
    gimbal torque [N m], W = Omega_X - i Omega_Y the platform's rate [rad/s]."""

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    g: np.ndarray


@dataclass(frozen=True)
class LoopModes:
    """The closed loop per sample: poles lam_j [1/s] and residues rho_j [1/s] (n, N) of the
    map from the forcing f/B [1/s^2] to Y = W e^{i omega t} [rad/s]; torque (n, 2, N) the
    residues of the gimbal torque's two halves, per unit (T / J) e^{i psi0} at e^{i omega t}
    and its conjugate at e^{-i omega t} [1/s]; servo its matrices; gimbal (N,) the torque's
    input G (loop_matrix); V, V_inv (n, N, N) the
    eigenvectors over x = (theta, theta', Re zeta_k, Im zeta_k, Re sigma_j, Im sigma_j),
    kept only when asked for (10 kB a sample: the ODE tier's steady start needs them)."""

    poles: np.ndarray
    resid: np.ndarray
    torque: np.ndarray
    servo: ServoMatrices
    gimbal: np.ndarray
    V: np.ndarray | None = None
    V_inv: np.ndarray | None = None

    @property
    def kappa(self) -> np.ndarray:
        """The proportional servo's -beta_c / G_d per sample (zero for type-2, whose W is a
        state) [rad/s per rad]."""
        return self.servo.d


def servo_gain(const: GyroConstants, beta: float) -> np.ndarray:
    """beta_c = beta e^{i Delta tau_d} per sample: the servo's bandwidth with its
    cross-coupling (module docstring); Delta = p_d - omega, tau_d the low-pass's delay.

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample.
    beta : float
        The servo's bandwidth [rad/s].

    Returns
    -------
    numpy.ndarray
        beta_c (n,) [rad/s], complex.
    """
    return beta * np.exp(1j * (const.lam.imag - const.omega) * group_delay(const.omega))


def _open_loop(const: GyroConstants, fp: np.ndarray, fr: np.ndarray) -> ServoMatrices:
    """No servo: W = 0 (the loop open, for static_gain)."""
    n = const.omega.size
    return ServoMatrices(np.zeros((n, 0, 0), np.complex128), np.zeros((n, 0), np.complex128),
                         np.zeros(0, np.complex128), np.zeros(n, np.complex128), np.zeros(0, np.complex128))


def static_gain(const: GyroConstants) -> np.ndarray:
    """P_0, the pick-off angle e = e^{i Delta tau_d} u / G_d a constant platform rate W holds
    in steady state, per W [s], complex: about 1 / (zeta p) for a tuned rotor in displacement
    mode, 1 / (zeta p - i Delta) detuned, a few ms in rate mode. A constant W turns the case
    under the rotor: Y = W e^{i omega t} forces the hinge with Re[K omega Y] (loop_matrix), and
    u's steady part is half the sum of the modes' phasors at +omega.

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample.

    Returns
    -------
    numpy.ndarray
        (n,) [s], complex.
    """
    fp, fr = filter_modes(const.omega)
    n, nf = fp.shape
    A0, _, _ = loop_matrix(const, fp, fr, _open_loop(const, fp, fr))
    N = A0.shape[1]
    rhs = np.zeros((n, N, 1), np.complex128)
    rhs[:, 1, 0] = const.K * const.omega
    X = np.linalg.solve(1j * const.omega[:, None, None] * np.eye(N) - A0, rhs)[..., 0]
    u = 0.5 * (X[:, 2::2] + 1j * X[:, 3::2]).sum(axis=1)
    return servo_gain(const, 1.0) / const.gain_d * u


def stiffness(const: GyroConstants, servo: Servo) -> np.ndarray:
    """The type-2 loop's static stiffness S per sample: a constant gimbal torque T turns the
    platform, once the loop has settled, by T / S and leaves no pick-off angle.
    S = J omega_m omega_i (1 + beta P_0) [N m/rad], complex (its angle turns the platform's
    offset from the torque's axis); the final-value theorem on Servo's equations
    (docs/equations.md).

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample.
    servo : Servo
        A type-2 servo.

    Returns
    -------
    numpy.ndarray
        (n,) [N m/rad], complex.
    """
    return servo.inertia * servo.motor_corner * servo.integral_corner * (1.0 + servo.bandwidth * static_gain(const))


def servo_matrices(const: GyroConstants, servo: Servo) -> ServoMatrices:
    """The servo's state-space system per sample (ServoMatrices). The pick-off angle is
    e = e^{i Delta tau_d} u / G_d (the cross-coupling turned back, as servo_gain).

    proportional: W = -beta e, no state. type-2 (Servo): the states (W, I), I' = e and
    W' = -omega_m (W + beta e + k_I I) + T / J.

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample.
    servo : Servo
        The servo.

    Returns
    -------
    ServoMatrices
    """
    n = const.omega.size
    pick = servo_gain(const, 1.0) / const.gain_d  # e = pick u
    if not servo.states:
        z = np.zeros((n, 0), np.complex128)
        return ServoMatrices(np.zeros((n, 0, 0), np.complex128), z, np.zeros(0, np.complex128),
                             -servo.bandwidth * pick, np.zeros(0, np.complex128))
    beta, wm = servo.bandwidth, servo.motor_corner
    k_i = servo.integral_corner * (1.0 / static_gain(const) + beta)
    A = np.zeros((n, 2, 2), np.complex128)
    A[:, 0, 0] = -wm
    A[:, 0, 1] = -wm * k_i
    b = np.stack([-wm * beta * pick, pick], axis=1)
    return ServoMatrices(A, b, np.array([1.0, 0.0], np.complex128), np.zeros(n, np.complex128),
                         np.array([1.0, 0.0], np.complex128))


def _cblock(M: np.ndarray, z: complex | np.ndarray, r: int, c: int) -> None:
    """Into the real matrix M (n, N, N) the 2 x 2 block of a complex coefficient z (n,)
    taking (Re, Im) of a state at column c to (Re, Im) of one at row r."""
    M[:, r, c] += np.real(z)
    M[:, r, c + 1] -= np.imag(z)
    M[:, r + 1, c] += np.imag(z)
    M[:, r + 1, c + 1] += np.real(z)


def loop_matrix(const: GyroConstants, fp: np.ndarray, fr: np.ndarray,
                sm: ServoMatrices) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The real system matrix of the closed loop (module docstring) over
    x = (theta, theta', Re zeta_k, Im zeta_k, Re sigma_j, Im sigma_j), sigma = x_s e^{i psi}
    the servo's states carried like the modes, and its outputs.

    With Y = c sigma + d sum zeta_k, the hinge's turn forcing Re[(K - 1) omega Y - i Y'] is
    Re[c (K omega - i A) sigma - i (c b) sum zeta_k + d sum (K omega - i s_k) zeta_k
    - 2 i d sum r_k theta - i (c g) T e^{i psi} / J], and sigma' = (A + i omega) sigma +
    b sum zeta_k + g T e^{i psi} / J.

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample, with the displacement scale factor in gain_d.
    fp, fr : numpy.ndarray
        The low-pass's poles and residues (n, n_f) [1/s].
    sm : ServoMatrices
        The servo.

    Returns
    -------
    A : numpy.ndarray
        (n, N, N) [1/s and 1/s^2], N = 2 + 2 n_f + 2 S.
    C : numpy.ndarray
        (n, N) the output Y over x [-], complex.
    G : numpy.ndarray
        (N,) the torque's input: the forcing is Re[G (T / J) e^{i psi}] [-], complex.
    """
    n, nf = fp.shape
    ns = sm.c.size
    N = 2 + 2 * nf + 2 * ns
    s0 = 2 + 2 * nf
    d = sm.d
    cb = np.einsum("j,nj->n", sm.c, sm.b)
    A = np.zeros((n, N, N))
    C = np.zeros((n, N), np.complex128)
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -const.p**2 + (-2j * d * fr.sum(axis=1)).real
    A[:, 1, 1] = -2.0 * const.zeta * const.p
    c = d[:, None] * ((const.K * const.omega)[:, None] - 1j * fp) - 1j * cb[:, None]
    mu = fp + 1j * const.omega[:, None]
    for k in range(nf):
        re, im = 2 + 2 * k, 3 + 2 * k
        A[:, 1, re] = c[:, k].real
        A[:, 1, im] = -c[:, k].imag
        _cblock(A, mu[:, k], re, re)
        A[:, re, 0] = 2.0 * fr[:, k].real
        A[:, im, 0] = 2.0 * fr[:, k].imag
        C[:, re] = d
        C[:, im] = 1j * d
        for j in range(ns):
            _cblock(A, sm.b[:, j], s0 + 2 * j, re)
    hinge = (const.K * const.omega)[:, None] * sm.c[None, :] - 1j * np.einsum("l,nlj->nj", sm.c, sm.A)
    for j in range(ns):
        re = s0 + 2 * j
        A[:, 1, re] = hinge[:, j].real
        A[:, 1, re + 1] = -hinge[:, j].imag
        for q in range(ns):
            _cblock(A, sm.A[:, j, q] + (1j * const.omega if j == q else 0.0), re, s0 + 2 * q)
        C[:, re] = sm.c[j]
        C[:, re + 1] = 1j * sm.c[j]
    G = np.zeros(N, np.complex128)
    G[1] = -1j * np.dot(sm.c, sm.g)
    for j in range(ns):
        G[s0 + 2 * j] = sm.g[j]
        G[s0 + 2 * j + 1] = -1j * sm.g[j]
    return A, C, G


def loop_modes(const: GyroConstants, servo: Servo | None, vectors: bool = False,
               matrices: ServoMatrices | None = None) -> LoopModes:
    """Diagonalise the closed loop of every sample (module docstring), BLOCK samples at
    a time (the eigenvectors take 10 kB a sample).

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample.
    servo : Servo or None
        The platform servo (None with matrices).
    vectors : bool
        Keep the eigenvectors (steady_state needs them).
    matrices : ServoMatrices, optional
        The servo as calibrated, in place of servo_matrices(const, servo): the gyro at
        another temperature than the calibration's (const moved by
        gyro.temperature_coefficients) in a servo whose cross-coupling and integral gain
        were set at calibration.

    Returns
    -------
    LoopModes
        Poles and residues (n, N) [1/s], the torque's, the servo, and with vectors the
        eigenvectors.
    """
    fp, fr = filter_modes(const.omega)
    if matrices is not None:
        sm = matrices
    elif servo is not None:
        sm = servo_matrices(const, servo)
    else:
        raise ValueError("loop_modes needs the servo or its matrices")
    A, C, G = loop_matrix(const, fp, fr, sm)
    n, N = C.shape
    lam = np.zeros((n, N), np.complex128)
    resid = np.zeros((n, N), np.complex128)
    torque = np.zeros((n, 2, N), np.complex128)
    keep = (np.zeros((n, N, N), np.complex128), np.zeros((n, N, N), np.complex128)) if vectors else None
    for lo in range(0, n, BLOCK):
        sl = slice(lo, min(n, lo + BLOCK))
        w, V = np.linalg.eig(A[sl])
        V_inv = np.linalg.inv(V)
        out = np.einsum("nk,nkj->nj", C[sl], V)
        lam[sl] = w
        resid[sl] = out * V_inv[:, :, 1]
        torque[sl, 0] = 0.5 * out * (V_inv @ G)
        torque[sl, 1] = 0.5 * out * (V_inv @ np.conj(G))
        if keep is not None:
            keep[0][sl], keep[1][sl] = V, V_inv
    return LoopModes(lam, resid, torque, sm, G, *(keep or (None, None)))


def unstable(modes: LoopModes) -> np.ndarray:
    """The samples whose closed loop has a pole with Re >= 0 (a servo too fast for the
    demodulator).

    Parameters
    ----------
    modes : LoopModes
        The closed loops (loop_modes).

    Returns
    -------
    numpy.ndarray
        Their indices [-].
    """
    return np.nonzero(modes.poles.real.max(axis=1) >= 0.0)[0]


def steady_state(modes: LoopModes, alpha: np.ndarray, nu: np.ndarray, torque: np.ndarray | None = None,
                 omega: np.ndarray | None = None) -> np.ndarray:
    """The closed loop's physical state at t = 0 in steady state under the real forcing
    sum_r Re[alpha_r e^{i nu_r t}] over B and the gimbal torque, held (a ramp starts at
    t = 0). Per mode the particular solution of y' = lam y + w f for a0 e^{k t} is
    w a0 / (k - lam) e^{k t}.

    Parameters
    ----------
    modes : LoopModes
        The closed loops, with their eigenvectors (loop_modes(..., vectors=True)).
    alpha : numpy.ndarray
        (n, R) [1/s^2], complex.
    nu : numpy.ndarray
        (n, R) [rad/s].
    torque : numpy.ndarray, optional
        (T / J) e^{i psi0} (n,) [rad/s^2], complex: the torque's forcing Re[G X e^{i omega t}]
        (loop_matrix's G).
    omega : numpy.ndarray, optional
        The spin rate (n,) [rad/s], with torque.

    Returns
    -------
    numpy.ndarray
        x (n, N) [rad, rad/s, rad and rad/s].
    """
    if modes.V is None or modes.V_inv is None:
        raise ValueError("steady_state needs the loop's eigenvectors: loop_modes(..., vectors=True)")
    x = np.zeros(modes.poles.shape, np.complex128)
    w = modes.V_inv[:, :, 1][:, :, None]
    lam = modes.poles[:, :, None]
    for half in (0, 1):
        a0 = 0.5 * (alpha if half == 0 else np.conj(alpha))[:, None, :]
        k = 1j * (nu if half == 0 else -nu)[:, None, :]
        d0 = w * a0 / (k - lam)
        x += np.einsum("nij,nj->ni", modes.V, d0.sum(axis=2))
    if torque is not None and omega is not None and np.any(torque):
        for half in (0, 1):
            X = 0.5 * (torque[:, None] * modes.gimbal[None, :] if half == 0
                       else np.conj(torque)[:, None] * np.conj(modes.gimbal)[None, :])
            k = 1j * (omega if half == 0 else -omega)[:, None]
            d0 = np.einsum("nij,nj->ni", modes.V_inv, X) / (k - modes.poles)
            x += np.einsum("nij,nj->ni", modes.V, d0)
    return x.real
