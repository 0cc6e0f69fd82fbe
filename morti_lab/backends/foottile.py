"""The FootTile contact sensor (S1), shared by the simulated backends: the dome's normal force
F_n (N) passes a first-order lag (``pressure_time_constant``), the pressure reads
p = p_idle + gain·F_n (kPa) and the binary contact is p above the threshold (100 kPa). Backends
feed the simulator's normal force every control step and sample at the contact rate.

Random inputs, both seeded by :meth:`FootTile.reseed` at each reset and off by default: Gaussian
pressure noise (``foot.pressure_noise``) and :class:`ContactFaults` (samples missed or stuck).
"""

from __future__ import annotations

import numpy as np

from morti_lab.robots.morti import FootConfig

NOISE_STREAM = 1
"""Child stream of the rollout seed for the pressure noise (streams keep inputs independent)."""
FAULT_STREAM = 2
"""Child stream of the rollout seed for the contact faults."""
RIG_STREAM = 3
"""Child stream of the rollout seed for the rig's contact loss (``robot.rig``)."""
FAULT_MODES = ("missed", "stuck", "both")


class ContactFaults:
    """Each contact sample of each foot is faulty with ``probability`` between ``start_s`` and
    ``end_s``: missed (reads no contact) or stuck (repeats the foot's previous reading). A fault
    lasts ``hold`` samples (the rig's contact loss, :mod:`morti_lab.backends.rig`); a foot draws
    no new fault while one lasts. ``stream``: the child stream of the rollout seed it draws from."""

    def __init__(self, probability: float, mode: str, start_s: float, end_s: float,
                 sample_dt: float, hold: int = 1, stream: int = FAULT_STREAM) -> None:
        self.probability, self.mode = probability, mode
        self.start_s, self.end_s, self.sample_dt = start_s, end_s, sample_dt
        self.hold, self.stream = hold, stream
        self.log: list[tuple[int, int]] = []
        """(sample index, faulty feet) of every sample with a fault, since the last reset."""
        self.started = 0
        """Faults started since the last reset (a fault of ``hold`` samples counts once)."""
        self._rng = np.random.default_rng(0)
        self._index = 0
        self._left = np.zeros(4, dtype=int)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng((seed, self.stream))
        self._index = 0
        self._left[:] = 0
        self.started = 0
        self.log.clear()

    def apply(self, contact: np.ndarray, previous: np.ndarray) -> None:
        """Turn this sample's ``contact`` (in place) faulty where the draw says so."""
        index = self._index
        self._index += 1
        time = round(index * self.sample_dt, 9)
        if not self.start_s <= time < self.end_s:
            return
        faulty = self._rng.random(4) < self.probability
        if self.hold > 1:
            faulty &= self._left == 0
            self._left[faulty] = self.hold
            self.started += int(faulty.sum())
            faulty = self._left > 0
            self._left[faulty] -= 1
        else:
            self.started += int(faulty.sum())
        if not faulty.any():
            return
        stuck = {"missed": False, "stuck": True}.get(self.mode)
        stuck_mask = self._rng.random(4) < 0.5 if stuck is None else np.full(4, stuck)
        contact[faulty & stuck_mask] = previous[faulty & stuck_mask]
        contact[faulty & ~stuck_mask] = False
        self.log.append((index, int(faulty.sum())))


class FootTile:
    """The four feet's pressure-and-threshold model over preallocated arrays."""

    def __init__(self, foot: FootConfig, control_dt: float) -> None:
        self.idle_pressure = foot.idle_pressure
        self.pressure_gain = foot.pressure_gain
        self.threshold = foot.contact_threshold
        self.pressure_noise = foot.pressure_noise
        self.force = np.zeros(4)
        """N: the lagged normal force of each dome."""
        self.faults: ContactFaults | None = None
        """Contact faults (the sensor_dropout perturbation), None without."""
        self._change = np.zeros(4)
        self._previous = np.zeros(4, dtype=bool)
        self._lag_step = control_dt / (foot.pressure_time_constant + control_dt)
        self._noise_rng = np.random.default_rng(0)
        self.sample = self._sample_exact
        self.reseed(0)

    def reseed(self, seed: int) -> None:
        """Restart the sensor's random inputs from ``seed`` (at every backend reset). Without
        any, sampling stays the exact, draw-free path."""
        self._noise_rng = np.random.default_rng((seed, NOISE_STREAM))
        self._previous[:] = False
        if self.faults is not None:
            self.faults.reset(seed)
        random = self.pressure_noise > 0 or self.faults is not None
        self.sample = self._sample_random if random else self._sample_exact

    @property
    def random(self) -> bool:
        """Whether sampling draws random numbers (pressure noise or contact faults)."""
        return self.sample == self._sample_random

    def reset(self, normal_force: np.ndarray) -> None:
        """Start the lag at ``normal_force`` (N) without delay."""
        self.force[:] = normal_force

    def update(self, normal_force: np.ndarray) -> None:
        """One control step of the lag towards the simulator's ``normal_force`` (N)."""
        change = self._change
        np.subtract(normal_force, self.force, out=change)
        change *= self._lag_step
        self.force += change

    def _sample_exact(self, pressure: np.ndarray, contact: np.ndarray) -> None:
        """Pressures (kPa) and contacts of the feet from the lagged forces, in place."""
        np.multiply(self.force, self.pressure_gain, out=pressure)
        pressure += self.idle_pressure
        np.greater(pressure, self.threshold, out=contact)

    def _sample_random(self, pressure: np.ndarray, contact: np.ndarray) -> None:
        """As the exact sample, with pressure noise and contact faults where configured."""
        np.multiply(self.force, self.pressure_gain, out=pressure)
        pressure += self.idle_pressure
        if self.pressure_noise > 0:
            pressure += self._noise_rng.normal(0.0, self.pressure_noise, 4)
        np.greater(pressure, self.threshold, out=contact)
        if self.faults is not None:
            self.faults.apply(contact, self._previous)
        self._previous[:] = contact
