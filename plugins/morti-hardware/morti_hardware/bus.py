"""The bus interfaces the drivers talk through, and their implementations on the robot's
computer: SPI (spidev, chip selects on gpiod lines) and I2C (smbus2). The emulator implements the
same interfaces. A failed transfer raises :class:`OSError`, as the kernel drivers do.
"""

from __future__ import annotations

from typing import Any, Protocol

from morti_hardware import wiring


class SpiBus(Protocol):
    def transfer(self, device: int, data: bytes) -> bytes:
        """Full duplex: ``len(data)`` bytes out to ``device``, as many in."""
        ...

    def close(self) -> None: ...


class I2cBus(Protocol):
    def write_byte(self, address: int, value: int) -> None: ...

    def write_byte_data(self, address: int, register: int, value: int) -> None: ...

    def read_byte_data(self, address: int, register: int) -> int: ...

    def read_block(self, address: int, register: int, length: int) -> bytes: ...

    def close(self) -> None: ...


class SpidevBus:
    """One SPI bus, its chip selects driven as GPIO lines (``no_cs``), active low."""

    def __init__(self, bus: int, chip_select_lines: tuple[int, ...]) -> None:
        try:
            import gpiod
            import spidev
        except ImportError as error:
            raise RuntimeError(
                f"backend.bus=spi needs the robot's bus libraries: pip install "
                f"'morti-hardware[pi]' ({error})") from None
        self._spi = spidev.SpiDev()
        self._spi.open(bus, 0)
        self._spi.mode = 0
        self._spi.max_speed_hz = wiring.SPI_HZ
        self._spi.no_cs = True
        settings = gpiod.LineSettings(direction=gpiod.line.Direction.OUTPUT,
                                      output_value=gpiod.line.Value.ACTIVE)
        self._lines: Any = gpiod.request_lines(
            wiring.GPIO_CHIP, consumer="morti-hardware",
            config={line: settings for line in chip_select_lines})
        self._chip_selects = chip_select_lines
        self._active, self._inactive = gpiod.line.Value.INACTIVE, gpiod.line.Value.ACTIVE

    def transfer(self, device: int, data: bytes) -> bytes:
        line = self._chip_selects[device]
        self._lines.set_value(line, self._active)
        try:
            return bytes(self._spi.xfer2(list(data)))
        finally:
            self._lines.set_value(line, self._inactive)

    def close(self) -> None:
        self._spi.close()
        self._lines.release()


class Smbus2Bus:
    """One I2C bus through smbus2."""

    def __init__(self, bus: int) -> None:
        try:
            from smbus2 import SMBus
        except ImportError as error:
            raise RuntimeError(
                f"backend.bus=spi needs smbus2 for the I2C devices: pip install "
                f"'morti-hardware[pi]' ({error})") from None
        self._bus = SMBus(bus)

    def write_byte(self, address: int, value: int) -> None:
        self._bus.write_byte(address, value)

    def write_byte_data(self, address: int, register: int, value: int) -> None:
        self._bus.write_byte_data(address, register, value)

    def read_byte_data(self, address: int, register: int) -> int:
        return int(self._bus.read_byte_data(address, register))

    def read_block(self, address: int, register: int, length: int) -> bytes:
        return bytes(self._bus.read_i2c_block_data(address, register, length))

    def close(self) -> None:
        self._bus.close()
