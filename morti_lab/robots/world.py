"""The ground the robot walks on, shared by every simulator: flat by default, or a sequence of
floor pieces along x, each with its own height and friction (ground steps, rough ground, a
low-friction patch). Built from :class:`HeightStep` and :class:`FrictionPatch` features; the
MJCF and the PyBullet backend turn the pieces into boxes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

X_MIN = -20.0
"""m: where the floor begins (behind the robot's start at x = 0)."""
X_MAX = 200.0
"""m: where the floor ends (a rollout walks a few metres)."""
THICKNESS = 0.5
"""m: depth of each floor box below the lowest piece."""


@dataclass(frozen=True)
class HeightStep:
    """The ground beyond ``x`` (m) is ``rise`` (m) higher (negative: a step down)."""

    x: float
    rise: float


@dataclass(frozen=True)
class FrictionPatch:
    """Between ``start`` and ``end`` (m) the domes slide with coefficient ``friction``."""

    start: float
    end: float
    friction: float


@dataclass(frozen=True)
class FloorPiece:
    """A piece of floor from ``start`` to ``end`` (m) with its top at ``height`` (m) and the
    domes' sliding friction on it (None: the robot's ``foot.friction``)."""

    start: float
    end: float
    height: float
    friction: float | None


@dataclass(frozen=True)
class World:
    """The floor: no pieces means the flat plane at z = 0 with the robot's foot friction."""

    pieces: tuple[FloorPiece, ...] = ()

    @property
    def flat(self) -> bool:
        return not self.pieces

    @property
    def bottom(self) -> float:
        """m: the bottom of the floor boxes."""
        return min(piece.height for piece in self.pieces) - THICKNESS

    def height_at(self, x: float) -> float:
        """m: the floor's height at ``x``."""
        for piece in self.pieces:
            if piece.start <= x < piece.end:
                return piece.height
        return 0.0


FLAT = World()


def build_world(features: Iterable[HeightStep | FrictionPatch]) -> World:
    """The floor pieces of ``features`` (flat when there are none). Heights add up; where
    friction patches overlap, the later one wins."""
    features = list(features)
    if not features:
        return FLAT
    steps = [f for f in features if isinstance(f, HeightStep)]
    patches = [f for f in features if isinstance(f, FrictionPatch)]
    edges = {X_MIN, X_MAX}
    edges.update(s.x for s in steps)
    for patch in patches:
        edges.update((patch.start, patch.end))
    ordered = sorted(e for e in edges if X_MIN <= e <= X_MAX)
    pieces = []
    for start, end in zip(ordered, ordered[1:], strict=False):
        middle = 0.5 * (start + end)
        height = sum(s.rise for s in steps if s.x <= middle)
        friction = None
        for patch in patches:
            if patch.start <= middle < patch.end:
                friction = patch.friction
        pieces.append(FloorPiece(start, end, height, friction))
    return World(tuple(_merge(pieces)))


def _merge(pieces: list[FloorPiece]) -> list[FloorPiece]:
    """Neighbouring pieces with the same height and friction as one."""
    merged: list[FloorPiece] = []
    for piece in pieces:
        last = merged[-1] if merged else None
        if last is not None and (last.height, last.friction) == (piece.height, piece.friction):
            merged[-1] = FloorPiece(last.start, piece.end, last.height, last.friction)
        else:
            merged.append(piece)
    return merged
