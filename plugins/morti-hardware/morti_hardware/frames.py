"""Every device's frame or register format, in one place: encode what the host sends, decode
what it reads (and the other way round for the emulator). A lab with other parts swaps them here.

Formats the paper gives by part number follow those parts (AEAT-8800 SSI word, AS5311 SSI word,
MCP23017 and TCA9548A registers). Where the paper gives no format (its custom motor drivers, the
FootTile's pressure sensor registers, the ADC behind the ACS723, the treadmill's controller and
the lever's pitch and height sensors) the format below is an assumption, marked ASSUMPTION.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

# -- CRC-8 (polynomial 0x07, init 0), for the assumed motor-driver and treadmill frames -------

_CRC_TABLE = []
for _byte in range(256):
    _crc = _byte
    for _ in range(8):
        _crc = ((_crc << 1) ^ 0x07) & 0xFF if _crc & 0x80 else (_crc << 1) & 0xFF
    _CRC_TABLE.append(_crc)


def crc8(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc = _CRC_TABLE[crc ^ byte]
    return crc


class FrameError(ValueError):
    """A frame that does not decode: wrong header, CRC, parity or length."""


# -- Motor driver board (one per leg: hip and knee motor). ASSUMPTION ------------------------
# SPI mode 0, 12-byte full-duplex transfer. The board answers the request of the same transfer.
# Request: 0xA5, flags (bit0 hip enable, bit1 knee enable), hip current (int16, mA, big
#          endian), knee current (int16, mA), sequence number (uint8), 4 zero bytes, CRC-8 of
#          bytes 0..10.
# Reply:   0x5A, status (bit0 hip on, bit1 knee on, bit2 timed out: no valid frame within the
#          board's own time-out, which switched its outputs off), hip and knee phase current
#          (int16, mA), hip and knee rotor position (int16, counts of 4096 per rotor turn,
#          wrapping), echoed sequence number, CRC-8 of bytes 0..10.

MOTOR_FRAME_BYTES = 12
MOTOR_REQUEST, MOTOR_REPLY = 0xA5, 0x5A
ROTOR_COUNTS = 4096
STATUS_HIP_ON, STATUS_KNEE_ON, STATUS_TIMED_OUT = 0x01, 0x02, 0x04
_INT16 = 32767


def _milliamps(current: float) -> int:
    """A (float) to saturated int16 mA."""
    value = int(round(current * 1000.0)) if current == current else 0
    return max(-_INT16, min(_INT16, value))


def encode_motor_request(hip_a: float, knee_a: float, hip_on: bool, knee_on: bool,
                         seq: int) -> bytes:
    flags = (1 if hip_on else 0) | (2 if knee_on else 0)
    body = struct.pack(">BBhhB4x", MOTOR_REQUEST, flags, _milliamps(hip_a), _milliamps(knee_a),
                       seq & 0xFF)
    return body + bytes([crc8(body)])


@dataclass
class MotorRequest:
    hip_a: float
    knee_a: float
    hip_on: bool
    knee_on: bool
    seq: int


def decode_motor_request(frame: bytes) -> MotorRequest:
    _check(frame, MOTOR_FRAME_BYTES, MOTOR_REQUEST, "motor request")
    _, flags, hip, knee, seq = struct.unpack(">BBhhB4x", frame[:11])
    return MotorRequest(hip / 1000.0, knee / 1000.0, bool(flags & 1), bool(flags & 2), seq)


@dataclass
class MotorReply:
    status: int
    hip_a: float
    knee_a: float
    hip_counts: int
    knee_counts: int
    seq: int


def encode_motor_reply(reply: MotorReply) -> bytes:
    body = struct.pack(">BBhhhhB", MOTOR_REPLY, reply.status, _milliamps(reply.hip_a),
                       _milliamps(reply.knee_a), _wrap16(reply.hip_counts),
                       _wrap16(reply.knee_counts), reply.seq & 0xFF)
    return body + bytes([crc8(body)])


def decode_motor_reply(frame: bytes) -> MotorReply:
    _check(frame, MOTOR_FRAME_BYTES, MOTOR_REPLY, "motor reply")
    _, status, hip, knee, hip_pos, knee_pos, seq = struct.unpack(">BBhhhhB", frame[:11])
    return MotorReply(status, hip / 1000.0, knee / 1000.0, hip_pos, knee_pos, seq)


def _wrap16(counts: int) -> int:
    return ((int(counts) + 32768) % 65536) - 32768


def _check(frame: bytes, length: int, header: int, what: str) -> None:
    if len(frame) != length:
        raise FrameError(f"{what}: {len(frame)} bytes, expected {length}")
    if frame[0] != header:
        raise FrameError(f"{what}: header 0x{frame[0]:02x}, expected 0x{header:02x}")
    if crc8(frame[:-1]) != frame[-1]:
        raise FrameError(f"{what}: CRC mismatch")


# -- AEAT-8800 rotary encoder (knee, ankle, treadmill roller; ASSUMPTION: also the lever's
# pitch and height sensors). SSI read as 2 SPI bytes: bits 15..4 the 12-bit angle (MSB first),
# bit 3 an alarm (magnet out of range), bits 2..1 zero, bit 0 even parity over bits 15..1.

ENCODER_COUNTS = 4096
ENCODER_BYTES = 2


def encode_encoder(counts: int, alarm: bool = False) -> bytes:
    word = ((int(counts) % ENCODER_COUNTS) << 4) | (0x8 if alarm else 0)
    word |= _parity(word >> 1)
    return word.to_bytes(2, "big")


def decode_encoder(frame: bytes) -> int:
    """The 12-bit count; :class:`FrameError` on a parity error or an alarm."""
    if len(frame) != ENCODER_BYTES:
        raise FrameError(f"encoder: {len(frame)} bytes, expected {ENCODER_BYTES}")
    word = int.from_bytes(frame, "big")
    if _parity(word >> 1) != word & 1:
        raise FrameError("encoder: parity error")
    if word & 0x8:
        raise FrameError("encoder: magnet alarm")
    return word >> 4


def _parity(value: int) -> int:
    return bin(value).count("1") & 1


# -- AS5311 linear encoder of the rail: SSI, 18 bits read as 3 SPI bytes (the last 6 bits
# zero): D11..D0 (position inside one 2 mm pole pair), OCF, COF, LIN, MagINC, MagDEC, even
# parity over the 17 bits before it. Valid: OCF=1, COF=0, LIN=0.

RAIL_COUNTS = 4096
RAIL_POLE_M = 0.002
RAIL_BYTES = 3


def encode_rail(counts: int, ok: bool = True) -> bytes:
    status = 0b10000 if ok else 0b01000  # OCF set when fine, COF (overflow) set when not
    word = ((int(counts) % RAIL_COUNTS) << 5) | status
    word = (word << 1) | _parity(word)
    return (word << 6).to_bytes(3, "big")


def decode_rail(frame: bytes) -> int:
    if len(frame) != RAIL_BYTES:
        raise FrameError(f"rail encoder: {len(frame)} bytes, expected {RAIL_BYTES}")
    word = int.from_bytes(frame, "big") >> 6
    if _parity(word >> 1) != word & 1:
        raise FrameError("rail encoder: parity error")
    status = (word >> 1) & 0x1F
    if not status & 0b10000 or status & 0b01100:
        raise FrameError(f"rail encoder: status 0b{status:05b} (OCF, COF, LIN, INC, DEC)")
    return word >> 6


# -- MCP23017 GPIO expander (I2C, BANK=0): the DRV5023 hall switches of the hips on GPB0..3,
# active low (open drain, pulled up). Register addresses from the datasheet.

MCP23017_ADDRESS = 0x20
MCP23017_IODIRB = 0x01
MCP23017_GPPUB = 0x0D
MCP23017_GPIOB = 0x13


def hall_switches(gpiob: int) -> list[bool]:
    """Which hips' hall switches see their magnet (bit low), FL, FR, HL, HR."""
    return [not (gpiob >> leg) & 1 for leg in range(4)]


def gpiob_of(active: list[bool]) -> int:
    return 0xFF & ~sum(1 << leg for leg, on in enumerate(active) if on)


# -- TCA9548A I2C multiplexer: one byte written, bit n enables channel n (FootTile n).

TCA9548A_ADDRESS = 0x70


def mux_select(channel: int) -> int:
    return 1 << channel


# -- FootTile pressure sensor behind the multiplexer. ASSUMPTION: LPS22HB-like register map at
# 0x5C: STATUS (0x27, bit0 P_DA: a new conversion since the last read), PRESS_OUT_XL/L/H
# (0x28..0x2A, 24-bit two's complement, 4096 LSB per hPa). One 4-byte block read from 0x27.

PRESSURE_ADDRESS = 0x5C
PRESSURE_STATUS = 0x27
PRESSURE_BLOCK = 4
_LSB_PER_KPA = 40960.0


def encode_pressure(kpa: float, new_data: bool) -> bytes:
    raw = int(round(kpa * _LSB_PER_KPA)) & 0xFFFFFF
    return bytes([1 if new_data else 0, raw & 0xFF, (raw >> 8) & 0xFF, (raw >> 16) & 0xFF])


def decode_pressure(block: bytes) -> tuple[float, bool]:
    """(kPa, new data) of a 4-byte block read from STATUS on."""
    if len(block) != PRESSURE_BLOCK:
        raise FrameError(f"pressure sensor: {len(block)} bytes, expected {PRESSURE_BLOCK}")
    raw = block[1] | (block[2] << 8) | (block[3] << 16)
    if raw & 0x800000:
        raw -= 1 << 24
    return raw / _LSB_PER_KPA, bool(block[0] & 1)


# -- ACS723 current sensors (one per motor-driver board's input). ASSUMPTION: read through an
# MCP3204 12-bit SPI ADC (5 V reference), channel n = board n; single-ended request
# [0x06, ch << 6, 0], reply bits 11..8 in byte 1's low nibble, 7..0 in byte 2. ACS723-10AB:
# 2.5 V at 0 A, 200 mV/A.

ADC_BYTES = 3
ADC_COUNTS = 4096
ADC_VREF = 5.0
ACS723_ZERO_V = 2.5
ACS723_V_PER_A = 0.2


def encode_adc_request(channel: int) -> bytes:
    return bytes([0x06 | (channel >> 2), (channel & 3) << 6, 0])


def adc_channel(request: bytes) -> int:
    return ((request[0] & 1) << 2) | (request[1] >> 6)


def encode_adc_reply(current_a: float) -> bytes:
    volts = ACS723_ZERO_V + ACS723_V_PER_A * current_a
    counts = max(0, min(ADC_COUNTS - 1, int(round(volts / ADC_VREF * ADC_COUNTS))))
    return bytes([0, counts >> 8, counts & 0xFF])


def decode_adc_reply(reply: bytes) -> float:
    """The board's input current, A."""
    if len(reply) != ADC_BYTES:
        raise FrameError(f"ADC: {len(reply)} bytes, expected {ADC_BYTES}")
    counts = ((reply[1] & 0x0F) << 8) | reply[2]
    return (counts * ADC_VREF / ADC_COUNTS - ACS723_ZERO_V) / ACS723_V_PER_A


# -- Treadmill motor controller (the amc DPCANIE, over a CAN bridge on SPI). ASSUMPTION: an
# 8-byte frame 0x54, command (0x01 set belt speed), speed (int16, mm/s), 3 zero bytes, CRC-8;
# reply 0x55, status (bit0 enabled), the speed it runs now (int16, mm/s), 3 zero bytes, CRC-8.

TREADMILL_BYTES = 8
TREADMILL_REQUEST, TREADMILL_REPLY = 0x54, 0x55


def encode_treadmill_request(speed_m_s: float) -> bytes:
    body = struct.pack(">BBh3x", TREADMILL_REQUEST, 0x01, _milliamps(speed_m_s))
    return body + bytes([crc8(body)])


def decode_treadmill_request(frame: bytes) -> float:
    _check(frame, TREADMILL_BYTES, TREADMILL_REQUEST, "treadmill request")
    return struct.unpack(">BBh3x", frame[:7])[2] / 1000.0


def encode_treadmill_reply(speed_m_s: float, enabled: bool = True) -> bytes:
    body = struct.pack(">BBh3x", TREADMILL_REPLY, 1 if enabled else 0, _milliamps(speed_m_s))
    return body + bytes([crc8(body)])


def decode_treadmill_reply(frame: bytes) -> float:
    _check(frame, TREADMILL_BYTES, TREADMILL_REPLY, "treadmill reply")
    return struct.unpack(">BBh3x", frame[:7])[2] / 1000.0
