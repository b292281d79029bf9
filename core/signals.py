"""How every zenswarm process learns that it should stop: SIGTERM or SIGINT set an Event.

The launcher stops its children with SIGTERM (and children get it too when the launcher dies, by
PR_SET_PDEATHSIG); Ctrl-C in a terminal is SIGINT. A process loop waits on the Event and then
leaves cleanly, closing its Zenoh session and writing its summary.

If leaving takes longer than ``exit_within_s`` the process exits anyway: when the launcher was
SIGKILLed, the hub dies with it and a client's session close can block on the vanished router for
tens of seconds, with nobody left to send SIGKILL (seen once at load 50: an agent outlived the
launcher by more than 15 s).
"""

from __future__ import annotations

import os
import signal
import sys
import threading

EXIT_WITHIN_S = 10.0


def _force_exit(seconds: float) -> None:
    print(f"error: still stopping {seconds:g} s after the stop signal; exiting now", file=sys.stderr, flush=True)
    os._exit(1)


def wait_for_signal(stop: threading.Event | None = None, exit_within_s: float | None = EXIT_WITHIN_S) -> threading.Event:
    """Install SIGTERM/SIGINT handlers that set (and return) ``stop``; call from the main thread.

    ``exit_within_s=None`` for a supervisor (the launcher) whose own shutdown waits on children.
    """
    stop = stop or threading.Event()

    def handler(signum, frame):
        # Python runs handlers in the main thread between bytecodes, so a second signal can land
        # inside the first handler's Event.set, which holds the Event's (non-reentrant) lock:
        # setting it here deadlocked a hub forever. Set it from a thread, which just waits its turn.
        if stop.is_set():
            return
        if exit_within_s is not None:
            timer = threading.Timer(exit_within_s, _force_exit, args=(exit_within_s,))
            timer.daemon = True
            timer.start()
        threading.Thread(target=stop.set, name="stop-signal", daemon=True).start()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop
