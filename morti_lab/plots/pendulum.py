"""Fig. S2: mean motor power of the PD-driven pendulum over the commanded frequency, with the
natural frequency f_n and the frequency of least power marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from morti_lab.plots.figure import Plotted, pyplot, save_figure


def power_sweep(
    frequency: np.ndarray, power: np.ndarray, natural_frequency: float, out_dir: Path
) -> Plotted:
    """Mean |τ·α̇| (W, log scale) against the commanded frequency (Hz), f_n as a dashed line."""
    best = int(np.argmin(power))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    ax.plot(frequency, power, color="k")
    ax.axvline(natural_frequency, color="tab:blue", linestyle="--",
               label=f"natural frequency f_n = {natural_frequency:.3f} Hz")
    ax.plot([frequency[best]], [power[best]], "o", color="red",
            label=f"least power at {frequency[best]:.3f} Hz")
    ax.set_xlabel("commanded frequency f (Hz)")
    ax.set_ylabel("mean |τ·α̇| (W)")
    ax.set_yscale("log")
    ax.legend(fontsize="small")
    ax.set_title("PD-driven pendulum (cf. Fig. S2)")
    series = {"frequency": frequency, "power": power, "min_power_frequency": float(frequency[best])}
    return Plotted(save_figure(fig, out_dir, "figS2_pendulum"), series)
