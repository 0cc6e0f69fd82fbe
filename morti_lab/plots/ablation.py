"""Figures of a reflex-ablation sweep: one panel per figure with a box per reflex set and
perturbation and the seeds as points, and the trace of one push with and without reflexes
(body pitch, CPG phases, foot contacts, reflex activity, the push shaded).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from morti_lab import LEGS
from morti_lab.plots.figure import LEG_COLORS, Plotted, pyplot, reflex_color, save_figure
from morti_lab.results.ablation import PERTURBATION_ORDER, REFLEX_ORDER, _ordered
from morti_lab.results.trace import Trace

STRIP_STEM = "ablation"
TRACE_STEM = "push_trace"
PANELS = (
    ("distance_m", "distance (m)"),
    ("distance_lost_m", "distance lost to the undisturbed rollout (m)"),
    ("footfall_relock_s", "footfall re-lock (s)"),
)


def plot_ablation(frame: pd.DataFrame, out_dir: Path) -> Plotted:
    """Box plots per reflex set within each perturbation, seeds as jittered points; fallen
    rollouts drawn as crosses."""
    plt = pyplot()
    perturbations = _ordered(frame["perturbation"].unique(), PERTURBATION_ORDER)
    reflexes = _ordered(frame["reflexes"].unique(), REFLEX_ORDER)
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(max(7.0, 1.6 * len(perturbations)),
                                                       3.0 * len(PANELS)), sharex=True)
    width = 0.8 / len(reflexes)
    colors = plt.get_cmap("tab10")
    rng = np.random.default_rng(0)
    for ax, (column, label) in zip(np.atleast_1d(axes), PANELS, strict=True):
        for j, reflex in enumerate(reflexes):
            for i, perturbation in enumerate(perturbations):
                group = frame[(frame["reflexes"] == reflex)
                              & (frame["perturbation"] == perturbation)]
                values = group[column].to_numpy(dtype=float)
                x = i - 0.4 + width * (j + 0.5)
                finite = np.isfinite(values)
                if finite.any():
                    ax.boxplot(values[finite], positions=[x], widths=0.8 * width,
                               showfliers=False, manage_ticks=False,
                               medianprops={"color": colors(j)})
                jitter = x + rng.uniform(-0.25, 0.25, len(values)) * width
                fell = group["fell"].to_numpy(dtype=bool)
                ax.scatter(jitter[~fell], values[~fell], s=8, color=colors(j),
                           label=reflex if i == 0 and column == PANELS[0][0] else None)
                ax.scatter(jitter[fell], values[fell], s=14, marker="x", color=colors(j))
        ax.set_ylabel(label, fontsize="small")
        ax.grid(axis="y", alpha=0.3)
    last = np.atleast_1d(axes)[-1]
    last.set_xticks(range(len(perturbations)), perturbations)
    np.atleast_1d(axes)[0].legend(fontsize="x-small", ncol=len(reflexes), title="reflexes",
                                  title_fontsize="x-small", loc="lower center",
                                  bbox_to_anchor=(0.5, 1.02))
    fig.suptitle("Reflex ablation: seeds as points (x: fell)")
    return Plotted(save_figure(fig, out_dir, STRIP_STEM), {"perturbations": perturbations,
                                                           "reflexes": reflexes})


def plot_push_traces(traces: dict[str, Trace], out_dir: Path, margin_s: float = 1.0,
                     after_s: float = 3.0) -> Plotted:
    """Body pitch, phases, contacts and reflex activity around the push, one column per
    labelled trace (e.g. ``{"all reflexes": ..., "no reflexes": ...}``)."""
    plt = pyplot()
    fig, axes = plt.subplots(4, len(traces), figsize=(5.0 * len(traces), 8.0), sharex="col",
                             squeeze=False)
    series = {}
    for col, (label, trace) in enumerate(traces.items()):
        push = np.asarray(trace["perturbation_push"]) != 0
        t = np.asarray(trace["t"])
        start = float(t[push][0]) if push.any() else float(t[0])
        window = trace.window(start - margin_s, start + after_s)
        tw = window["t"]
        acting = np.asarray(window["perturbation_push"]) != 0
        ax_pitch, ax_phase, ax_contact, ax_reflex = axes[:, col]
        ax_pitch.plot(tw, window["pitch"], color="k")
        ax_pitch.set_ylabel("body pitch (deg)")
        ax_pitch.set_title(label)
        for i, leg in enumerate(LEGS):
            ax_phase.plot(tw, np.mod(window[f"phase_{leg}"], 2 * math.pi), lw=0.8,
                          color=LEG_COLORS[leg], label=leg)
            ax_contact.fill_between(tw, i, i + 0.8 * window[f"contact_{leg}"], step="post",
                                    color=LEG_COLORS[leg], linewidth=0)
        ax_phase.set_ylabel("phase (rad)")
        ax_contact.set_yticks([i + 0.4 for i in range(len(LEGS))], LEGS)
        ax_contact.set_ylim(-0.1, len(LEGS))
        ax_contact.set_ylabel("contact")
        names = [k[len("reflex_"):-len("_FL")] for k in window.columns
                 if k.startswith("reflex_") and k.endswith("_FL")]
        for k, name in enumerate(names):
            active = window.legs(f"reflex_{name}").mean(axis=1)
            ax_reflex.fill_between(tw, k, k + 0.8 * active, step="post",
                                   color=reflex_color(name), linewidth=0)
        ax_reflex.set_yticks([k + 0.4 for k in range(len(names))], names)
        ax_reflex.set_ylim(-0.1, max(len(names), 1))
        ax_reflex.set_ylabel("reflex activity (share of legs)")
        ax_reflex.set_xlabel("t (s)")
        for ax in axes[:, col]:
            ax.fill_between(tw, 0, 1, where=acting, transform=ax.get_xaxis_transform(),
                            color="tab:red", alpha=0.15, linewidth=0)
        axes[1, col].legend(fontsize="x-small", ncol=4, loc="upper right")
        series[label] = {"push_start_s": start, "rows": len(window)}
    return Plotted(save_figure(fig, out_dir, TRACE_STEM), series)
