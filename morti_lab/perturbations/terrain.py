"""Perturbations of the ground, built into the shared world description
(:mod:`morti_lab.robots.world`): ``step`` (a step up or down), ``rough`` (a stretch of small
seeded random steps) and ``friction`` (a low-friction patch)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.perturbations.base import Perturbation, footprint_activity
from morti_lab.robots.world import X_MAX, FrictionPatch, HeightStep

ROUGH_STREAM = 4
"""Child stream of the rollout seed for the levels of rough ground."""
MIN_START_X = 0.4
"""m: terrain starts at least this far ahead of the robot's start (x = 0), beyond its front feet."""


@dataclass(frozen=True)
@defaults_from("perturbations/step.yaml", "step")
class StepOptions:
    height: float  # m, the ground beyond x rises by this (negative: a step down)
    x: float  # m, where the step's edge lies (the robot starts at x = 0)

    def __post_init__(self) -> None:
        check_range(self, "height", -0.1, 0.1)
        check_range(self, "x", MIN_START_X, X_MAX)


class Step(Perturbation):
    name = "step"
    needs = "terrain"

    def __init__(self, options: StepOptions) -> None:
        self.options = options

    def terrain(self, seed: int) -> list[HeightStep | FrictionPatch]:
        return [HeightStep(self.options.x, self.options.height)]

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """The step height (m) while the edge lies under the robot's feet."""
        x = self.options.x
        return footprint_activity(trace, robot, x, x, self.options.height)


@dataclass(frozen=True)
@defaults_from("perturbations/rough.yaml", "rough")
class RoughOptions:
    start_x: float  # m, where the rough stretch begins
    length: float  # m, length of the rough stretch (flat again after it)
    step_length: float  # m, length of each level of the stretch
    max_height: float  # m, each level is drawn uniformly in [-max_height, max_height]

    def __post_init__(self) -> None:
        check_range(self, "start_x", MIN_START_X, X_MAX)
        check_range(self, "length", 0.01, 100.0)
        check_range(self, "step_length", 0.01, 10.0)
        check_range(self, "max_height", 0.0, 0.1)
        if self.step_length > self.length:
            raise RangeError("step_length", self.step_length,
                             f"must be at most length ({self.length:g} m)")


class Rough(Perturbation):
    name = "rough"
    needs = "terrain"
    seeded_terrain = True

    def __init__(self, options: RoughOptions) -> None:
        self.options = options

    @property
    def random(self) -> bool:
        return self.options.max_height > 0

    def levels(self, seed: int) -> np.ndarray:
        """Heights (m) of the stretch's levels at ``seed``."""
        o = self.options
        n = max(1, int(round(o.length / o.step_length)))
        rng = np.random.default_rng((seed, ROUGH_STREAM))
        return rng.uniform(-o.max_height, o.max_height, n)

    def terrain(self, seed: int) -> list[HeightStep | FrictionPatch]:
        o = self.options
        levels = self.levels(seed)
        edges = o.start_x + o.step_length * np.arange(len(levels))
        rises = np.diff(levels, prepend=0.0)
        steps = [HeightStep(float(x), float(r)) for x, r in zip(edges, rises, strict=True)]
        return [*steps, HeightStep(float(edges[-1] + o.step_length), float(-levels[-1]))]

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """The stretch's largest |level| (m) while the robot's feet are on it."""
        o = self.options
        size = float(np.abs(self.levels(seed)).max()) or o.step_length
        end = o.start_x + o.step_length * len(self.levels(seed))
        return footprint_activity(trace, robot, o.start_x, end, size)


@dataclass(frozen=True)
@defaults_from("perturbations/friction.yaml", "friction")
class FrictionOptions:
    coefficient: float  # sliding friction of the domes on the patch (elsewhere foot.friction)
    start_x: float  # m, where the patch begins
    end_x: float  # m, where it ends

    def __post_init__(self) -> None:
        check_range(self, "coefficient", 0.0, 5.0)
        check_range(self, "start_x", MIN_START_X, X_MAX)
        if not self.start_x < self.end_x <= X_MAX:
            raise RangeError("end_x", self.end_x,
                             f"must lie in ({self.start_x:g}, {X_MAX:g}] (after start_x)")


class Friction(Perturbation):
    name = "friction"
    needs = "terrain"

    def __init__(self, options: FrictionOptions) -> None:
        self.options = options

    def terrain(self, seed: int) -> list[HeightStep | FrictionPatch]:
        o = self.options
        return [FrictionPatch(o.start_x, o.end_x, o.coefficient)]

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """1 while the robot's feet may be on the patch."""
        o = self.options
        return footprint_activity(trace, robot, o.start_x, o.end_x, 1.0)


registry.register("perturbation", "step", Step, schema=StepOptions)
registry.register("perturbation", "rough", Rough, schema=RoughOptions)
registry.register("perturbation", "friction", Friction, schema=FrictionOptions)
