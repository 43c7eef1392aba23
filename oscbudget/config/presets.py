"""The three oscillogyros of the seed's Table 1 (SI), and its damping ratios."""

from __future__ import annotations

#: Table 1 of the seed: A, B, C [kg m^2], omega [rad/s], m [kg], k [N m/rad], x_c [m]
PRESETS: dict[str, dict[str, float]] = {
    "OG1": {"A": 6.32e-6, "B": 69.76e-6, "C": 65.76e-6, "spin_rate": 438.57, "mass": 0.0331,
            "stiffness": 0.446, "x_c": 0.30e-5},
    "OG2": {"A": 7.64e-6, "B": 38.87e-6, "C": 38.98e-6, "spin_rate": 296.5, "mass": 0.0331,
            "stiffness": 0.486, "x_c": 0.30e-5},
    "OG3": {"A": 10.10e-6, "B": 38.69e-6, "C": 32.81e-6, "spin_rate": 220.9, "mass": 0.0331,
            "stiffness": 0.780, "x_c": 0.30e-5},
}

#: the seed's section 3.4: zeta in the displacement and in the rate configuration
DAMPING = {"displacement": 0.1e-3, "rate": 1.3e-3}


def preset_damping(mode: str) -> float:
    """The seed's damping ratio for a mode (its section 3.4).

    Parameters
    ----------
    mode : str
        displacement or rate.

    Returns
    -------
    float
        zeta [-].
    """
    return DAMPING[mode]
