"""bridge/frames.py against pymavlink: the same bytes out, the same fields in, None for the rest."""

import math
import random
import struct

import pytest
from pymavlink.dialects.v20 import common as mav

from zenswarm.bridge.frames import frame_id, local_position_ned, velocity_setpoint
from zenswarm.core.mavlink_udp import parse_datagram

F32_SPECIAL = [0.0, -0.0, 1e-40, -3.4e38, 3.4e38, math.inf, -math.inf, math.nan]


def f32(rng):
    """A float32 value: mostly ordinary, sometimes zero, denormal, huge, infinite or NaN."""
    if rng.random() < 0.3:
        return rng.choice(F32_SPECIAL)
    return struct.unpack("<f", struct.pack("<f", rng.uniform(-100, 100)))[0]


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def test_velocity_setpoint_is_byte_equal_to_pymavlink():
    rng = random.Random(7)
    for _ in range(3000):
        link = mav.MAVLink(None, srcSystem=rng.randrange(256), srcComponent=rng.randrange(256))
        link.seq = rng.randrange(256)
        args = (rng.choice([0, rng.randrange(2**32)]), rng.randrange(256), rng.choice([0, 1, rng.randrange(256)]),
                rng.choice([0, 1, rng.randrange(256)]), rng.choice([0, 3527, rng.randrange(2**16)]))
        v = [rng.choice([0.0, f32(rng)]) for _ in range(3)]
        expected = link.set_position_target_local_ned_encode(*args, 0, 0, 0, *v, 0, 0, 0, 0, 0).pack(link)
        assert velocity_setpoint(link, *args, *v) == expected, (args, v)


def test_velocity_setpoint_of_a_signing_link_is_pymavlink_s():
    link = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    link.signing.secret_key, link.signing.link_id, link.signing.sign_outgoing = bytes(32), 1, True
    link.signing.timestamp = 10
    data = velocity_setpoint(link, 5, 1, 1, 1, 3527, 0.1, 0.2, 0.0)
    assert data[2] & mav.MAVLINK_IFLAG_SIGNED and len(data) == 12 + data[1] + 13
    with pytest.raises(OverflowError):     # as pymavlink: a float32 cannot carry it
        velocity_setpoint(mav.MAVLink(None), 0, 1, 1, 1, 0, 1e300, 0.0, 0.0)


def pymavlink_fields(data):
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    messages, bad = parse_datagram(parser, data)
    if bad or len(messages) != 1 or messages[0].get_type() != "LOCAL_POSITION_NED":
        return None
    m = messages[0]
    return (m.get_srcSystem(), m.get_srcComponent(), m.time_boot_ms, m.x, m.y, m.z, m.vx, m.vy, m.vz)


def test_local_position_ned_reads_what_pymavlink_reads():
    rng = random.Random(11)
    kinds = {"valid": 0, "other": 0}
    for i in range(3000):
        src = mav.MAVLink(None, srcSystem=rng.randrange(256), srcComponent=rng.randrange(256))
        src.seq = rng.randrange(256)
        values = [rng.choice([0, rng.randrange(2**32)])] + [rng.choice([0.0, f32(rng)]) for _ in range(6)]
        data = bytearray(src.local_position_ned_encode(*values).pack(src))
        change = rng.randrange(8)
        if change == 1:     # a flipped bit anywhere
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        elif change == 2:   # cut short, or a byte more
            data = data[:rng.randrange(len(data))] if rng.random() < 0.5 else data + b"\0"
        elif change == 3:   # two frames in one datagram
            data += src.local_position_ned_encode(*values).pack(src)
        elif change == 4:   # another message, or garbage
            data = bytearray(rng.choice([src.heartbeat_encode(2, 12, 0, 0, 3, 3).pack(src),
                                         bytes(rng.randrange(256) for _ in range(rng.randrange(40)))]))
        elif change == 5:   # MAVLink 1
            data = bytearray(src.local_position_ned_encode(*values).pack(src, force_mavlink1=True))
        got, expected = local_position_ned(bytes(data)), pymavlink_fields(bytes(data))
        if got is None:
            # what falls through to pymavlink is what it would not read as one LOCAL_POSITION_NED, or
            # by design one of the rare cases it reads itself: two frames in a datagram, MAVLink 1
            assert expected is None or change in (3, 5), (i, change, expected)
            kinds["other"] += 1
        else:
            assert expected is not None and all(same(a, b) for a, b in zip(got, expected)), (i, got, expected)
            kinds["valid"] += 1
    assert kinds["valid"] > 1000 and kinds["other"] > 1000


def test_local_position_ned_of_a_signed_frame_is_left_to_pymavlink():
    src = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    src.signing.secret_key, src.signing.link_id, src.signing.sign_outgoing = bytes(32), 1, True
    src.signing.timestamp = 10
    assert local_position_ned(src.local_position_ned_encode(1, 1, 2, 3, 4, 5, 6).pack(src)) is None


def test_frame_id_names_the_one_message_pymavlink_reads():
    rng = random.Random(5)
    read = 0
    for i in range(2000):
        src = mav.MAVLink(None, srcSystem=rng.randrange(256), srcComponent=rng.randrange(256))
        msg = rng.choice([src.attitude_encode(rng.randrange(2**32), *(f32(rng) for _ in range(6))),
                          src.global_position_int_encode(rng.randrange(2**32), *(rng.randrange(-2**31, 2**31)
                                                         for _ in range(3)), 0, 0, 0, 0, rng.randrange(36000)),
                          src.sys_status_encode(*(rng.randrange(100) for _ in range(13))),
                          src.heartbeat_encode(2, 12, 0, rng.randrange(2**32), 3, 3)])
        data = bytearray(msg.pack(src))
        if rng.random() < 0.3:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        parser = mav.MAVLink(None)
        parser.robust_parsing = True
        messages, bad = parse_datagram(parser, bytes(data))
        got = frame_id(bytes(data))
        if got is not None:
            assert not bad and len(messages) == 1, (i, got)
            m = messages[0]
            assert got == (m.get_srcSystem(), m.get_srcComponent(), m.get_msgId()), (i, got)
            read += 1
        else:
            assert bad or not messages or messages[0].get_srcSystem() != src.srcSystem or data[0] != 0xFD, i
    assert read > 1000
