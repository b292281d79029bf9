"""How every zenswarm process learns that it should stop: SIGTERM or SIGINT set an Event.

The launchers stop their children with SIGTERM (and children get it too when their launcher dies,
by PR_SET_PDEATHSIG: ``die_with_parent``); Ctrl-C in a terminal is SIGINT. A launcher starts each
child in a process group of its own, so Ctrl-C reaches only the launcher, which stops its children
in order (agents before the world, the recorder last). A process loop waits on the Event and then
leaves cleanly, closing its Zenoh session and writing its summary.

If leaving takes longer than ``exit_within_s`` the process exits anyway: when the launcher was
SIGKILLed, the hub dies with it and a client's session close can block on the vanished router for
tens of seconds, with nobody left to send SIGKILL (seen once at load 50: an agent outlived the
launcher by more than 15 s).
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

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


@contextmanager
def stop_on_signal(stop: threading.Event | None = None) -> Iterator[threading.Event]:
    """``wait_for_signal`` (for a supervisor: no forced exit) for the length of the block, then the
    handlers from before it again: for a launcher that is also called as a function (tests,
    benchmarks). Off the main thread, where Python installs no handlers, just the Event."""
    stop = stop or threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    wait_for_signal(stop, exit_within_s=None)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, before[0])
        signal.signal(signal.SIGINT, before[1])


def stopped_by_signals(run: Callable) -> Callable:
    """Call ``run`` with ``stop=`` an Event that SIGTERM and SIGINT set while it runs
    (``stop_on_signal``); a ``stop`` the caller gives is the one set."""

    @functools.wraps(run)
    def wrapper(*args, stop: threading.Event | None = None, **kwargs):
        with stop_on_signal(stop) as stop:
            return run(*args, stop=stop, **kwargs)

    return wrapper


def die_with_parent() -> None:
    """SIGTERM this process when its parent dies (PR_SET_PDEATHSIG), even by SIGKILL: a child's
    ``preexec_fn``, run between fork and exec. Linux ties it to the thread that forked, so a
    launcher starts its children from its main thread."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass
