"""The few autopilot parameters the simulation honours, served by the MAVLink parameter protocol.

Clients use them (MAVSDK's ``set_takeoff_altitude`` writes PX4's MIS_TAKEOFF_ALT, for instance),
so the simulated vehicle answers PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET with
PARAM_VALUE as the firmware does; an unknown name gets no PARAM_VALUE (as PX4), and the client
times out with its own error.

    >>> table = ParamTable.for_flavour("px4", takeoff_alt_m=2.5, offboard_loss_s=1.0)
    >>> table.get("MIS_TAKEOFF_ALT")
    2.5
    >>> table.set("MIS_TAKEOFF_ALT", 4.0), table.set("NO_SUCH", 1.0)
    (True, False)
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav


class ParamTable:
    def __init__(self, values: dict[str, float]):
        self.names = list(values)
        self.values = dict(values)

    @staticmethod
    def for_flavour(flavour: str, takeoff_alt_m: float, offboard_loss_s: float) -> "ParamTable":
        if flavour == "ardupilot":
            return ParamTable({"PILOT_TKOFF_ALT": takeoff_alt_m * 100.0, "LAND_SPEED": 70.0,
                               "WPNAV_SPEED": 100.0, "SYSID_THISMAV": 1.0})
        return ParamTable({"MIS_TAKEOFF_ALT": takeoff_alt_m, "COM_OF_LOSS_T": offboard_loss_s,
                           "COM_DISARM_LAND": 2.0, "MPC_LAND_SPEED": 0.7, "MPC_XY_VEL_MAX": 12.0})

    def get(self, name: str) -> float | None:
        return self.values.get(name)

    def set(self, name: str, value: float) -> bool:
        if name not in self.values or not math.isfinite(value):
            return False
        self.values[name] = float(value)
        return True

    def value_message(self, encoder, name: str):
        index = self.names.index(name)
        return encoder.mav.param_value_encode(name.encode(), self.values[name], mav.MAV_PARAM_TYPE_REAL32,
                                              len(self.names), index)

    def handle(self, msg, encoder) -> list:
        """Replies to one parameter-protocol message."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_message(encoder, n) for n in self.names]
        if kind == "PARAM_REQUEST_READ":
            name = _name(msg.param_id)
            if msg.param_index >= 0:
                name = self.names[msg.param_index] if msg.param_index < len(self.names) else None
            return [self.value_message(encoder, name)] if name in self.values else []
        if kind == "PARAM_SET":
            name = _name(msg.param_id)
            return [self.value_message(encoder, name)] if self.set(name, msg.param_value) else []
        return []


def _name(param_id) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode(errors="replace")
    return param_id.rstrip("\x00")
