"""One small driver per device of the robot (S1), each over a bus interface (:mod:`bus`) and
the formats of :mod:`frames`. A frame that does not decode comes back as ``None`` (the watchdog
counts it); a bus that fails raises :class:`OSError`.
"""

from __future__ import annotations

from morti_hardware import frames, wiring
from morti_hardware.bus import I2cBus, SpiBus
from morti_hardware.frames import FrameError, MotorReply


class Unwrapper:
    """Counts of a wrapping sensor to a continuous count (valid while it moves less than half a
    wrap between two reads)."""

    def __init__(self, wrap: int) -> None:
        self.wrap, self._last, self.total = wrap, None, 0

    def reset(self, counts: int) -> None:
        self._last, self.total = counts, 0

    def update(self, counts: int) -> int:
        if self._last is None:
            self.reset(counts)
            return 0
        half = self.wrap // 2
        self.total += (counts - self._last + half) % self.wrap - half
        self._last = counts
        return self.total


class MotorBoards:
    """The four motor-driver boards (hip and knee motor of one leg each), behind the 74HC125
    chip-select buffers on SPI bus 0."""

    def __init__(self, spi: SpiBus, devices: tuple[int, ...] = wiring.MOTOR_DEVICES) -> None:
        self.spi, self.devices = spi, devices
        self._seq = 0

    def exchange(self, leg: int, hip_a: float, knee_a: float, hip_on: bool,
                 knee_on: bool) -> MotorReply | None:
        """Send one leg's set-points; its board's reply, None when the frame was lost."""
        self._seq = (self._seq + 1) & 0xFF
        request = frames.encode_motor_request(hip_a, knee_a, hip_on, knee_on, self._seq)
        reply = self.spi.transfer(self.devices[leg], request)
        try:
            decoded = frames.decode_motor_reply(reply)
        except FrameError:
            return None
        return decoded if decoded.seq == self._seq else None

    def off(self) -> None:
        """Zero current, outputs disabled, every board (raises on a bus error)."""
        for leg in range(len(self.devices)):
            self.exchange(leg, 0.0, 0.0, False, False)


class Encoder:
    """An AEAT-8800 on the sensor bus: its 12-bit count, None on a parity error or alarm."""

    def __init__(self, spi: SpiBus, device: int) -> None:
        self.spi, self.device = spi, device

    def read(self) -> int | None:
        try:
            return frames.decode_encoder(self.spi.transfer(self.device, bytes(2)))
        except FrameError:
            return None


class RailEncoder:
    """The rail's AS5311: displacement (m) from the position at its reset, None on a bad word."""

    def __init__(self, spi: SpiBus, device: int = wiring.RAIL_ENCODER) -> None:
        self.spi, self.device = spi, device
        self.unwrap = Unwrapper(frames.RAIL_COUNTS)

    def read_counts(self) -> int | None:
        try:
            return frames.decode_rail(self.spi.transfer(self.device, bytes(3)))
        except FrameError:
            return None

    def zero(self) -> bool:
        counts = self.read_counts()
        if counts is not None:
            self.unwrap.reset(counts)
        return counts is not None

    def read(self) -> float | None:
        counts = self.read_counts()
        if counts is None:
            return None
        return self.unwrap.update(counts) * frames.RAIL_POLE_M / frames.RAIL_COUNTS


class Roller:
    """The treadmill's speed encoder (AEAT-8800 on a roller): belt travel (m) since its reset."""

    def __init__(self, spi: SpiBus, radius_m: float, device: int = wiring.ROLLER_ENCODER) -> None:
        self.encoder = Encoder(spi, device)
        self.unwrap = Unwrapper(frames.ENCODER_COUNTS)
        self.metres_per_count = 2.0 * 3.141592653589793 * radius_m / frames.ENCODER_COUNTS

    def zero(self) -> bool:
        counts = self.encoder.read()
        if counts is not None:
            self.unwrap.reset(counts)
        return counts is not None

    def read(self) -> float | None:
        counts = self.encoder.read()
        if counts is None:
            return None
        return self.unwrap.update(counts) * self.metres_per_count


class HallSwitches:
    """The hips' DRV5023 switches on the MCP23017's port B."""

    def __init__(self, i2c: I2cBus, address: int = frames.MCP23017_ADDRESS) -> None:
        self.i2c, self.address = i2c, address

    def configure(self) -> None:
        self.i2c.write_byte_data(self.address, frames.MCP23017_IODIRB, 0xFF)
        self.i2c.write_byte_data(self.address, frames.MCP23017_GPPUB, 0x0F)

    def read(self) -> list[bool]:
        return frames.hall_switches(self.i2c.read_byte_data(self.address, frames.MCP23017_GPIOB))


class FootTiles:
    """Four FootTile pressure sensors behind the TCA9548A multiplexer."""

    def __init__(self, i2c: I2cBus, mux: int = frames.TCA9548A_ADDRESS,
                 sensor: int = frames.PRESSURE_ADDRESS) -> None:
        self.i2c, self.mux, self.sensor = i2c, mux, sensor

    def read(self, leg: int) -> tuple[float, bool]:
        """(pressure kPa, a new conversion since the last read) of one foot."""
        self.i2c.write_byte(self.mux, frames.mux_select(leg))
        block = self.i2c.read_block(self.sensor, frames.PRESSURE_STATUS, frames.PRESSURE_BLOCK)
        return frames.decode_pressure(block)


class CurrentSensors:
    """The ACS723 input-current sensors of the four boards, through the ADC."""

    def __init__(self, spi: SpiBus, device: int = wiring.ADC) -> None:
        self.spi, self.device = spi, device

    def read(self, board: int) -> float:
        reply = self.spi.transfer(self.device, frames.encode_adc_request(board))
        return frames.decode_adc_reply(reply)


class Treadmill:
    """The treadmill's motor controller: set the belt speed; the speed it reports, None when
    the frame was lost."""

    def __init__(self, spi: SpiBus, device: int = wiring.TREADMILL) -> None:
        self.spi, self.device = spi, device

    def set_speed(self, speed_m_s: float) -> float | None:
        reply = self.spi.transfer(self.device, frames.encode_treadmill_request(speed_m_s))
        try:
            return frames.decode_treadmill_reply(reply)
        except FrameError:
            return None
