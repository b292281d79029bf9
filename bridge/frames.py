"""The bridge's two hot MAVLink frames, without building a pymavlink message object.

At 200 vehicles the bridge parses ~4,000 LOCAL_POSITION_NED a second and sends ~2,000
SET_POSITION_TARGET_LOCAL_NED; pymavlink's generic parse (29 us a datagram) and encode + pack
(25 us a setpoint) were a third of its CPU. Both frames are laid out here as pymavlink lays them
out (MAVLink 2, unsigned: header, payload with its trailing zero bytes cut, CRC-16/MCRF4XX over
header and payload plus the message's CRC_EXTRA), with pymavlink's own CRC (``mav.x25crc``) and
its own payload ``struct`` (the message class's ``unpacker``). tests/test_bridge_frames.py checks
byte equality against pymavlink's encode + pack, and equal fields against its parser, on random
values and frames.

``frame_id`` reads which message a datagram carries, so that the bridge counts the ones it
ignores (ATTITUDE at 10 Hz and GLOBAL_POSITION_INT at 5 Hz from every vehicle: two in five of all
datagrams) without decoding them. Anything else (MAVLink 1, signed frames, more than one frame in
a datagram, a bad CRC, a message pymavlink's dialect does not know) is not handled here: both
return None and the caller hands the datagram to pymavlink (core/mavlink_udp.py), which also
counts what is bad.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mav

_HEADER = struct.Struct("<BBBBBBBHB")   # magic, len, incompat, compat, seq, sysid, compid, msgid (24 bit)
_CRC = struct.Struct("<H")
_MAGIC_V2 = 0xFD
_EXTRA = [bytes([b]) for b in range(256)]

_SETPOINT = mav.MAVLink_set_position_target_local_ned_message
_SETPOINT_EXTRA = _EXTRA[_SETPOINT.crc_extra]
_LOCAL = mav.MAVLink_local_position_ned_message
_LOCAL_SIZE = _LOCAL.unpacker.size
_LOCAL_ID = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED


def _frame(link_mav, msg_id: int, crc_extra: bytes, payload: bytes) -> bytes:
    """One unsigned MAVLink 2 frame from ``link_mav``'s system, component and sequence number."""
    body = payload.rstrip(b"\0") or payload[:1]   # MAVLink 2 cuts trailing zeros, keeps one byte
    header = _HEADER.pack(_MAGIC_V2, len(body), 0, 0, link_mav.seq, link_mav.srcSystem, link_mav.srcComponent,
                          msg_id & 0xFFFF, msg_id >> 16)
    return header + body + _CRC.pack(mav.x25crc(header[1:] + body + crc_extra).crc)


def velocity_setpoint(link_mav, time_boot_ms: int, target_system: int, target_component: int,
                      coordinate_frame: int, type_mask: int, vx: float, vy: float, vz: float) -> bytes:
    """SET_POSITION_TARGET_LOCAL_NED carrying a velocity only (position, acceleration, yaw zero),
    as ``link_mav.set_position_target_local_ned_encode(...).pack(link_mav)`` packs it; a signing
    link packs through pymavlink (the signature needs its state)."""
    if link_mav.signing.sign_outgoing:
        return link_mav.set_position_target_local_ned_encode(
            time_boot_ms, target_system, target_component, coordinate_frame, type_mask,
            0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0).pack(link_mav)
    payload = _SETPOINT.unpacker.pack(time_boot_ms, 0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0, type_mask,
                                      target_system, target_component, coordinate_frame)
    return _frame(link_mav, mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED, _SETPOINT_EXTRA, payload)


def frame_id(data: bytes) -> tuple[int, int, int] | None:
    """``(system, component, message id)`` of a datagram that is exactly one unsigned MAVLink 2
    frame, of a message the dialect knows, with a valid CRC; None for anything else."""
    if len(data) < 13 or data[0] != _MAGIC_V2 or data[2] != 0 or len(data) != 12 + data[1]:
        return None
    msg_id = data[7] | (data[8] << 8) | (data[9] << 16)
    kind = mav.mavlink_map.get(msg_id)
    if kind is None or data[1] > kind.unpacker.size:
        return None
    if mav.x25crc(data[1:-2] + _EXTRA[kind.crc_extra]).crc != data[-2] | (data[-1] << 8):   # CRC over all in one call
        return None
    return data[5], data[6], msg_id


def local_position_ned(data: bytes) -> tuple | None:
    """``(system, component, time_boot_ms, x, y, z, vx, vy, vz)`` of a datagram that is exactly one
    valid unsigned MAVLink 2 LOCAL_POSITION_NED frame; None for anything else (pymavlink's turn)."""
    head = frame_id(data)
    if head is None or head[2] != _LOCAL_ID:
        return None
    return (head[0], head[1], *unpack_local_position_ned(data))


def unpack_local_position_ned(data: bytes) -> tuple:
    """The fields of a LOCAL_POSITION_NED frame ``frame_id`` has checked (MAVLink 2 cut its
    trailing zero bytes: they are put back)."""
    payload = data[10:-2]
    return _LOCAL.unpacker.unpack(payload + bytes(_LOCAL_SIZE - len(payload)))
