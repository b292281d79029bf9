"""Operator inputs as pure functions: parse, check locally, build the wire ``DensityEdit``.

A bad input is refused here, before anything is sent, with the density module's own message; the
density holder (simworld) checks again against the current density when it applies the edit.

    >>> parse_point("0.5, 0.25", "--mean")
    (0.5, 0.25)
    >>> parse_point("0.5", "--mean")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --mean must be X,Y (two numbers), got '0.5'
    >>> add_edit("b", (0.5, 0.5), 0.1, 1.0).op
    'add'
    >>> add_edit("b", (0.5, 0.5), -0.1, 1.0)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: density.gaussian[0].sigma must be > 0, got -0.1
    >>> move_edit("b", (0.2, 0.3), 0.0)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --over must be > 0 seconds, got 0.0
    >>> weight_edit("b", 4.0).op, weight_edit("b", 4.0).weight
    ('weight', 4.0)
    >>> weight_edit("b", -1.0)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --weight must be finite and >= 0, got -1.0
"""

from __future__ import annotations

import math

from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.keys import check_swarm
from zenswarm.core.wire import DensityEdit


def parse_point(text: str, name: str) -> tuple[float, float]:
    try:
        parts = [float(v) for v in str(text).split(",")]
    except ValueError:
        parts = []
    if len(parts) != 2 or not all(math.isfinite(v) for v in parts):
        raise ZenswarmError(f"{name} must be X,Y (two numbers), got {text!r}")
    return parts[0], parts[1]


def _check_name(name: str) -> str:
    try:
        return check_swarm(name)
    except ZenswarmError:
        raise ZenswarmError(f"a density component name is 1-64 of [A-Za-z0-9_-], got {name!r}") from None


def add_edit(name: str, mean, sigma: float, weight: float, velocity=None) -> DensityEdit:
    _check_name(name)
    g = {"name": name, "mean": list(mean), "sigma": sigma, "weight": weight}
    if velocity is not None:
        g["velocity"] = list(velocity)
    Density.from_dict({"floor": 1.0, "gaussian": [g]})  # raises naming the bad field
    return DensityEdit(op="add", name=name, mean=list(mean), sigma=float(sigma), weight=float(weight),
                       velocity=list(velocity) if velocity is not None else [])


def move_edit(name: str, to, over_s: float) -> DensityEdit:
    _check_name(name)
    if not (math.isfinite(over_s) and over_s > 0):
        raise ZenswarmError(f"--over must be > 0 seconds, got {over_s}")
    return DensityEdit(op="move", name=name, to=list(to), over_s=float(over_s))


def remove_edit(name: str) -> DensityEdit:
    return DensityEdit(op="remove", name=_check_name(name))


def weight_edit(name: str, weight: float) -> DensityEdit:
    """A new constant weight for a component (its motion kept; a weight ramp ends)."""
    _check_name(name)
    if not (math.isfinite(weight) and weight >= 0):
        raise ZenswarmError(f"--weight must be finite and >= 0, got {weight}")
    return DensityEdit(op="weight", name=name, weight=float(weight))


def describe(density: Density, t: float) -> list[str]:
    """One line per component at sim time t."""
    lines = [f"floor {density.floor:g}"]
    for c in density.components:
        m = c.mean(t)
        lines.append(f"{c.name}: weight {c.weight_at(t):.3g}, mean ({m[0]:.3f}, {m[1]:.3f}), "
                     f"motion {type(c.motion).__name__}")
    return lines


def edit_marks(states, t_end: float | None = None) -> list[dict]:
    """Where and when each density edit took effect, from the holder's successive versions.

    ``states`` are ``{"version", "t_effective_s", "density"}`` dicts (a launch summary's
    ``density_states``); each change between consecutive versions gives one mark: the component's
    name, ``op`` ("add", "remove" or "change": moved or re-weighted), its mean at the time the
    edit takes effect (a removed one: where it was; a changed one: where it is at ``t_end`` if
    given, the end of a move), and the version and time.

    >>> s0 = {"version": 0, "t_effective_s": 0.0, "density": {"gaussian": [{"name": "a", "mean": [0, 0], "sigma": 1}]}}
    >>> s1 = {"version": 1, "t_effective_s": 2.0, "density": {"gaussian": [
    ...     {"name": "a", "mean": [0, 0], "sigma": 1}, {"name": "b", "mean": [1, 2], "sigma": 1}]}}
    >>> s2 = {"version": 2, "t_effective_s": 3.0, "density": {"gaussian": [{"name": "b", "mean": [1, 2], "sigma": 1}]}}
    >>> [(m["op"], m["name"], m["xy"], m["t"]) for m in edit_marks([s0, s1, s2])]
    [('add', 'b', [1.0, 2.0], 2.0), ('remove', 'a', [0.0, 0.0], 3.0)]
    """
    marks = []
    for before, after in zip(states, states[1:]):
        old = {c.name: c for c in Density.from_dict(before["density"]).components}
        new = {c.name: c for c in Density.from_dict(after["density"]).components}
        t = float(after["t_effective_s"])
        for name in sorted(old.keys() | new.keys()):
            a, b = old.get(name), new.get(name)
            if a is not None and b is not None and a.to_dict() == b.to_dict():
                continue
            op = "add" if a is None else "remove" if b is None else "change"
            at = t_end if op == "change" and t_end is not None else t
            xy = (b if b is not None else a).mean(max(at, t))
            marks.append({"op": op, "name": name, "xy": [float(xy[0]), float(xy[1])], "t": t,
                          "version": int(after["version"])})
    return marks
