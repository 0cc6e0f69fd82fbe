"""``sensor_dropout``: FootTile contact samples missed or stuck with a probability per sample and
foot, for a while (:class:`morti_lab.backends.foottile.ContactFaults`, seeded per rollout)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.backends.foottile import FAULT_MODES, ContactFaults
from morti_lab.config import check_choice, check_range, defaults_from
from morti_lab.perturbations.base import Perturbation, row_ticks


@dataclass(frozen=True)
@defaults_from("perturbations/sensor_dropout.yaml", "sensor_dropout")
class DropoutOptions:
    probability: float  # chance per contact sample (250 Hz) and foot of a faulty reading
    mode: str  # missed (reads no contact), stuck (repeats the last reading), both
    start_s: float  # s, when the faults begin
    duration_s: float  # s, how long they last

    def __post_init__(self) -> None:
        check_range(self, "probability", 0.0, 1.0)
        check_choice(self, "mode", FAULT_MODES)
        check_range(self, "start_s", 0.0, None)
        check_range(self, "duration_s", 0.0, None)


class SensorDropout(Perturbation):
    name = "sensor_dropout"
    needs = "contact_faults"

    def __init__(self, options: DropoutOptions) -> None:
        self.options = options
        self.faults: ContactFaults | None = None

    @property
    def random(self) -> bool:
        return self.options.probability > 0 and self.options.duration_s > 0

    def attach(self, backend: Any, sample_dt: float) -> None:
        o = self.options
        self.faults = ContactFaults(o.probability, o.mode, o.start_s, o.start_s + o.duration_s,
                                    sample_dt)
        self._ticks_per_sample = max(1, int(round(sample_dt / backend.control_dt)))
        backend.set_contact_faults(self.faults)

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """Faulty feet of the contact sample each row reads (from the faults' log)."""
        column = np.zeros(len(trace))
        if self.faults is None or not self.faults.log:
            return column
        faulty = dict(self.faults.log)
        samples = row_ticks(trace) // self._ticks_per_sample
        return np.array([faulty.get(int(s), 0) for s in samples], dtype=float)


registry.register("perturbation", "sensor_dropout", SensorDropout, schema=DropoutOptions)
