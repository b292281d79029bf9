"""The shared, versioned density: the one holder applies operator edits at an agreed sim time.

simworld hosts it (it owns sim time). Each accepted edit makes version v+1, in force from
``t_effective = t_now + lead`` so every agent receives it before the tick at which it applies, and
all agents switch at the same sim time. A bad edit is refused with the density module's message and
changes nothing.

    >>> from zenswarm.core.density import Density
    >>> from zenswarm.core.wire import DensityEdit
    >>> k = DensityKeeper(Density(0.1), lead_s=0.1)
    >>> ok, msg, state = k.apply(DensityEdit(op="add", name="a", mean=[0.5, 0.5], sigma=0.1, weight=1.0), t_now=2.0)
    >>> ok, state.version, state.t_effective_s
    (True, 1, 2.1)
    >>> ok, msg, _ = k.apply(DensityEdit(op="add", name="b", mean=[0.5, 0.5], sigma=-0.1, weight=1.0), t_now=2.0)
    >>> ok, msg
    (False, 'density.gaussian[1].sigma must be > 0, got -0.1')
    >>> ok, msg, state = k.apply(DensityEdit(op="move", name="a", to=[0.2, 0.2], over_s=2.0, author="operator:ann@hq"),
    ...                          t_now=3.0)
    >>> state.version, state.op, state.name, state.author          # who made each version, for every console
    (2, 'move', 'a', 'operator:ann@hq')
    >>> [round(float(v), 6) for v in k.density_at(5.1).component("a").mean(5.1)]
    [0.2, 0.2]
    >>> k.apply(DensityEdit(op="remove", name="zz"), t_now=3.0)[:2]
    (False, "no density component named 'zz'")
    >>> pick(k.states, 2.05).version, pick(k.states, 2.15).version, pick(k.states, 9.0).version
    (0, 1, 2)
    >>> ok, msg, state = k.apply(DensityEdit(op="weight", name="a", weight=4.0), t_now=6.0)
    >>> k.density_at(6.1).component("a").weight, k.apply(DensityEdit(op="weight", name="a", weight=-1.0), 6.0)[1]
    (4.0, "gaussian 'a': weight must be finite and >= 0, got -1.0")

With an edit log, every accepted edit is on disk (one fsynced JSON line: version, edit, resulting
density) before the holder answers, and a holder started on the same log carries on from its last
version, in force at once (a restarted world starts its clock again at 0):

    >>> import pathlib, tempfile
    >>> log = pathlib.Path(tempfile.mkdtemp()) / "density-log.jsonl"
    >>> k = DensityKeeper(Density(0.1), lead_s=0.1, log=log)
    >>> k.apply(DensityEdit(op="add", name="a", mean=[0.5, 0.5], sigma=0.1, weight=1.0), t_now=4.0)[0]
    True
    >>> again = DensityKeeper(Density(0.1), lead_s=0.1, log=log)
    >>> again.current.version, again.current.t_effective_s, [c.name for c in again.density_at(0.0).components]
    (1, 0.0, ['a'])
"""

from __future__ import annotations

import json
import threading
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import msgspec

from zenswarm.core.density import Density
from zenswarm.core.durable import append_line, read_lines
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wire import DensityEdit, DensityState, stamped

KEEP = 8  # states retained (late joiners get them all)


def pick(states: Sequence[DensityState], t: float) -> DensityState:
    """The state in force at sim time t: the highest version with t_effective <= t (else the oldest)."""
    live = [s for s in states if s.t_effective_s <= t + 1e-9]
    return max(live, key=lambda s: s.version) if live else min(states, key=lambda s: s.version)


def edited(density: Density, edit: DensityEdit, t_now: float) -> Density:
    """The density after one edit (raises ZenswarmError naming the problem)."""
    if edit.op == "add":
        if not edit.name:
            raise ZenswarmError("density add needs a NAME")
        if any(c.name == edit.name for c in density.components):
            raise ZenswarmError(f"a density component named {edit.name!r} exists already")
        g = {"name": edit.name, "weight": edit.weight, "mean": list(edit.mean), "sigma": edit.sigma}
        if edit.velocity:
            g.update(velocity=list(edit.velocity), t0=t_now)
        d = density.to_dict()
        return Density.from_dict({**d, "gaussian": [*d["gaussian"], g]})
    if edit.op == "move":
        _known(density, edit.name)
        return density.moved(edit.name, edit.to, t_now, edit.over_s)
    if edit.op == "remove":
        _known(density, edit.name)
        return density.without(edit.name)
    if edit.op == "weight":  # a new constant weight, motion kept (one edit: no read-modify-write race)
        _known(density, edit.name)
        return density.with_component(replace(density.component(edit.name), weight=edit.weight, weight_ramp=None))
    if edit.op == "set":
        return Density.from_dict(edit.density)
    raise ZenswarmError(f"unknown density edit {edit.op!r} (expected add, move, remove, weight or set)")


def _known(density: Density, name: str) -> None:
    if not any(c.name == name for c in density.components):
        raise ZenswarmError(f"no density component named {name!r}")


class DensityKeeper:
    def __init__(self, density: Density, lead_s: float, log: Path | None = None):
        self.lead_s = lead_s
        self.log = log
        self._lock = threading.Lock()
        self.states: list[DensityState] = [DensityState(version=0, t_effective_s=0.0, density=density.to_dict())]
        self._densities = {0: density}
        if log is not None:
            self._restore(read_lines(log))

    def _restore(self, entries: list) -> None:
        """Carry on from a log's edits, each in force from sim time 0; an unreadable entry is skipped."""
        for e in entries:
            try:
                version, density = int(e["version"]), Density.from_dict(e["density"])
            except (KeyError, TypeError, ValueError, ZenswarmError):
                continue
            if version > self.states[-1].version:
                edit = e.get("edit") if isinstance(e.get("edit"), dict) else {}
                self.states = [*self.states, DensityState(
                    version=version, t_effective_s=0.0, density=density.to_dict(), op=str(edit.get("op", "")),
                    name=str(edit.get("name", "")), author=str(e.get("author", "")))][-KEEP:]
                self._densities[version] = density
        self._densities = {s.version: self._densities[s.version] for s in self.states}

    @property
    def current(self) -> DensityState:
        return self.states[-1]

    def density_at(self, t: float) -> Density:
        with self._lock:
            return self._densities[pick(self.states, t).version]

    def apply(self, edit: DensityEdit, t_now: float) -> tuple[bool, str, DensityState]:
        with self._lock:
            t_eff = t_now + self.lead_s
            base = self._densities[self.states[-1].version]
            try:
                new = edited(base, edit, t_eff)
            except (ZenswarmError, ValueError, TypeError) as exc:
                return False, str(exc), self.states[-1]
            state = stamped(DensityState(version=self.states[-1].version + 1, t_effective_s=t_eff,
                                         density=new.to_dict(), op=edit.op, name=edit.name, author=edit.author))
            if self.log is not None:   # on disk before anyone is told: an acknowledged edit is never lost
                append_line(self.log, json.dumps({"version": state.version, "t_effective_s": t_eff, "author": edit.author,
                                                  "edit": msgspec.to_builtins(edit), "density": state.density}))
            self.states = [*self.states, state][-KEEP:]
            self._densities = {s.version: self._densities.get(s.version, new) for s in self.states}
            return True, f"density v{state.version} in force from t = {t_eff:.3f} s", state
