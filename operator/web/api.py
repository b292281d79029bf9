"""The console's HTTP API as pure functions: a JSON body in, the CLI's own ``DensityEdit`` out.

``POST /api/density`` takes ``{"op": "add"|"move"|"remove"|"weight", "name", "mean": [x, y],
"sigma", "weight"}`` (``move`` also takes ``over_s``, default 1 s: the glide of ``density move
--over``; ``weight`` gives a component a new weight, ``density weight``). A body that is not such an object is a
``BadRequest`` (HTTP 400, one line); values are checked by ``operator.edits``, exactly as the CLI
checks them, and refused with its message.

    >>> density_edit(b'{"op": "add", "name": "hot", "mean": [0.3, 0.7], "sigma": 0.1, "weight": 5}').op
    'add'
    >>> density_edit(b'{"op": "move", "name": "hot", "mean": [0.5, 0.5]}').to
    [0.5, 0.5]
    >>> density_edit(b'{"op": "add", "name": "hot", "mean": [0.3, 0.7], "sigma": -1}')
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: density.gaussian[0].sigma must be > 0, got -1.0
    >>> density_edit(b'{"op": "spin"}')
    Traceback (most recent call last):
    ...
    zenswarm.operator.web.api.BadRequest: op must be one of add, move, remove, weight, got "spin"
    >>> density_edit(b'[1, 2')
    Traceback (most recent call last):
    ...
    zenswarm.operator.web.api.BadRequest: body is not JSON: Expecting ',' delimiter: line 1 column 6 (char 5)
"""

from __future__ import annotations

import json
import math

from zenswarm.core.wire import DensityEdit, EditReply
from zenswarm.operator.edits import add_edit, move_edit, remove_edit, weight_edit

OPS = ("add", "move", "remove", "weight")
MOVE_OVER_S = 1.0


class BadRequest(ValueError):
    """The request is not what the API takes (HTTP 400)."""


def parse_json(body: bytes) -> dict:
    try:
        data = json.loads(body or b"null")
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadRequest(f"body is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise BadRequest(f"body must be a JSON object, got {type(data).__name__}")
    return data


def number(data: dict, key: str, default=None) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BadRequest(f"{key} must be a number, got {json.dumps(value)}")
    return float(value)


def point(data: dict, key: str) -> tuple[float, float]:
    value = data.get(key)
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise BadRequest(f"{key} must be [x, y] (two numbers), got {json.dumps(value)}")
    return float(value[0]), float(value[1])


def moment(text: str) -> float:
    """The sim time of ``GET /api/scene?t=``.

        >>> moment("12.5"), moment("-1")
        (12.5, -1.0)
        >>> moment("soon")
        Traceback (most recent call last):
        ...
        zenswarm.operator.web.api.BadRequest: t must be a finite number of sim seconds, got 'soon'
    """
    try:
        t = float(text)
    except ValueError:
        t = math.nan
    if not math.isfinite(t):
        raise BadRequest(f"t must be a finite number of sim seconds, got {text!r}")
    return t


def density_edit(body: bytes) -> DensityEdit:
    """The edit a request asks for, checked as the CLI checks it."""
    data = parse_json(body)
    op, name = data.get("op"), data.get("name")
    if op not in OPS:
        raise BadRequest(f"op must be one of {', '.join(OPS)}, got {json.dumps(op)}")
    if not isinstance(name, str):
        raise BadRequest(f"name must be a string, got {json.dumps(name)}")
    if op == "add":
        return add_edit(name, point(data, "mean"), number(data, "sigma"), number(data, "weight", 1.0))
    if op == "move":
        return move_edit(name, point(data, "mean"), number(data, "over_s", MOVE_OVER_S))
    if op == "remove":
        return remove_edit(name)
    return weight_edit(name, number(data, "weight"))


def edit_reply(reply: EditReply, t_now: float | None) -> dict:
    """The holder's answer as the API's JSON: accepted and in force from sim time t, or refused
    with its reason (t is then the sim time it was refused at)."""
    t = reply.t_effective_s if reply.ok else t_now
    return {"accepted": bool(reply.ok), "reason": reply.message, "t": t if t is None or math.isfinite(t) else None,
            "version": reply.version if reply.ok else None}


def refused(reason: str, t_now: float | None) -> dict:
    """A request the console refused before sending (the CLI's ``error: ...``)."""
    return {"accepted": False, "reason": reason, "t": t_now, "version": None}
