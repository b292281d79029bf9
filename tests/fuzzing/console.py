"""Fuzz target for the operator console: random command lines against a live density holder."""


import contextlib
import io
import json
import time

from hypothesis import strategies as st

from .base import ROOT

# ---------------------------------------------------------------------------------- the console
WORDS = ["density", "add", "move", "remove", "list", "status", "--mean", "--sigma", "--weight", "--velocity",
         "--to", "--over", "--json", "--listen", "-h", "--help", "orbiting", "drifting", "g1", "haptic", "play", "'",
         '"', "\\", "nan", "inf", "-1", "0", "1e308", "0.5,0.5", "1,2,3", ",", "0.2,nan", "quit", "help"]


@st.composite
def console_lines(draw) -> str:
    if draw(st.integers(0, 4)) == 0:
        return draw(st.text(max_size=40))
    words = draw(st.lists(st.sampled_from(WORDS) | st.text(max_size=6), min_size=1, max_size=8))
    if "status" in words or "haptic" in words:  # they listen --listen s (1.5 by default): keep it fast
        words += ["--listen", "0.05"]
    return " ".join(words)


@contextlib.contextmanager
def live_console():
    """A ConsoleHarness against a real density holder: ``zenswarm sim`` as the hub (real time, no
    agents) on a free port, stopped on exit."""
    import subprocess
    import sys

    from zenswarm.core.session import free_port, port_in_use

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen([sys.executable, "-m", "zenswarm.cli.main", "sim", str(ROOT / "scenarios/coverage.toml"),
                            "--realtime", "--no-wait", "--endpoint", endpoint, "--swarm", "fuzz", "--insecure"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    harness = None
    try:
        deadline = time.monotonic() + 120
        while not port_in_use(endpoint):
            assert sim.poll() is None and time.monotonic() < deadline, "zenswarm sim did not start"
            time.sleep(0.1)
        harness = ConsoleHarness(endpoint, "fuzz")
        while not harness.run("density list --json").startswith("{"):  # the hub listens before the holder answers
            assert sim.poll() is None and time.monotonic() < deadline, "the density holder never answered"
            time.sleep(0.2)
        yield harness
    finally:
        if harness is not None:
            harness.close()
        sim.terminate()
        try:
            sim.wait(timeout=30)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()


class ConsoleHarness:
    """A real ``Console`` with a real OperatorClient connected to a running density holder."""

    def __init__(self, endpoint: str, swarm: str):
        from zenswarm.cli.operator import repl_group
        from zenswarm.core.session import SessionOptions
        from zenswarm.operator.client import OperatorClient
        from zenswarm.operator.console import Console

        self.client = OperatorClient(SessionOptions(swarm=swarm, endpoint=endpoint, insecure=True))
        self.console = Console(repl_group, {"client": self.client})

    def run(self, line: str) -> str:
        out = io.StringIO()
        self.console.stdout = out  # cmd.Cmd writes help there, bound at construction
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            self.console.onecmd(line)
        return out.getvalue()

    def close(self) -> None:
        self.client.close()


def check_console(harness: ConsoleHarness, line: str) -> None:
    """Any line gives at most one 'error: ...' line or a result, never a traceback (an exception
    out of ``onecmd`` would end the console); afterwards the console still lists the density."""
    text = harness.run(line)
    # lines are what a terminal shows: "\n" only (splitlines would also break at \x1e, \x85, ...
    # which a line typed at the console may carry into an echoed error)
    errors = [ln for ln in text.rstrip("\n").split("\n") if ln.startswith("error:")]
    assert len(errors) <= 1 and "Traceback" not in text, text
    if errors:
        assert text.strip() == errors[0], text
    state = harness.run("density list --json")
    assert json.loads(state)["version"] >= 0, state
