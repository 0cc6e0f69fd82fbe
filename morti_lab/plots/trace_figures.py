"""Figures of one rollout from its trace: Fig. 4a (coupled phases and one leg's hip and knee
trajectories with the CPG parameters marked), Fig. 4b (reflex activity of the front legs with
stance shaded) and Fig. S3 (footfall diagram folded over the stride period 1/f).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from morti_lab import LEGS
from morti_lab.cpg.params import CpgParams, symbol
from morti_lab.plots.figure import LEG_COLORS, Plotted, pyplot, reflex_color, save_figure
from morti_lab.reflexes.base import reflex_names as registered_reflexes
from morti_lab.results.trace import Trace

TWO_PI = 2.0 * math.pi


def tail(trace: Trace, seconds: float) -> Trace:
    """The last ``seconds`` of ``trace`` (all of it when shorter)."""
    return trace.window(float(trace["t"][-1]) - seconds)


def rising_edges(t: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """Times at which the boolean ``signal`` switches from False to True."""
    switched = np.flatnonzero(~signal[:-1] & signal[1:]) + 1
    return t[switched]


def reflex_names(trace: Trace) -> list[str]:
    """Reflexes recorded in ``trace``, in the registry's order (unregistered ones last)."""
    found = {name[len("reflex_"):-len("_FL")] for name in trace.columns
             if name.startswith("reflex_") and name.endswith("_FL")}
    known = registered_reflexes()
    return [r for r in known if r in found] + sorted(found - set(known))


def cpg_trajectories(
    trace: Trace, params: CpgParams, out_dir: Path, n_strides: float = 2.0, leg: str = "FL"
) -> Plotted:
    """Fig. 4a: the four coupled phases, and ``leg``'s desired hip and knee angles with
    Θ_hipOffset, Θ_hipAmplitude (S5), Θ_kneeOffset, Θ_kneeAmplitude (S6) drawn as levels and
    the commanded stance (the hip sweeping backward) shaded; D, δ_φ,knee, δ_overSwing and f
    are listed. ``series["commanded_duty"]`` is the shaded share of the window."""
    window = tail(trace, n_strides / params.frequency)
    t = window["t"]
    index = LEGS.index(leg)
    hip, knee = window[f"hip_des_{leg}"], window[f"knee_des_{leg}"]
    stance = np.gradient(hip, t) < 0.0
    levels = _levels(params, index)
    series = {
        "t": t, "phase": np.mod(window.legs("phase"), TWO_PI), "hip_des": hip, "knee_des": knee,
        "stance": stance, "commanded_duty": float(stance.mean()), "levels": levels,
        "toe_off_s": rising_edges(t, ~stance), "touchdown_s": rising_edges(t, stance),
    }
    plt = pyplot()
    fig, (ax_phase, ax_hip, ax_knee) = plt.subplots(3, 1, sharex=True, figsize=(7.0, 7.0))
    for i, name in enumerate(LEGS):
        ax_phase.plot(t, series["phase"][:, i], color=LEG_COLORS[name], label=name,
                      linestyle="-" if name.startswith("F") else "--")
    ax_phase.set_ylabel("phase φ (rad)")
    ax_phase.legend(loc="upper right", ncol=4, fontsize="small")
    ax_hip.plot(t, hip, color="k")
    _level_lines(ax_hip, levels, ("hip_offset", "hip_min", "hip_max"))
    ax_hip.set_ylabel(f"hip {leg} desired (°)")
    ax_knee.plot(t, knee, color="k")
    _level_lines(ax_knee, levels, ("knee_offset", "knee_max"))
    ax_knee.set_ylabel(f"knee {leg} desired (°)")
    ax_knee.set_xlabel("time (s)")
    for ax in (ax_hip, ax_knee):
        ax.fill_between(t, 0, 1, where=stance, color="0.85", transform=ax.get_xaxis_transform(),
                        label="commanded stance")
        for moment in series["toe_off_s"]:
            ax.axvline(moment, color="tab:brown", linestyle=":", linewidth=1)
    ax_hip.legend(loc="upper right", fontsize="small")
    ax_knee.text(0.01, 0.97, _parameter_text(params, index), transform=ax_knee.transAxes,
                 va="top", fontsize="small", bbox={"facecolor": "white", "alpha": 0.8})
    fig.suptitle("CPG output and joint trajectories (cf. Fig. 4a)")
    return Plotted(save_figure(fig, out_dir, "fig4a_cpg_trajectories"), series)


def reflex_activity(
    trace: Trace, frequency: float, out_dir: Path, n_strides: float = 3.0,
    legs: tuple[str, ...] = ("FL", "FR"),
) -> Plotted:
    """Fig. 4b: each leg's phase with the samples where a reflex is active drawn in the reflex's
    colour, stance (measured contact) shaded grey. ``series["activity_percent"][name]`` is the
    share of the window each reflex was active, per leg (percent)."""
    window = tail(trace, n_strides / frequency)
    t = window["t"]
    names = reflex_names(window)
    phase = np.stack([np.mod(window[f"phase_{leg}"], TWO_PI) for leg in legs], axis=1)
    contact = np.stack([window[f"contact_{leg}"] > 0.5 for leg in legs], axis=1)
    active = {r: np.stack([window[f"reflex_{r}_{leg}"] > 0.5 for leg in legs], axis=1)
              for r in names}
    series = {
        "t": t, "legs": legs, "phase": phase, "contact": contact, "active": active,
        "activity_percent": {r: 100.0 * a.mean(axis=0) for r, a in active.items()},
        "colors": {r: reflex_color(r) for r in names},
    }
    plt = pyplot()
    fig, axes = plt.subplots(len(legs), 1, sharex=True, figsize=(7.0, 2.4 * len(legs)),
                             squeeze=False)
    for i, (leg, ax) in enumerate(zip(legs, axes[:, 0], strict=True)):
        ax.fill_between(t, 0, 1, where=contact[:, i], color="0.85",
                        transform=ax.get_xaxis_transform(), label="stance")
        ax.plot(t, phase[:, i], color=LEG_COLORS[leg], label=f"phase {leg}")
        for r in names:
            ax.plot(t, np.where(active[r][:, i], phase[:, i], np.nan),
                    color=series["colors"][r], linewidth=4, label=r.upper())
        ax.set_ylabel(f"{leg} phase (rad)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Reflex activity of the front legs (cf. Fig. 4b)")
    return Plotted(save_figure(fig, out_dir, "fig4b_reflex_activity"), series)


def fold_contacts(
    trace: Trace, frequency: float, n_strides: int = 10, bins: int = 100
) -> dict[str, np.ndarray | int | float]:
    """Foot contacts of the last ``n_strides`` strides folded over the period 1/f.

    The folded window starts at a touchdown of FL where there is one. Returns ``cycle`` (bin
    centres as a fraction of the stride), ``contact`` (bins, 4) mean contact per bin, ``duty``
    (4,) the contact share per leg, ``strides`` used and ``start_s``. Fewer strides are used when
    the trace is shorter; less than one stride raises ``ValueError``.
    """
    t = trace["t"]
    period = 1.0 / frequency
    dt = float(np.median(np.diff(t)))
    contact = trace.legs("contact") > 0.5
    span = float(t[-1] - t[0]) + dt
    strides = min(n_strides, int(math.floor(span / period + 1e-9)))
    if strides < 1:
        raise ValueError(f"the trace lasts {span:.3g} s, less than one stride of {period:.3g} s")
    end = float(t[-1]) + dt
    touchdowns = rising_edges(t, contact[:, 0])
    fitting = touchdowns[touchdowns + strides * period <= end + dt / 2]
    start = float(fitting[-1]) if len(fitting) else max(end - strides * period, float(t[0]))
    mask = (t >= start - dt / 2) & (t < start + strides * period - dt / 2)
    position = np.mod((t[mask] - start) / period, 1.0)
    which = np.minimum((position * bins).astype(int), bins - 1)
    counts = np.bincount(which, minlength=bins).astype(float)
    sums = np.stack([np.bincount(which, weights=contact[mask, i], minlength=bins)
                     for i in range(4)], axis=1)
    folded = sums / np.maximum(counts, 1.0)[:, None]
    return {
        "cycle": (np.arange(bins) + 0.5) / bins, "contact": folded,
        "duty": contact[mask].mean(axis=0), "strides": strides, "start_s": start,
    }


def footfall(
    trace: Trace, frequency: float, out_dir: Path, n_strides: int = 10, bins: int = 100
) -> Plotted:
    """Fig. S3: the gait pattern averaged over the last ``n_strides`` strides, one row per leg,
    darker where the foot was in contact more often at that point of the stride."""
    series = fold_contacts(trace, frequency, n_strides, bins)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 2.6))
    image = ax.imshow(series["contact"].T, aspect="auto", cmap="Greys", vmin=0.0, vmax=1.0,
                      extent=(0.0, 1.0, len(LEGS) - 0.5, -0.5), interpolation="nearest")
    ax.set_yticks(range(len(LEGS)))
    ax.set_yticklabels([f"{leg}  D={d:.2f}" for leg, d in zip(LEGS, series["duty"], strict=True)])
    ax.set_xlabel(f"fraction of the stride (1/f = {1.0 / frequency:.3g} s)")
    fig.colorbar(image, ax=ax, label="contact share")
    ax.set_title(f"Gait pattern averaged over {series['strides']} strides (cf. Fig. S3)")
    return Plotted(save_figure(fig, out_dir, "figS3_footfall"), series)


def _levels(params: CpgParams, index: int) -> dict[str, float]:
    hip_offset = float(params.per_leg("hip_offset")[index])
    hip_amplitude = float(params.per_leg("hip_amplitude")[index])
    knee_offset = float(params.per_leg("knee_offset")[index])
    knee_amplitude = float(params.per_leg("knee_amplitude")[index])
    return {
        "hip_offset": hip_offset, "hip_min": hip_offset - hip_amplitude,
        "hip_max": hip_offset + hip_amplitude, "knee_offset": knee_offset,
        "knee_max": knee_offset + knee_amplitude,
    }


def _level_labels() -> dict[str, str]:
    """The labels of :func:`_levels`' lines, from the parameters' symbols."""
    hip_offset, hip_amplitude = symbol("hip_offset"), symbol("hip_amplitude")
    knee_offset, knee_amplitude = symbol("knee_offset"), symbol("knee_amplitude")
    return {
        "hip_offset": hip_offset, "hip_min": f"{hip_offset} − {hip_amplitude}",
        "hip_max": f"{hip_offset} + {hip_amplitude}", "knee_offset": knee_offset,
        "knee_max": f"{knee_offset} + {knee_amplitude}",
    }


def _level_lines(ax: object, levels: dict[str, float], names: tuple[str, ...]) -> None:
    labels = _level_labels()
    for name in names:
        style = "--" if name.endswith("offset") else ":"
        ax.axhline(levels[name], color="tab:blue", linestyle=style, linewidth=1)
        ax.annotate(labels[name], (1.0, levels[name]), xycoords=("axes fraction", "data"),
                    xytext=(4, 0), textcoords="offset points", va="center", fontsize="x-small",
                    color="tab:blue")


def _parameter_text(params: CpgParams, index: int) -> str:
    return "\n".join((
        *(f"{symbol(name)} = {params.per_leg(name)[index]:.2f}{unit}"
          for name, unit in (("duty_factor", ""), ("knee_phase_shift", " rad"),
                             ("overswing", " rad"))),
        f"{symbol('frequency')} = {params.frequency:g} Hz",
    ))
