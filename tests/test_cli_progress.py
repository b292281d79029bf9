"""Terminal progress of long commands (cli/common.py ``Progress``): drawn on a real terminal (a
pseudo-terminal here), never on a pipe or a file, and never in ``--json`` stdout."""

import io
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

from zenswarm.cli.common import Progress

ROOT = Path(__file__).resolve().parents[1]


class Terminal:
    """A pseudo-terminal: the slave end is what a program writes to, the master end what is read."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        self.stream = os.fdopen(self.slave, "w")
        self._chunks: list[bytes] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            self._chunks.append(data)

    def text(self) -> str:
        self.stream.close()           # the reader sees EOF (EIO) once every writer has closed
        self._reader.join(5)
        os.close(self.master)
        return b"".join(self._chunks).decode()


def test_progress_draws_one_line_on_a_terminal_and_erases_it():
    term = Terminal()
    with Progress("solve", 4, " it", stream=term.stream, interval_s=0.0) as progress:
        for done in range(5):
            progress(done)
    text = term.text()
    frames = text.split("\r")
    assert frames[1].startswith("solve [") and "0 / 4 it" in frames[1] and "  0%" in frames[1]
    assert any("[############............]  50%  2 / 4 it" in f for f in frames)
    assert any("[########################] 100%  4 / 4 it" in f for f in frames)
    assert frames[-2].strip() == "" and frames[-1] == ""     # erased: the line is blank again
    assert "\n" not in text


def test_progress_is_throttled_but_always_shows_the_end():
    term = Terminal()
    with Progress("solve", 1000, stream=term.stream, interval_s=3600) as progress:
        for done in range(1001):
            progress(done)
    drawn = [f for f in term.text().split("\r") if f.strip()]
    assert len(drawn) == 2 and "0 / 1000" in drawn[0] and "1000 / 1000" in drawn[1]


def test_progress_writes_nothing_where_no_terminal_is():
    stream = io.StringIO()
    with Progress("solve", 3, stream=stream, interval_s=0.0) as progress:
        for done in range(4):
            progress(done)
    assert stream.getvalue() == "" and not progress.enabled


def _run_with_terminal_stderr(*args: str) -> tuple[subprocess.CompletedProcess, str]:
    term = Terminal()
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *args], stdout=subprocess.PIPE,
                          stderr=term.slave, text=True, cwd=ROOT, timeout=180)
    return proc, term.text()


def test_a_long_command_shows_progress_on_its_terminal_and_keeps_json_stdout_clean():
    proc, terminal = _run_with_terminal_stderr("coverage", "run", "scenarios/coverage.toml", "--duration", "0.5",
                                               "--json")
    assert proc.returncode == 0
    assert json.loads(proc.stdout)["t"][-1] == 0.5                # stdout is the JSON and nothing else
    assert "coverage run [" in terminal and "100%  0.5 / 0.5 s" in terminal


def test_gtddp_counts_iterations_on_the_terminal():
    proc, terminal = _run_with_terminal_stderr("control", "gtddp", "--problem", "pendulum", "--iterations", "3")
    assert proc.returncode == 0 and "control gtddp (discrete) [" in terminal and "/ 3 iterations" in terminal
    assert "control gtddp" not in proc.stdout


def test_no_progress_when_stderr_is_a_pipe():
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "coverage", "run", "scenarios/coverage.toml",
                           "--duration", "0.2"], capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert proc.returncode == 0 and proc.stderr == "" and "\r" not in proc.stdout
