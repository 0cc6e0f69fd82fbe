"""What stands between a campaign's optimiser and a real machine (a backend with
``exclusive_realtime``, ``backend=hardware``): the operator's gate (``task.gate``, on any
backend), the fall envelope (``task.max_fall_probability``, kept with the optimiser's fall model,
on a real machine only) and the record of each rollout's safety events and loop statistics
(``safety.jsonl``, for a backend that reports them).
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from morti_lab.optimizers.base import Optimizer
from morti_lab.results.result import json_safe

log = logging.getLogger(__name__)

GATES = ("each", "failures", "none")
"""``task.gate``: the operator confirms each rollout, only the one after a failed rollout, none."""
SAFETY_FILE = "safety.jsonl"
"""One JSON line per rollout that reported safety events or loop statistics (a real machine)."""
ENVELOPE_REASON = "safety envelope"
"""How a rejected.csv reason of the fall envelope starts (the CPG's reasons name a key)."""
STOP_ANSWERS = ("q", "quit", "stop")


class OperatorGate:
    """``task.gate``: before a rollout starts, the operator presses Enter (``q``: stop the
    campaign, as Ctrl-C does). ``each``: before every rollout; ``failures``: before the one that
    follows a failed rollout (the robot set up again); ``none``: never asks.

    ``ask(prompt) -> answer`` reads the answer (default: a line of ``sys.stdin``, looked up at each
    prompt); a closed input (EOF) stops the campaign too."""

    def __init__(self, mode: str, ask: Callable[[str], str] | None = None) -> None:
        if mode not in GATES:
            raise ValueError(f"gate {mode!r}: one of {', '.join(GATES)}")
        self.mode = mode
        self.ask = ask or _read_line
        self.prompts = 0

    @property
    def active(self) -> bool:
        return self.mode != "none"

    def before(self, index: int, budget: int, last_failure: str | None) -> None:
        """Wait for the operator before rollout ``index`` (of ``budget``); ``last_failure``: why
        the rollout before it failed (None: it walked, or there was none). Raises
        :class:`KeyboardInterrupt` when the operator stops the campaign."""
        if self.mode == "none" or (self.mode == "failures" and last_failure is None):
            return
        after = (
            f"rollout {index - 1} failed ({last_failure}); set the robot up again. "
            if last_failure is not None
            else ""
        )
        prompt = (
            f"{after}rollout {index} of {budget}: press Enter to run it, q to stop the campaign: "
        )
        self.prompts += 1
        try:
            answer = self.ask(prompt)
        except EOFError:
            answer = "q"
        if answer.strip().lower() in STOP_ANSWERS:
            log.warning("campaign stopped by the operator before rollout %d", index)
            raise KeyboardInterrupt
        log.info("operator confirmed rollout %d", index)


def _read_line(prompt: str) -> str:
    print(prompt, end="", file=sys.stderr, flush=True)
    line = sys.stdin.readline()
    if not line:
        raise EOFError
    return line


class FallEnvelope:
    """``task.max_fall_probability`` on a real machine: a proposal whose fall probability, as
    the optimiser's fall model predicts it (:meth:`Optimizer.fall_probability`), is above the
    limit (or not finite) is not run. ``limit`` None: no envelope (a simulator, or the key
    unset). The model is asked from the ``after``-th rollout on (``task.initial_random``: when
    the optimiser's models are used; a classifier of a few random rollouts, told the rejected
    proposals as falls, would reject everything).

    A proposal without a prediction (None, or one of the random rollouts before) runs unchecked
    and is counted; an optimiser that gives None once past them has no fall model, and the
    campaign says so once in the log (a warning) and goes on."""

    def __init__(self, limit: float | None, after: int = 0) -> None:
        self.limit = limit
        self.after = after
        self.unchecked = 0
        """Proposals run without a prediction."""
        self.unmodelled = False
        """Whether the optimiser had no fall model when asked: the envelope was not kept."""

    def rejection(self, optimizer: Optimizer, point: Mapping[str, float], done: int) -> str | None:
        """Why ``point`` lies outside the envelope, or None (inside, unchecked, no envelope);
        ``done``: the rollouts the campaign has finished."""
        if self.limit is None:
            return None
        predicted = optimizer.fall_probability([point]) if done >= self.after else None
        if predicted is None:
            self.unchecked += 1
            if done >= self.after and not self.unmodelled:
                self.unmodelled = True
                log.warning(
                    "task.max_fall_probability=%g is not kept: optimizer %s has no fall model; "
                    "proposals run unchecked (choose an optimiser with one, or set "
                    "task.max_fall_probability=null to silence this)",
                    self.limit,
                    type(optimizer).__name__,
                )
            return None
        probability = float(predicted[0])
        if math.isfinite(probability) and probability <= self.limit:
            log.info(
                "proposal inside the fall envelope: predicted fall probability %.3g", probability
            )
            return None
        return (
            f"{ENVELOPE_REASON}: predicted fall probability {probability:.3g} above "
            f"task.max_fall_probability={self.limit:g}"
        )


class SafetyRecord:
    """``safety.jsonl``: per rollout that reported any (a real machine's), its journal index,
    failure reason, safety events and loop statistics; appended and flushed after its journal
    row."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: Any = None

    def append(self, index: int, result: Any) -> None:
        events = list(getattr(result, "safety_events", None) or [])
        loop = (getattr(result, "extra", None) or {}).get("loop")
        if not events and loop is None:
            return
        if self._file is None:
            self._file = self.path.open("a", encoding="utf-8")
        line = {
            "index": index,
            "failed": bool(result.failed),
            "failure_reason": result.failure_reason,
            "safety_events": events,
            "loop": loop,
        }
        self._file.write(json.dumps(json_safe(line)) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_safety(path: Path) -> list[dict[str, Any]]:
    """The complete lines of a ``safety.jsonl`` (a torn last line, a kill, is left out)."""
    if not path.is_file():
        return []
    lines = []
    for text in path.read_text(encoding="utf-8").splitlines(keepends=True):
        if text.endswith("\n") and text.strip():
            lines.append(json.loads(text))
    return lines


def loop_summary(lines: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The loop statistics over a campaign's rollouts (``safety.jsonl`` lines): ticks, the
    tick period's mean of the per-rollout medians and worst p99 and max (ms), overruns."""
    loops = [line["loop"] for line in lines if line.get("loop") and line["loop"].get("ticks")]
    if not loops:
        return None
    ticks = sum(int(loop["ticks"]) for loop in loops)
    return {
        "rollouts": len(loops),
        "ticks": ticks,
        "tick_p50_ms_mean": sum(loop["tick_p50_ms"] * loop["ticks"] for loop in loops) / ticks,
        "tick_p99_ms_max": max(loop["tick_p99_ms"] for loop in loops),
        "tick_max_ms": max(loop["tick_max_ms"] for loop in loops),
        "overruns": sum(int(loop.get("overruns", 0)) for loop in loops),
        "worst_late_ms": max(float(loop.get("worst_late_ms", 0.0)) for loop in loops),
    }
