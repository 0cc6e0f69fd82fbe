"""Joint trajectories of one leg from its oscillator phase: duty-factor warping (S3-S4), the hip
trajectory (S5) and the knee trajectory (S6-S12, implemented by intent; see docs/cpg.md).

Scalar functions of plain floats (the controller calls them four times per tick); phases in rad.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi
TOE_OFF = math.pi
"""Warped phase of the nominal toe-off: stance is [0, π), swing [π, 2π) (S3)."""


class Warp:
    """Constants of the duty-factor warp S3 for one duty factor D (updated in place)."""

    __slots__ = ("stance_end", "stance_gain", "swing_gain", "swing_shift")

    def __init__(self, duty_factor: float) -> None:
        self.set(duty_factor)

    def set(self, duty_factor: float) -> None:
        self.stance_end = TWO_PI * duty_factor  # 2π·D: oscillator phase of toe-off
        self.stance_gain = 0.5 / duty_factor  # 1 / (2D)
        self.swing_gain = 0.5 / (1.0 - duty_factor)  # 1 / (2(1 − D))
        self.swing_shift = TWO_PI * (1.0 - 2.0 * duty_factor)  # 2π(1 − 2D)


def warp_phase(phase: float, warp: Warp) -> float:
    """S3: the warped phase ϕ of oscillator phase φ ∈ [0, 2π): stance [0, 2πD) → [0, π),
    swing [2πD, 2π) → [π, 2π)."""
    if phase < warp.stance_end:
        return phase * warp.stance_gain
    return (phase + warp.swing_shift) * warp.swing_gain


def hip_angle(warped: float, offset: float, amplitude: float) -> float:
    """S5: Θ_hip = Θ_hipOffset + Θ_hipAmplitude·cos ϕ (leg forward at touchdown, ϕ = 0)."""
    return offset + amplitude * math.cos(warped)


class KneeTiming:
    """Where the knee flexes and extends in the warped phase (S7-S12 by intent).

    ``onset`` φ_kneeShift = π + δ_φ,knee·π (S7 mapped through S3); ``touchdown`` = 2π + δ_overSwing;
    ``window`` W = touchdown − onset (S8); ``time_constant`` T = W/(2β) (S12); the flexion
    sigmoid is centred ``lead`` = λ·W after the onset (S10), the extension sigmoid at
    ``extension_centre`` = touchdown − λ·W (S11), λ = ``lead_share`` (docs/cpg.md).
    """

    __slots__ = ("onset", "touchdown", "window", "time_constant", "lead", "extension_centre")

    def __init__(self, knee_phase_shift: float, overswing: float, beta: float,
                 lead_share: float) -> None:
        self.set(knee_phase_shift, overswing, beta, lead_share)

    def set(self, knee_phase_shift: float, overswing: float, beta: float,
            lead_share: float) -> None:
        onset = self.onset = TOE_OFF + knee_phase_shift * math.pi
        touchdown = self.touchdown = TWO_PI + overswing
        window = self.window = touchdown - onset
        self.time_constant = window / (2.0 * beta)
        lead = self.lead = lead_share * window
        self.extension_centre = touchdown - lead


def knee_angle(
    warped: float,
    onset: float,
    timing: KneeTiming,
    amplitude: float,
    offset: float,
) -> float:
    """S6: Θ_knee = (σ((x − φ_flex)/T) − σ((x − φ_ext)/T))·Θ_kneeAmplitude + Θ_kneeOffset.

    ``onset`` is the flexion onset (``timing.onset``, or earlier after an early toe-off) and
    φ_flex = onset + W/4; the knee cycle x starts there: x = ϕ for ϕ ≥ onset, else ϕ + 2π, so the
    extension that ends after touchdown (δ_overSwing > 0) carries over into the next stance.
    """
    x = warped if warped >= onset else warped + TWO_PI
    tau = timing.time_constant
    flex = (onset + timing.lead - x) / tau
    extend = (timing.extension_centre - x) / tau
    # σ(−e) = 1 / (1 + e^e), written out (with its overflow guard) to keep the tick fast.
    flex = 1.0 / (1.0 + math.exp(flex)) if flex < 700.0 else 0.0
    extend = 1.0 / (1.0 + math.exp(extend)) if extend < 700.0 else 0.0
    return (flex - extend) * amplitude + offset
