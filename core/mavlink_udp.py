"""MAVLink over loopback UDP, shared by the simulated vehicles (simworld) and the bridge.

Every datagram carries whole MAVLink frames, so each is parsed on its own (see parse_datagram).
"""

from __future__ import annotations

HOST = "127.0.0.1"


def parse_datagram(parser, data: bytes) -> tuple[list, int]:
    """Parse one UDP datagram; returns (messages, number of bad frames).

    Over UDP every datagram carries whole frames, so the parser starts afresh on each one: a
    truncated or garbled datagram can never swallow the frames of the next.
    """
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = 8  # HEADER_LEN_V1 + 2, pymavlink's initial state
    parser.have_prefix_error = False
    bad = 0
    try:
        messages = parser.parse_buffer(data) or []
    except Exception:  # pymavlink raises MAVError on some malformed frames
        return [], 1
    good = [m for m in messages if m.get_type() != "BAD_DATA"]
    bad += len(messages) - len(good)
    if len(parser.buf) - parser.buf_index > 0:
        bad += 1  # an incomplete frame left over at the end of the datagram
    return good, bad
