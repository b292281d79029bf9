r"""Drive the simulated team from a terminal: the keyboard virtual device in real time.

Arrow keys or WASD push the device (each press one ``step`` of deflection), space centres it, q
quits. The status line shows M~, the force (as a fraction of your deflection it takes away), the
direction of the best push as an arrow, and which marks are reached. Imperative shell only: the
key parsing is ``parse_keys`` (pure), the loop is ``loop.Team.tick``.

    >>> parse_keys("\x1b[Aw \x1b[Dq")
    ['up', 'w', ' ', 'left', 'q']
"""

from __future__ import annotations

import math
import os
import select
import sys
import time

import numpy as np

from zenswarm.hsi.devices import KeyboardDevice
from zenswarm.hsi.loop import Team, Trace, mark_times

ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}
COMPASS = "→↗↑↖←↙↓↘"


def parse_keys(text: str) -> list[str]:
    keys, k = [], 0
    while k < len(text):
        if text[k] == "\x1b" and text[k + 1:k + 2] == "[" and text[k + 2:k + 3] in ARROWS:
            keys.append(ARROWS[text[k + 2]])
            k += 3
        else:
            keys.append(text[k])
            k += 1
    return keys


def arrow(direction) -> str:
    """An arrow for a leader direction (up to sign: a push and its opposite give the same M~)."""
    k = int(round(math.atan2(direction[1], direction[0]) / (math.pi / 4))) % 4
    return COMPASS[k] + COMPASS[k + 4]


def status_line(t: float, m: float | None, n_f: int, resist: float, best, marks: str = "") -> str:
    """The one-line display: M~ of N_f, the share of the push the device takes away, the best push.

    >>> status_line(3.0, 2.5, 4, 0.25, (1.0, 0.0))
    't   3.0 s  M~  2.50/4  resist  25%  best →←  '
    """
    shown = "  -  " if m is None else f"{m:5.2f}"
    tail = f"marks {marks}   " if marks else ""
    return f"t {t:5.1f} s  M~ {shown}/{n_f}  resist {resist:4.0%}  best {arrow(best)}  {tail}"


class KeyReader:  # pragma: no cover - needs a terminal
    """Reads keys from the terminal in a thread (cbreak mode) into a ``KeyboardDevice``; q sets ``stop``."""

    def __init__(self, device: KeyboardDevice, stop):
        self.device, self.stop = device, stop

    def __enter__(self):
        import termios
        import threading
        import tty

        self.fd = sys.stdin.fileno()
        self.old = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        threading.Thread(target=self._read, daemon=True).start()
        return self

    def _read(self):
        while not self.stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.1)
            if not ready:
                continue
            for key in parse_keys(os.read(self.fd, 64).decode(errors="ignore")):
                if key == "q":
                    self.stop.set()
                self.device.press(key)

    def __exit__(self, *exc):
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self.old)


def drive(settings, duration: float, out=sys.stdout) -> Trace:  # pragma: no cover - needs a terminal
    import termios
    import tty

    device, team, trace = KeyboardDevice(), Team(settings), Trace()
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    out.write("arrows/WASD push, space centres, q quits\n")
    try:
        tty.setcbreak(fd)
        start = time.monotonic()
        k = 0
        while k * team.dt <= duration:
            t = k * team.dt
            wait = start + t - time.monotonic()
            ready, _, _ = select.select([fd], [], [], max(wait, 0.0))
            if ready:
                keys = parse_keys(os.read(fd, 64).decode(errors="ignore"))
                if "q" in keys:
                    break
                for key in keys:
                    device.press(key)
                continue
            fb = team.tick(t, device, trace)
            k += 1
            track = np.array([p[settings.leaders[0]] for p in trace.positions])
            reached = mark_times(trace.t, track, settings.marks, settings.mark_radius_m)
            mag = math.hypot(*device.deflection)
            felt = math.hypot(fb.force[0], fb.force[2]) / mag if mag else 0.0
            marks = " ".join("X" if r is not None else "." for r in reached)
            out.write("\r" + status_line(t, fb.m, len(team.tables), felt, fb.best, marks))
            out.flush()
            if all(r is not None for r in reached):
                out.write("\nboth marks reached\n")
                break
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)
        out.write("\n")
    return trace
