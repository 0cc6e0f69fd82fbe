"""How busy a campaign kept its workers, from the journal's ``started_at`` and ``wall_time_s``.

A worker is one ``worker`` value (``host/pid``). Its idle time is the gap between the end of
one of its rollouts and the start of its next; the share is taken over the workers' window,
from the first rollout's start to the last one's end. Rows without a start (a lost worker, a
journal older than the column) are left out.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Utilisation:
    """Busy and idle worker time of a set of rollouts."""

    workers: int  # distinct worker processes that ran them
    window_s: float  # from the first start to the last end
    busy_s: float  # seconds inside rollouts, all workers together
    idle_share: float  # 1 - busy / (workers x window): 0 when every worker was always busy
    gap_mean_s: float  # mean pause between two rollouts of one worker
    gap_max_s: float  # the longest such pause


def utilisation(rows: Iterable[Mapping[str, Any]], workers: int | None = None) -> Utilisation:
    """The :class:`Utilisation` of journal ``rows``; ``workers``: the slots the executor had
    (default: the distinct ``worker`` values; a replaced process is a new value)."""
    spans: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for row in rows:
        start, wall = row.get("started_at"), row.get("wall_time_s")
        if start is None or wall is None or not row.get("worker"):
            continue
        spans[str(row["worker"])].append((float(start), float(start) + float(wall)))
    if not spans:
        return Utilisation(0, 0.0, 0.0, 0.0, 0.0, 0.0)
    every = [span for worker in spans.values() for span in worker]
    window = max(end for _, end in every) - min(start for start, _ in every)
    busy = sum(end - start for start, end in every)
    gaps = []
    for worker in spans.values():
        worker.sort()
        gaps.extend(max(0.0, b[0] - a[1]) for a, b in zip(worker, worker[1:], strict=False))
    slots = workers or len(spans)
    idle = 1.0 - busy / (slots * window) if window > 0 else 0.0
    return Utilisation(
        workers=len(spans),
        window_s=window,
        busy_s=busy,
        idle_share=max(0.0, idle),
        gap_mean_s=sum(gaps) / len(gaps) if gaps else 0.0,
        gap_max_s=max(gaps, default=0.0),
    )
