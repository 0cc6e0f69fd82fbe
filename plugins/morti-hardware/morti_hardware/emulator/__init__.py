"""``backend.bus=emulated``: device emulators behind the same bus interfaces as the robot's,
fed by the MuJoCo backend, so the real drivers, safety layer and loop run unchanged.

:class:`Emulator` owns the :class:`World`, an :class:`EmulatorClock` (as fast as it can by
default: a virtual clock that physics follows; on the wall clock with ``backend.realtime=true``),
the emulated SPI buses and I2C bus, and the :class:`FaultInjector` of ``backend.faults``.
"""

from __future__ import annotations

import errno
import math
import time
from typing import Any

import numpy as np

from morti_hardware import frames, wiring
from morti_hardware.emulator.world import World
from morti_hardware.options import FAULTS, HardwareOptions

DROP_BURST_PERIODS = 3
"""Control periods a drop_frames episode loses one board's frames for."""
BUS_ERROR_PERIODS = 3
"""Control periods a bus_error episode fails every transfer on the motor bus for."""
LATE_LOOP_PERIODS = 3.0
"""How many periods late a late_loop episode wakes the loop."""


class FaultInjector:
    """Episodes of the configured faults, each a Poisson process of its rate (1/s) after
    ``fault_start_s`` of the rollout; every onset is logged with the time the motors went off."""

    def __init__(self, options: HardwareOptions, dt: float) -> None:
        self.options, self.dt = options, dt
        self.kinds = tuple(options.faults)
        self.probability = {k: 1.0 - math.exp(-options.rate_of(k) * dt) for k in self.kinds}
        self.log: list[dict[str, Any]] = []
        self.reset(0, math.inf)

    def reset(self, seed: int, start_s: float) -> None:
        self._rng = np.random.default_rng((seed, 11))
        self.start_s = start_s
        self.log = []
        self.drop_board: int | None = None
        self.drop_left = 0
        self.error_left = 0
        self.oversleep_s = 0.0

    def poll(self, world: World, now: float) -> None:
        """One control period: end running episodes, maybe start new ones."""
        if self.drop_left:
            self.drop_left -= 1
            if not self.drop_left:
                self.drop_board = None
        if self.error_left:
            self.error_left -= 1
        if now < self.start_s or not self.kinds:
            return
        draws = self._rng.random(len(self.kinds))
        for kind, draw in zip(self.kinds, draws, strict=True):
            if draw < self.probability[kind]:
                self._start(kind, world, now)

    def _start(self, kind: str, world: World, now: float) -> None:
        target = int(self._rng.integers(0, 4))
        if kind == "drop_frames":
            self.drop_board, self.drop_left = target, DROP_BURST_PERIODS
        elif kind == "bus_error":
            self.error_left = BUS_ERROR_PERIODS
        elif kind == "late_loop":  # logged when the loop oversleeps its next deadline
            self.oversleep_s = LATE_LOOP_PERIODS * self.dt
            return
        elif kind == "stuck_sensor":
            world.stuck[target] = True
        elif kind == "lost_contact":
            world.numb[target] = True
        self.log.append({"kind": kind, "target": wiring_leg(target), "onset_s": now})

    def take_oversleep(self, deadline: float) -> float:
        """The oversleep of a late_loop episode, logged with the deadline it misses as onset."""
        late, self.oversleep_s = self.oversleep_s, 0.0
        if late:
            self.log.append({"kind": "late_loop", "target": "loop", "onset_s": deadline})
        return late


def wiring_leg(index: int) -> str:
    return ("FL", "FR", "HL", "HR")[index]


class EmulatorClock:
    """Emulated time: physics advances up to each deadline the loop sleeps to. Virtual (as fast
    as the computer can) or, with ``realtime``, the monotonic clock."""

    def __init__(self, world: World, faults: FaultInjector, realtime: bool) -> None:
        self.world, self.faults, self.realtime = world, faults, realtime
        self._origin = time.monotonic()
        self._virtual = 0.0

    def now(self) -> float:
        return time.monotonic() - self._origin if self.realtime else self._virtual

    def spend(self, seconds: float) -> None:
        """A bus transfer's duration."""
        if seconds <= 0:
            return
        if self.realtime:
            end = self.now() + seconds
            while self.now() < end:
                pass
        else:
            self._virtual += seconds

    def sleep_until(self, deadline: float) -> None:
        target = deadline + self.faults.take_oversleep(deadline)
        world, dt = self.world, self.world.dt
        while world.time + dt <= target + 1e-9:
            world.advance()
            self.faults.poll(world, world.time)
        if self.realtime:
            while self.now() < target:
                rest = target - self.now() - 0.0002
                if rest > 0:
                    time.sleep(rest)
        else:
            self._virtual = max(self._virtual, target)

    def sync(self) -> None:
        """Physics time joins the clock (after a reset, when the loop starts)."""
        self.world.time = self.now()


class EmulatedSpi:
    """SPI bus 0 (motor boards) or 1 (sensors) of the emulated robot."""

    def __init__(self, bus: int, emulator: Emulator) -> None:
        self.bus, self.emulator = bus, emulator
        self.transfers = 0

    def transfer(self, device: int, data: bytes) -> bytes:
        emulator = self.emulator
        emulator.clock.spend(emulator.options.bus_latency_s)
        self.transfers += 1
        if self.bus == wiring.MOTOR_BUS:
            if emulator.faults.error_left:
                raise OSError(errno.EIO, "emulated bus error on SPI bus 0")
            return emulator.motor_transfer(device, bytes(data))
        return emulator.sensor_transfer(device, bytes(data))

    def close(self) -> None:
        pass


class EmulatedI2c:
    """I2C bus 1: the MCP23017, the TCA9548A and the FootTiles behind it."""

    def __init__(self, emulator: Emulator) -> None:
        self.emulator = emulator
        self.channel: int | None = None

    def _spend(self) -> None:
        self.emulator.clock.spend(self.emulator.options.bus_latency_s)

    def write_byte(self, address: int, value: int) -> None:
        self._spend()
        if address != frames.TCA9548A_ADDRESS:
            raise OSError(errno.ENXIO, f"no device at 0x{address:02x}")
        channels = [c for c in range(8) if value >> c & 1]
        self.channel = channels[0] if len(channels) == 1 else None

    def write_byte_data(self, address: int, register: int, value: int) -> None:
        self._spend()
        if address != frames.MCP23017_ADDRESS:
            raise OSError(errno.ENXIO, f"no device at 0x{address:02x}")

    def read_byte_data(self, address: int, register: int) -> int:
        self._spend()
        if address == frames.MCP23017_ADDRESS and register == frames.MCP23017_GPIOB:
            return frames.gpiob_of(self.emulator.world.hall_active())
        raise OSError(errno.ENXIO, f"no register 0x{register:02x} at 0x{address:02x}")

    def read_block(self, address: int, register: int, length: int) -> bytes:
        self._spend()
        world = self.emulator.world
        if (address != frames.PRESSURE_ADDRESS or self.channel is None or self.channel > 3
                or register != frames.PRESSURE_STATUS or length != frames.PRESSURE_BLOCK):
            raise OSError(errno.ENXIO, f"no device at 0x{address:02x} on this channel")
        foot = self.channel
        block = frames.encode_pressure(float(world.pressure[foot]), bool(world.new_data[foot]))
        world.new_data[foot] = False
        return block

    def close(self) -> None:
        pass


class Emulator:
    """The emulated robot behind the three buses: a :class:`~morti_hardware.stand.Stand` (the
    lift holds it in the air and lowers it; emulated time lets the boards' time-outs act)."""

    def __init__(self, options: HardwareOptions, robot: Any, seed: int) -> None:
        self.options = options
        self.world = World(options, robot, seed)
        self.faults = FaultInjector(options, self.world.dt)
        self.clock = EmulatorClock(self.world, self.faults, options.realtime)
        self.motor_bus = EmulatedSpi(wiring.MOTOR_BUS, self)
        self.sensor_bus = EmulatedSpi(wiring.SENSOR_BUS, self)
        self.i2c = EmulatedI2c(self)
        self.buses = (self.motor_bus, self.sensor_bus, self.i2c)
        self.geometry = self.world.geometry
        self._seed = seed
        self._origin = 0.0

    def reset(self, seed: int, air: bool) -> None:
        self._seed = seed
        self.world.reset(seed, air)
        self.clock.sync()
        self.faults.reset(seed, math.inf)

    def begin_rollout(self) -> None:
        """The rollout's time starts now; faults may start ``fault_start_s`` later."""
        self._origin = self.clock.now()
        self.world.align_conversions()
        self.faults.reset(self._seed, self._origin + self.options.fault_start_s)

    def armed(self, estop: Any) -> None:
        """Physics does not catch up on the time before the motors were enabled."""
        self.clock.sync()

    def disarmed(self) -> None:
        """Let the boards' own time-outs act (after the host stopped sending): emulated time
        runs on for the time-out and two periods more."""
        self.clock.sleep_until(self.clock.now() + self.world.timeout_s + 2 * self.world.dt)

    def lower(self) -> None:
        self.world.lower()

    def close(self) -> None:
        for bus in self.buses:
            bus.close()
        self.world.physics.close()

    @property
    def on_ground(self) -> bool:
        return not self.world.held

    def report(self) -> dict[str, Any]:
        return {"injected_faults": self.fault_report()}

    def fault_report(self) -> list[dict[str, Any]]:
        """Each injected fault: kind, foot or board, onset and how long until every motor was
        off (None where the motors stayed on)."""
        off = self.world.motors_off_since()
        report = []
        for entry in self.faults.log:
            onset = entry["onset_s"]
            after = off - onset if off is not None and off >= onset - 1e-9 else None
            report.append({"kind": entry["kind"], "target": entry["target"],
                           "onset_s": round(onset - self._origin, 6),
                           "motors_off_after_s": None if after is None else round(after, 6)})
        return report

    # -- the devices behind the buses ---------------------------------------------------------

    def motor_transfer(self, device: int, data: bytes) -> bytes:
        leg = wiring.MOTOR_DEVICES.index(device)
        if self.faults.drop_board == leg:
            return bytes(len(data))
        try:
            request = frames.decode_motor_request(data)
        except frames.FrameError:
            return bytes(len(data))
        board = self.world.boards[leg]
        now = self.clock.now()
        board.last_frame_s = now
        board.hip_a, board.knee_a = request.hip_a, request.knee_a
        board.switch(request.hip_on, request.knee_on, now)
        if board.on:
            board.timed_out = False
        hip, knee = self.world.applied_currents(leg)
        hip_counts, knee_counts = self.world.rotor_counts(leg)
        status = ((frames.STATUS_HIP_ON if board.hip_on else 0)
                  | (frames.STATUS_KNEE_ON if board.knee_on else 0)
                  | (frames.STATUS_TIMED_OUT if board.timed_out else 0))
        return frames.encode_motor_reply(frames.MotorReply(
            status, hip, knee, hip_counts, knee_counts, request.seq))

    def sensor_transfer(self, device: int, data: bytes) -> bytes:
        world, g = self.world, self.geometry
        obs = world.state
        if device in wiring.KNEE_ENCODERS:
            leg = wiring.KNEE_ENCODERS.index(device)
            counts = g.angle_to_counts(obs.knee_angle[leg], g.knee_zero_counts, g.knee_sign)
            return frames.encode_encoder(counts)
        if device in wiring.ANKLE_ENCODERS:
            leg = wiring.ANKLE_ENCODERS.index(device)
            counts = g.angle_to_counts(obs.ankle_angle[leg], g.ankle_zero_counts, g.ankle_sign)
            return frames.encode_encoder(counts)
        if device == wiring.ROLLER_ENCODER:
            turns = world.belt_travel / (2.0 * math.pi * g.roller_radius_m)
            return frames.encode_encoder(int(round(turns * frames.ENCODER_COUNTS)))
        if device == wiring.PITCH_ENCODER:
            pitch = float(world.physics.data.qpos[2])
            return frames.encode_encoder(g.angle_to_counts(pitch, g.pitch_zero_counts))
        if device == wiring.LEVER_ENCODER:
            angle = g.lever_angle(float(world.physics.data.qpos[1]))
            return frames.encode_encoder(g.angle_to_counts(angle, g.lever_zero_counts))
        if device == wiring.RAIL_ENCODER:
            counts = int(round(world.rail_displacement / frames.RAIL_POLE_M * frames.RAIL_COUNTS))
            return frames.encode_rail(counts)
        if device == wiring.ADC:
            return frames.encode_adc_reply(world.input_current(frames.adc_channel(data)))
        if device == wiring.TREADMILL:
            try:
                world.belt_speed_command = frames.decode_treadmill_request(data)
            except frames.FrameError:
                return bytes(len(data))
            return frames.encode_treadmill_reply(world.belt_speed)
        raise OSError(errno.ENXIO, f"no device {device} on SPI bus 1")


__all__ = ["FAULTS", "Emulator", "EmulatorClock", "FaultInjector", "World"]
