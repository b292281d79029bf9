r"""Strict TOML loading: a typo in a key is an error that names the key and where it is.

Schemas are ``msgspec.Struct`` types declared with ``forbid_unknown_fields=True``. ``load_toml``
parses with the standard library's ``tomllib``, converts with ``msgspec.convert`` (which reports a
path such as ``$.agents.cout``) and maps that path back to a line of the file.

    >>> text = "[agents]\ncount = 3\n\n[[density.gaussian]]\nsigmaa = 0.1\n"
    >>> locate(text, ["density", "gaussian"], "sigmaa")
    5

(tests/test_config.py shows the full error messages.)
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

import msgspec

from zenswarm.core.errors import ScenarioError

T = TypeVar("T")

_UNKNOWN = re.compile(r"Object contains unknown field `(?P<key>[^`]+)`(?: - at `(?P<path>[^`]+)`)?")
_AT = re.compile(r" - at `(?P<path>[^`]+)`$")


def load_toml(path: str | Path, schema: type[T]) -> T:
    """Read ``path`` and convert it to ``schema``; any problem is a one-line ``ScenarioError``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
    return convert_toml_text(text, schema, str(path))


def convert_toml_text(text: str, schema: type[T], origin: str = "<string>") -> T:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: invalid TOML: {exc}") from None
    return convert_dict(raw, schema, origin, text)


def convert_dict(raw: dict[str, Any], schema: type[T], origin: str = "<dict>", text: str = "") -> T:
    """Convert a plain dict (from TOML, JSON or code) to ``schema`` with a located error."""
    try:
        return msgspec.convert(raw, schema, strict=False)
    except msgspec.ValidationError as exc:
        raise ScenarioError(_describe(str(exc), origin, text)) from None
    except (ValueError, TypeError) as exc:  # raised by a schema's __post_init__ checks
        raise ScenarioError(f"{origin}: {exc}") from None


def _describe(message: str, origin: str, text: str) -> str:
    unknown = _UNKNOWN.match(message)
    if unknown:
        key = unknown["key"]
        table = _table_of(unknown["path"] or "$")
        line = locate(text, table, key)
        where = f"[{'.'.join(table)}]" if table else "the top level"
        return f"{origin}{_line(line)}: unknown key {_quoted(key)} in {where}"
    at = _AT.search(message)
    if at:
        parts = _table_of(at["path"])
        line = locate(text, parts[:-1], parts[-1]) if parts else None
        body = message[: at.start()]
        return f"{origin}{_line(line)}: {_printable('.'.join(parts))}: {_printable(body)}"
    return f"{origin}: {_printable(message)}"


def _quoted(key: str) -> str:
    """'key' as written, or its escaped repr when it holds a newline or another unprintable
    character (a quoted TOML key may): the error stays one line."""
    return f"'{key}'" if key.isprintable() else repr(key)


def _printable(text: str) -> str:
    return text if text.isprintable() else repr(text)[1:-1]


def _line(line: int | None) -> str:
    return f":{line}" if line else ""


def _table_of(path: str) -> list[str]:
    """``$.density.gaussian[1].sigma`` -> ``['density', 'gaussian', 'sigma']`` (indices dropped)."""
    return [p for p in re.sub(r"\[\d+\]", "", path).split(".")[1:] if p]


def locate(text: str, table: list[str], key: str) -> int | None:
    """Best-effort 1-based line of ``key`` inside TOML table ``table`` (None if not found)."""
    current: list[str] = []
    header = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
    assign = re.compile(r"^\s*([A-Za-z0-9_\-.\"']+)\s*=")
    fallback = None
    for number, line in enumerate(text.splitlines(), start=1):
        h = header.match(line)
        if h:
            current = [s.strip().strip("\"'") for s in h.group(1).split(".")]
            if current == table + [key]:
                return number
            continue
        a = assign.match(line)
        if not a:
            continue
        dotted = [s.strip().strip("\"'") for s in a.group(1).split(".")]
        full = current + dotted
        if full[-1] == key and full[:-1] == table:
            return number
        if dotted[-1] == key and fallback is None:
            fallback = number
    return fallback
