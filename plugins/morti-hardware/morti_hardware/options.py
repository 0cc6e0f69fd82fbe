"""``backend=hardware``'s options (the config node ``backend/hardware``), checked when the run is
composed: one line naming the key and what is allowed."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

from morti_lab.config import RangeError, check_choice, check_range, defaults_from

CONFIG_PACKAGE = "morti_hardware.conf"
"""The package of morti-hardware's config nodes (``morti_hardware/conf/``), the one place
their defaults are written."""

FAULTS = ("drop_frames", "stuck_sensor", "late_loop", "lost_contact", "bus_error")
"""Faults the emulator can inject (``backend.faults``)."""
BUSES = ("spi", "emulated")
STARTS = ("ground", "air")
BUS_MODULES = ("spidev", "smbus2", "gpiod")
"""What backend.bus=spi imports (the extra ``pi``)."""


@dataclass(frozen=True)
@defaults_from("backend/hardware.yaml", package=CONFIG_PACKAGE)
class HardwareOptions:
    """Defaults: ``morti_hardware/conf/backend/hardware.yaml``."""

    bus: str  # spi: the robot's buses (Raspberry Pi); emulated: devices fed by MuJoCo
    realtime: bool  # emulated only: run on the wall clock (the robot always does)
    dry_run: bool  # everything but motor output: frames go out with the motors disabled
    control_hz: float  # fixed loop rate on the monotonic clock, Hz
    contact_every: int  # control ticks per FootTile sample (250 Hz at 500 Hz)
    max_hip_current: float | None  # A, hip limit below the robot's (None: the robot's)
    max_knee_current: float | None  # A, knee limit below the robot's (None: the robot's)
    soft_start_s: float  # s, current limits ramp from 0 to full after arming
    homing_current: float  # A, hip current while it seeks its hall switch
    homing_timeout_s: float  # s, per direction, before homing is a fault
    max_pitch_deg: float  # fall stop: |body pitch| beyond this, deg
    rail_limit_m: float  # fall stop: the rail's displacement beyond ± this, m
    lost_frames: int  # consecutive lost frames of one device tolerated; one more: a fault
    stale_samples: int  # FootTile samples without a new conversion tolerated
    overrun_tolerance_s: float  # s, a wake-up later than this after a deadline: overrun
    late_periods: float  # a tick this many periods past its deadline: a fault
    driver_timeout_periods: float  # the boards switch off after this long without a frame
    no_contact_s: float  # s, a foot on the ground without contact this long: a fault
    max_input_current: float  # A, a board's input current (ACS723) beyond this: a fault
    treadmill_gain: float  # 1/s, belt speed per metre of rail displacement
    treadmill_integral: float  # 1/s², belt speed per metre-second of rail displacement
    max_belt_speed: float  # m/s, belt speed limit
    start: str  # at reset the robot stands on the belt (ground) or is held up (air)
    lowering_speed: float  # m/s, emulated: how fast the lift lowers the robot
    air_clearance: float  # m, emulated: toes above the belt while held in the air
    pressure_noise: float  # kPa, emulated: FootTile pressure noise (std)
    bus_latency_s: float  # s, emulated: time each bus transfer takes (a slow bus)
    faults: tuple[str, ...]  # emulated faults: drop_frames, stuck_sensor, late_loop, ...
    fault_rate: float  # emulated: episodes per second of each fault in backend.faults
    fault_rates: dict[str, float]  # per-fault rates (1/s)
    fault_start_s: float  # s, emulated: no fault before this rollout time

    def __post_init__(self) -> None:
        check_choice(self, "bus", BUSES)
        check_choice(self, "start", STARTS)
        check_range(self, "control_hz", 50.0, 2000.0)
        check_range(self, "contact_every", 1, 100)
        check_range(self, "max_hip_current", 0.001)
        check_range(self, "max_knee_current", 0.001)
        check_range(self, "soft_start_s", 0.0, 60.0)
        check_range(self, "homing_current", 0.0, 5.0)
        check_range(self, "homing_timeout_s", 0.01, 60.0)
        check_range(self, "max_pitch_deg", 1.0, 90.0)
        check_range(self, "rail_limit_m", 0.001, 5.0)
        check_range(self, "lost_frames", 0, 100)
        check_range(self, "stale_samples", 0, 100)
        check_range(self, "overrun_tolerance_s", 0.0, 1.0)
        check_range(self, "late_periods", 0.1, 100.0)
        check_range(self, "driver_timeout_periods", 0.5, 100.0)
        check_range(self, "no_contact_s", 0.01, 600.0)
        check_range(self, "max_input_current", 0.1, 200.0)
        check_range(self, "treadmill_gain", 0.0, 100.0)
        check_range(self, "treadmill_integral", 0.0, 100.0)
        check_range(self, "max_belt_speed", 0.0, 5.0)
        check_range(self, "lowering_speed", 0.001, 5.0)
        check_range(self, "air_clearance", 0.0, 0.5)
        check_range(self, "pressure_noise", 0.0, 10.0)
        check_range(self, "bus_latency_s", 0.0, 0.1)
        check_range(self, "fault_rate", 0.0, 10000.0)
        check_range(self, "fault_start_s", 0.0)
        for name in self.faults:
            if name not in FAULTS:
                raise RangeError("faults", list(self.faults),
                                 f"unknown fault {name!r}; allowed: {', '.join(FAULTS)}")
        for name, rate in self.fault_rates.items():
            if name not in FAULTS:
                raise RangeError("fault_rates", dict(self.fault_rates),
                                 f"unknown fault {name!r}; allowed: {', '.join(FAULTS)}")
            if not 0.0 <= rate <= 10000.0:
                raise RangeError("fault_rates", dict(self.fault_rates),
                                 f"{name}: a rate in [0, 10000] per second")
        if self.bus == "spi":
            emulated = [n for n in ("realtime", "faults", "bus_latency_s") if getattr(self, n)]
            if emulated:
                raise RangeError(emulated[0], getattr(self, emulated[0]),
                                 "applies to backend.bus=emulated only")
            missing = [m for m in BUS_MODULES if importlib.util.find_spec(m) is None]
            if missing:
                raise RangeError("bus", self.bus,
                                 f"needs {', '.join(missing)} (the robot's computer: pip install "
                                 "'morti-hardware[pi]'); without the robot: backend.bus=emulated")

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_hz

    def rate_of(self, fault: str) -> float:
        return float(self.fault_rates.get(fault, self.fault_rate))
