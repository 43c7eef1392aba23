"""Draw the README's figure from the analytic tier itself (needs matplotlib).

    python docs/make_figures.py       # writes docs/step-response.png
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from oscbudget.budget import simulate  # noqa: E402
from oscbudget.paper import step_profile  # noqa: E402
from oscbudget.sampling import SampleSet  # noqa: E402

G0 = 9.80665
HERE = Path(__file__).resolve().parent


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for name, color in (("OG1", "tab:red"), ("OG3", "tab:blue")):
        res = simulate(step_profile(name, "displacement", G0, 1.0, 0.0005), SampleSet(np.arange(1), {}),
                       histories=True)
        h = res.histories
        w = h.w[0] * 1e9
        axes[0].plot(w.real, -w.imag, color=color, label=f"{name}")
        axes[1].plot(h.t, np.abs(w), color=color, label=f"{name} |W|")
        axes[1].plot(h.t, -w.imag, color=color, lw=0.8, ls="--", label=f"{name} about Y")
        long = simulate(step_profile(name, "displacement", G0, 5064.0, 5.0), SampleSet(np.arange(1), {}),
                        histories=True)
        axes[2].plot(long.histories.t / 60, long.histories.position[0] * 1e3, color=color, label=name)
    axes[0].set(xlabel="indicated error about X [nrad]", ylabel="indicated error about Y [nrad]",
                title="two-axis error, first 1 s")
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[1].set(xlabel="time [s]", ylabel="indicated angle error [nrad]", title="after a 1 g step along the spin axis")
    axes[2].set(xlabel="time [min]", ylabel="position error [mm]", title="Schuler loop, one period")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Displacement mode, the seed's case (at rest, a_z = 1 g at t = 0): OG1 is detuned "
                 "(its error turns between the axes at p_d - omega = -26 rad/s), OG3 is tuned", fontsize=10)
    fig.savefig(HERE / "step-response.png", dpi=110)


if __name__ == "__main__":
    main()
