"""Every device's frame or register format round-trips, and a damaged frame is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from morti_hardware import frames
from morti_hardware.frames import FrameError, MotorReply
from morti_hardware.wiring import GEOMETRY


@pytest.mark.parametrize("hip,knee,hip_on,knee_on,seq", [
    (0.0, 0.0, False, False, 0), (12.345, 7.5, True, False, 255), (-3.2, 0.001, True, True, 17)])
def test_motor_request_round_trip(hip, knee, hip_on, knee_on, seq):
    frame = frames.encode_motor_request(hip, knee, hip_on, knee_on, seq)
    assert len(frame) == frames.MOTOR_FRAME_BYTES
    decoded = frames.decode_motor_request(frame)
    assert decoded.hip_a == pytest.approx(hip, abs=5e-4)
    assert decoded.knee_a == pytest.approx(knee, abs=5e-4)
    assert (decoded.hip_on, decoded.knee_on, decoded.seq) == (hip_on, knee_on, seq)


def test_motor_request_saturates_and_zeroes_nan():
    assert frames.decode_motor_request(frames.encode_motor_request(1e9, -1e9, 1, 1, 0)).hip_a \
        == pytest.approx(32.767)
    assert frames.decode_motor_request(
        frames.encode_motor_request(math.nan, 0, 1, 1, 0)).hip_a == 0.0


@pytest.mark.parametrize("counts", [0, 1, 4095, -4096, 32767, -32768, 40000])
def test_motor_reply_round_trip(counts):
    reply = MotorReply(frames.STATUS_HIP_ON | frames.STATUS_TIMED_OUT, -1.25, 2.5, counts,
                       -counts, 9)
    decoded = frames.decode_motor_reply(frames.encode_motor_reply(reply))
    wrapped = ((counts + 32768) % 65536) - 32768
    assert (decoded.status, decoded.hip_counts, decoded.seq) == (reply.status, wrapped, 9)
    assert decoded.knee_counts == ((-counts + 32768) % 65536) - 32768
    assert (decoded.hip_a, decoded.knee_a) == (pytest.approx(-1.25), pytest.approx(2.5))


def test_motor_frames_refuse_damage():
    frame = bytearray(frames.encode_motor_reply(MotorReply(0, 1.0, 1.0, 5, 5, 1)))
    frame[3] ^= 0x10
    with pytest.raises(FrameError, match="CRC"):
        frames.decode_motor_reply(bytes(frame))
    with pytest.raises(FrameError, match="header"):
        frames.decode_motor_reply(bytes(frames.MOTOR_FRAME_BYTES))
    with pytest.raises(FrameError, match="bytes"):
        frames.decode_motor_request(b"\xa5")


@pytest.mark.parametrize("counts", [0, 1, 2048, 4095])
def test_encoder_round_trip_and_parity(counts):
    frame = frames.encode_encoder(counts)
    assert frames.decode_encoder(frame) == counts
    flipped = (int.from_bytes(frame, "big") ^ 0x0100).to_bytes(2, "big")
    with pytest.raises(FrameError, match="parity"):
        frames.decode_encoder(flipped)
    with pytest.raises(FrameError, match="alarm"):
        frames.decode_encoder(frames.encode_encoder(counts, alarm=True))


@pytest.mark.parametrize("counts", [0, 7, 2048, 4095])
def test_rail_encoder_round_trip_and_status(counts):
    assert frames.decode_rail(frames.encode_rail(counts)) == counts
    with pytest.raises(FrameError, match="status"):
        frames.decode_rail(frames.encode_rail(counts, ok=False))
    damaged = (int.from_bytes(frames.encode_rail(counts), "big") ^ (1 << 20)).to_bytes(3, "big")
    with pytest.raises(FrameError, match="parity"):
        frames.decode_rail(damaged)


@pytest.mark.parametrize("kpa", [98.7, 100.0, 123.456, 0.0])
def test_pressure_round_trip(kpa):
    for new in (True, False):
        value, fresh = frames.decode_pressure(frames.encode_pressure(kpa, new))
        assert value == pytest.approx(kpa, abs=1 / 40960) and fresh is new


def test_hall_switches_and_mux():
    for pattern in ([True, False, False, True], [False] * 4, [True] * 4):
        assert frames.hall_switches(frames.gpiob_of(pattern)) == pattern
    assert [frames.mux_select(c) for c in range(4)] == [1, 2, 4, 8]


@pytest.mark.parametrize("current", [-10.0, -1.3, 0.0, 4.2, 12.4])
def test_adc_round_trip(current):
    for channel in range(4):
        assert frames.adc_channel(frames.encode_adc_request(channel)) == channel
    assert frames.decode_adc_reply(frames.encode_adc_reply(current)) == pytest.approx(
        current, abs=frames.ADC_VREF / frames.ADC_COUNTS / frames.ACS723_V_PER_A)


@pytest.mark.parametrize("speed", [0.0, 0.27, 1.5])
def test_treadmill_round_trip(speed):
    assert frames.decode_treadmill_request(frames.encode_treadmill_request(speed)) == \
        pytest.approx(speed, abs=1e-3)
    assert frames.decode_treadmill_reply(frames.encode_treadmill_reply(speed)) == \
        pytest.approx(speed, abs=1e-3)


def test_geometry_counts_round_trip():
    for angle in np.linspace(-3.0, 3.0, 13):
        counts = GEOMETRY.angle_to_counts(angle, GEOMETRY.knee_zero_counts)
        assert GEOMETRY.counts_to_angle(counts, GEOMETRY.knee_zero_counts) == pytest.approx(
            angle, abs=2 * math.pi / 4096)
    for height in (0.15, 0.25, 0.4):
        assert GEOMETRY.lever_height(GEOMETRY.lever_angle(height)) == pytest.approx(height)
