"""The stand: what only the rig around the robot can do, behind one interface.

The hardware backend talks to buses; the stand gives it those buses and the clock, and does what
no bus can: put the robot where the next rollout starts (held in the air or on the belt), lower it
onto the belt and say when it is there, start the loop's clock, and let the boards' own time-outs
act after the host stops sending. Two implementations: :class:`OperatorStand` (the robot: the
Pi's SPI and I2C buses, the wall clock, an operator who lowers the robot and presses Enter, a key
that is an e-stop) and :class:`morti_hardware.emulator.Emulator` (the emulated robot behind
emulated buses). :func:`make_stand` picks one by ``backend.bus``; the backend never asks which.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any, Protocol

from morti_hardware import wiring
from morti_hardware.clock import Clock, WallClock
from morti_hardware.options import HardwareOptions


class Stand(Protocol):
    clock: Clock
    buses: tuple[Any, Any, Any]
    """(motor SPI bus, sensor SPI bus, I2C bus)."""

    def reset(self, seed: int, air: bool) -> None:
        """The robot where the next rollout starts: held in the air (``air``) or on the belt;
        ``seed`` seeds what the stand draws (the emulator's faults and sensors)."""
        ...

    def begin_rollout(self) -> None:
        """The rollout's time starts now (after homing)."""
        ...

    def armed(self, estop: Callable[[str], None]) -> None:
        """The motors are enabled and the fixed-rate loop starts; ``estop(source)`` is what a
        stop from the stand (a key) calls."""
        ...

    def disarmed(self) -> None:
        """The host stopped sending after a rollout: the boards' own time-outs act."""
        ...

    def lower(self) -> None:
        """Lower the robot from the air onto the belt (the loop keeps running meanwhile)."""
        ...

    @property
    def on_ground(self) -> bool:
        """Whether the robot stands on the belt."""
        ...

    def report(self) -> dict[str, Any]:
        """What the stand adds to the loop's statistics (the emulator: its injected faults)."""
        ...

    def close(self) -> None: ...


class OperatorStand:
    """The robot on its treadmill, with an operator: the Pi's buses and the wall clock; the
    operator lowers the robot when prompted and answers with Enter; with a terminal, a space,
    q or Esc is an e-stop."""

    def __init__(self, buses: tuple[Any, Any, Any] | None = None) -> None:
        """``buses``: (motor SPI, sensor SPI, I2C); the Pi's own by default."""
        if buses is None:
            from morti_hardware.bus import Smbus2Bus, SpidevBus

            buses = (SpidevBus(wiring.MOTOR_BUS, wiring.MOTOR_CHIP_SELECT_LINES),
                     SpidevBus(wiring.SENSOR_BUS, wiring.SENSOR_CHIP_SELECT_LINES),
                     Smbus2Bus(wiring.I2C_BUS))
        self.buses = buses
        self.clock = WallClock()
        self._on_ground = True
        self._prompt: threading.Thread | None = None
        self._key: threading.Thread | None = None

    def reset(self, seed: int, air: bool) -> None:
        self._on_ground = not air
        self._prompt = None

    def begin_rollout(self) -> None:
        pass

    def armed(self, estop: Callable[[str], None]) -> None:
        if self._key is not None or not sys.stdin.isatty():
            return

        def listen() -> None:
            import termios
            import tty

            descriptor = sys.stdin.fileno()
            saved = termios.tcgetattr(descriptor)
            try:
                tty.setcbreak(descriptor)
                while True:
                    key = sys.stdin.read(1)
                    if key in (" ", "q", "\x1b"):
                        estop("key")
                    elif key == "\n":
                        self._on_ground = True
            finally:
                termios.tcsetattr(descriptor, termios.TCSADRAIN, saved)

        self._key = threading.Thread(target=listen, daemon=True)
        self._key.start()

    def disarmed(self) -> None:
        pass  # the boards' time-outs act in real time

    def lower(self) -> None:
        if self._prompt is not None:
            return
        self._on_ground = False
        print("morti-hardware: lower the robot onto the treadmill, then press Enter", flush=True)
        if self._key is not None:  # the terminal's key listener takes the Enter
            self._prompt = self._key
            return

        def wait() -> None:
            sys.stdin.readline()
            self._on_ground = True

        self._prompt = threading.Thread(target=wait, daemon=True)
        self._prompt.start()

    @property
    def on_ground(self) -> bool:
        return self._on_ground

    def report(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        for bus in self.buses:
            bus.close()


def make_stand(options: HardwareOptions, robot: Any, seed: int = 0) -> Stand:
    """``backend.bus``: ``emulated`` gives the emulator on the composed robot, else the robot's
    own stand."""
    if options.bus == "emulated":
        from morti_hardware.emulator import Emulator

        return Emulator(options, robot, seed)
    return OperatorStand()
