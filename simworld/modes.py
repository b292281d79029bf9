"""Flight-mode encodings of the two autopilot flavours, as their real firmware puts them on the wire.

PX4 packs ``custom_mode`` as ``main_mode << 16 | sub_mode << 24`` (px4_custom_mode.h); the
ground-control clients (QGroundControl, MAVSDK, pymavlink's ``mode_mapping_px4``) decode it so.
ArduPilot Copter's ``custom_mode`` is the plain mode number (STABILIZE 0, GUIDED 4, LOITER 5, RTL 6,
LAND 9, BRAKE 17).

    >>> px4_custom_mode("OFFBOARD")
    393216
    >>> px4_mode_name(px4_custom_mode("AUTO.LOITER"))
    'AUTO.LOITER'
    >>> ARDUPILOT_MODES["GUIDED"]
    4
"""

from __future__ import annotations

from zenswarm.core.errors import ZenswarmError

#: PX4 main modes (px4_custom_mode.h)
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
#: PX4 AUTO sub-modes
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}

#: Modes the simulated PX4 implements (others are refused as not available without RC / mission).
PX4_SUPPORTED = ("OFFBOARD", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND", "AUTO.RTL")

#: ArduPilot Copter mode numbers.
ARDUPILOT_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                   "LAND": 9, "BRAKE": 17}
ARDUPILOT_SUPPORTED = ("GUIDED", "LOITER", "RTL", "LAND", "BRAKE", "STABILIZE")


def px4_custom_mode(name: str) -> int:
    main, _, sub = name.partition(".")
    if main not in PX4_MAIN or (sub and main != "AUTO") or (sub and sub not in PX4_AUTO_SUB):
        raise ZenswarmError(f"unknown PX4 mode {name!r}")
    return (PX4_MAIN[main] << 16) | ((PX4_AUTO_SUB[sub] if sub else 0) << 24)


def px4_mode_name(custom_mode: int) -> str | None:
    """Inverse of px4_custom_mode; None for a code PX4 does not define."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    names = {v: k for k, v in PX4_MAIN.items()}
    if main not in names:
        return None
    if names[main] != "AUTO":
        return names[main]
    subs = {v: k for k, v in PX4_AUTO_SUB.items()}
    return f"AUTO.{subs[sub]}" if sub in subs else None


def mode_from_command(flavour: str, param1: float, param2: float, param3: float) -> str | None:
    """Mode name asked by MAV_CMD_DO_SET_MODE (param1 base mode, param2 custom main/mode, param3 sub)."""
    try:
        main, sub = int(param2), int(param3) if param3 == param3 else 0  # NaN sub-mode -> 0
    except (ValueError, OverflowError):
        return None
    if flavour == "ardupilot":
        names = {v: k for k, v in ARDUPILOT_MODES.items()}
        return names.get(main)
    return px4_mode_name((main << 16) | (sub << 24))


def mode_from_custom(flavour: str, custom_mode: int) -> str | None:
    """Mode name from a SET_MODE message's custom_mode field."""
    if flavour == "ardupilot":
        return {v: k for k, v in ARDUPILOT_MODES.items()}.get(custom_mode)
    return px4_mode_name(custom_mode)


def custom_mode_of(flavour: str, name: str) -> int:
    return ARDUPILOT_MODES[name] if flavour == "ardupilot" else px4_custom_mode(name)
