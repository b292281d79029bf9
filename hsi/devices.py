r"""Input devices for driving a leader: a scripted timed path and a virtual keyboard device.

A device is sampled once per control tick and returns its deflection (x, z) in metres of device
travel; the leader's velocity is ``device_gain`` times that (``haptics.device_velocity``, eqs. 7-8),
and the operator's rendered force (eqs. 9-10) comes back to it.

* ``ScriptedDevice`` replays a timed path file (TOML, ``points = [[t, x, z], ...]``): each row holds
  from its time until the next (sample and hold), so a leader that integrates the commanded
  velocity lands exactly where the script says. The scripted hand holds its deflection whatever
  force the device renders, like a user who pushes through the resistance.
* ``JoystickDevice`` reads a game controller's stick where one is present (/dev/input/js*), and
  like the keyboard device applies the force as resistance.
* ``KeyboardDevice`` is a virtual device with no motor: arrow keys / WASD step the deflection,
  space centres it, and the rendered force is applied as resistance, so the commanded deflection
  is the user's deflection plus the force (``haptics.resisted``): (1 - F/H) times what was asked.

    >>> d = ScriptedDevice(((0.0, 0.0, 0.0), (1.0, 0.01, 0.0), (3.0, 0.0, -0.02)))
    >>> d.sample(0.5), d.sample(1.0), d.sample(2.9), d.sample(10.0)
    ((0.0, 0.0), (0.01, 0.0), (0.01, 0.0), (0.0, -0.02))
    >>> k = KeyboardDevice(step=0.005)
    >>> for key in "dd w": _ = k.press(key)
    >>> k.deflection
    (0.0, 0.005)
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from zenswarm.core.config import load_toml
from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi.haptics import resisted


class PathFile(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A timed device path: rows [t_s, x_m, z_m], times increasing, first at t = 0 or later."""

    points: list[tuple[float, float, float]]


@dataclass(frozen=True)
class ScriptedDevice:
    points: tuple[tuple[float, float, float], ...]
    resists: bool = False            # a scripted hand pushes through the force

    def __post_init__(self):
        if not self.points:
            raise ZenswarmError("points: a device path needs at least one point [t, x, z]")
        times = [p[0] for p in self.points]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ZenswarmError("points: device path times must increase strictly")
        if not np.all(np.isfinite(np.asarray(self.points, dtype=float))):
            raise ZenswarmError("points: device path points must be finite")

    @property
    def end_time(self) -> float:
        return self.points[-1][0]

    def sample(self, t: float) -> tuple[float, float]:
        """The deflection held at time t (zero before the first row)."""
        k = bisect.bisect_right([p[0] for p in self.points], t) - 1
        return (0.0, 0.0) if k < 0 else (self.points[k][1], self.points[k][2])

    def command(self, t: float, force_xz) -> tuple[float, float]:
        """What moves the leader: the scripted deflection, unaffected by the force."""
        return self.sample(t)


def load_path(path: str | Path) -> ScriptedDevice:
    return ScriptedDevice(tuple(tuple(float(v) for v in p) for p in load_toml(path, PathFile).points))


def path_through_marks(start, marks, speed: float, device_gain: float, pause: float = 1.0,
                       t0: float = 1.0) -> ScriptedDevice:
    """A script that drives a leader from ``start`` straight to each mark in turn at ``speed``,
    pausing ``pause`` seconds on each (exact for a leader integrating gain * deflection)."""
    rows, t, here = [(0.0, 0.0, 0.0)], t0, np.asarray(start, dtype=float)
    for mark in marks:
        mark = np.asarray(mark, dtype=float)
        step = mark - here
        length = float(np.linalg.norm(step))
        if length > 0:
            direction = step / length * speed / device_gain
            rows.append((round(t, 6), float(direction[0]), float(direction[1])))
            t += length / speed
        rows.append((round(t, 6), 0.0, 0.0))
        t += pause
        here = mark
    return ScriptedDevice(tuple(rows))


def write_path(device: ScriptedDevice, path: str | Path) -> None:
    lines = ["# Timed device path: [t_s, x_m, z_m], each row held until the next.", "points = ["]
    lines += [f"  [{t:.6g}, {x:.9g}, {z:.9g}]," for t, x, z in device.points]
    Path(path).write_text("\n".join(lines + ["]", ""]))


KEYS = {"w": (0, 1), "up": (0, 1), "s": (0, -1), "down": (0, -1), "a": (-1, 0), "left": (-1, 0),
        "d": (1, 0), "right": (1, 0)}


@dataclass
class KeyboardDevice:
    """Arrow keys / WASD step the deflection by ``step`` (capped at ``limit``); space centres it."""

    step: float = 0.005
    limit: float = 0.03
    deflection: tuple[float, float] = field(default=(0.0, 0.0))
    resists: bool = True

    def press(self, key: str) -> tuple[float, float]:
        if key in (" ", "space"):
            self.deflection = (0.0, 0.0)
        elif key in KEYS:
            dx, dz = KEYS[key]
            x = float(np.clip(self.deflection[0] + dx * self.step, -self.limit, self.limit))
            z = float(np.clip(self.deflection[1] + dz * self.step, -self.limit, self.limit))
            self.deflection = (round(x, 12) + 0.0, round(z, 12) + 0.0)
        return self.deflection

    def sample(self, t: float) -> tuple[float, float]:
        return self.deflection

    def command(self, t: float, force_xz) -> tuple[float, float]:
        """A motorless device: the force resists the commanded deflection."""
        net = resisted(self.deflection, force_xz)
        return float(net[0]), float(net[1])


# --- a game controller, where one is present (Linux joystick API, no extra dependency) -------------

JS_EVENT = np.dtype([("time_ms", "<u4"), ("value", "<i2"), ("type", "u1"), ("number", "u1")])
JS_BUTTON, JS_AXIS, JS_INIT = 0x01, 0x02, 0x80


def parse_js_events(data: bytes) -> list[tuple[int, int, int]]:
    """(type without the init flag, number, value) of each whole 8-byte ``struct js_event``.

    >>> raw = np.array([(0, 16384, JS_AXIS, 0), (0, -32767, JS_AXIS | JS_INIT, 1)], dtype=JS_EVENT).tobytes()
    >>> parse_js_events(raw)
    [(2, 0, 16384), (2, 1, -32767)]
    """
    n = len(data) // JS_EVENT.itemsize
    events = np.frombuffer(data[: n * JS_EVENT.itemsize], dtype=JS_EVENT)
    return [(int(e["type"]) & ~JS_INIT, int(e["number"]), int(e["value"])) for e in events]


def find_joystick() -> str | None:
    """The first /dev/input/js* device, or None when no controller is present."""
    found = sorted(Path("/dev/input").glob("js*")) if Path("/dev/input").is_dir() else []
    return str(found[0]) if found else None


@dataclass
class JoystickDevice:
    """A game controller's left stick as the device: full tilt = ``limit`` of deflection, a dead zone
    around the centre; stick up is +z (the kernel reports it negative). Motorless like the keyboard
    device: the force is applied as resistance. ``poll`` reads whatever events are waiting."""

    path: str
    limit: float = 0.03
    dead_zone: float = 0.1
    deflection: tuple[float, float] = field(default=(0.0, 0.0))
    resists: bool = True

    def __post_init__(self):
        import os

        try:
            self._fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as exc:
            raise ZenswarmError(f"cannot open game controller {self.path}: {exc.strerror}") from None
        self._axes = [0.0, 0.0]

    def poll(self) -> tuple[float, float]:
        import os

        try:
            data = os.read(self._fd, 64 * JS_EVENT.itemsize)
        except BlockingIOError:
            data = b""
        for kind, number, value in parse_js_events(data):
            if kind == JS_AXIS and number in (0, 1):
                a = value / 32767.0
                self._axes[number] = 0.0 if abs(a) < self.dead_zone else a
        self.deflection = (self.limit * self._axes[0] + 0.0, -self.limit * self._axes[1] + 0.0)
        return self.deflection

    def sample(self, t: float) -> tuple[float, float]:
        return self.poll()

    def command(self, t: float, force_xz) -> tuple[float, float]:
        net = resisted(self.poll(), force_xz)
        return float(net[0]), float(net[1])

    def close(self) -> None:
        import os

        os.close(self._fd)
