"""Files that survive a crash: written whole or not at all, and an append-only log read back.

``write_atomic`` writes a temporary file beside the target, fsyncs it and renames it over the
target (``os.replace`` is atomic on POSIX), so a reader, or a process SIGKILLed mid-write, sees the
previous version or the new one, never half of one. ``append_line`` adds one fsynced line to a log;
``read_lines`` reads the log back, skipping a last line torn by a crash.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_atomic(d / "s.json", '{"t": 1}'); (d / "s.json").read_text()
    '{"t": 1}'
    >>> sorted(p.name for p in d.iterdir())          # no temporary file left behind
    ['s.json']
    >>> append_line(d / "log.jsonl", '{"v": 1}'); _ = (d / "log.jsonl").open("a").write('{"v": 2')  # torn
    >>> read_lines(d / "log.jsonl"), read_lines(d / "none.jsonl")
    ([{'v': 1}], [])
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` in one step (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)   # the rename itself must reach the disk too


def append_line(path: Path, line: str) -> None:
    """Append one line and fsync it: once this returns, the line survives a crash."""
    with open(path, "a") as f:
        f.write(line.rstrip("\n") + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_lines(path: Path) -> list:
    """The JSON values of a log written by ``append_line``; a missing file is empty and a torn or
    unreadable line (a crash during the write) is skipped."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        return []
    out = []
    for line in text.splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
