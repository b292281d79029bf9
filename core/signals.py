"""How every zenswarm process learns that it should stop: SIGTERM or SIGINT set an Event.

The launcher stops its children with SIGTERM (and children get it too when the launcher dies, by
PR_SET_PDEATHSIG); Ctrl-C in a terminal is SIGINT. A process loop waits on the Event and then
leaves cleanly, closing its Zenoh session and writing its summary.
"""

from __future__ import annotations

import signal
import threading


def wait_for_signal(stop: threading.Event | None = None) -> threading.Event:
    """Install SIGTERM/SIGINT handlers that set (and return) ``stop``; call from the main thread."""
    stop = stop or threading.Event()

    def handler(signum, frame):
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop
