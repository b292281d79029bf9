"""How processes stop (core/signals.py): a signal during a signal never deadlocks, and a stuck stop ends."""

import subprocess
import sys

# A second SIGTERM arriving while the first handler is inside Event.set (holding the Event's lock):
# simulated deterministically by calling the installed handler with that lock held.
REENTRANT = """
import signal
from zenswarm.core.signals import wait_for_signal
stop = wait_for_signal(exit_within_s=None)
handler = signal.getsignal(signal.SIGTERM)
with stop._cond:
    handler(signal.SIGTERM, None)
print("set" if stop.wait(5) else "unset", flush=True)
"""

STUCK = """
import os, signal, time
from zenswarm.core.signals import wait_for_signal
stop = wait_for_signal(exit_within_s=0.5)
os.kill(os.getpid(), signal.SIGTERM)
stop.wait(5)
time.sleep(30)          # a shutdown that hangs (e.g. closing a session on a vanished router)
print("not reached", flush=True)
"""


def test_a_signal_inside_the_handler_does_not_deadlock():
    out = subprocess.run([sys.executable, "-c", REENTRANT], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and out.stdout.strip() == "set", out


def test_a_stop_that_hangs_ends_by_itself_with_one_line():
    out = subprocess.run([sys.executable, "-c", STUCK], capture_output=True, text=True, timeout=20)
    assert out.returncode == 1 and "not reached" not in out.stdout
    assert out.stderr.strip() == "error: still stopping 0.5 s after the stop signal; exiting now"
