"""User-written laws: ``[control] law = "package.module:function"`` runs your function in every agent.

Each tick an agent hears its neighbours' positions (round 0 of the exchange, no further rounds),
hands the function one frozen ``LawInput`` and sends the velocity it returns, saturated to
``control.vmax``, to its robot. This module holds the mechanics: find and import the function,
build its input, check what it returns; and the role's stepper (``UserLawStepper``, run by
``agents/host.py``). The offline ``zenswarm coverage run`` calls the same mechanics without Zenoh.

Where the module is found: the scenario file's folder is appended to ``sys.path`` (after the
standard library, installed packages and ``PYTHONPATH``, so a file there cannot shadow them), then
``package.module`` is imported as usual. ``examples/spread.toml`` names ``spread_law:spread``, found
beside it in ``examples/spread_law.py``, whatever the working directory.

Errors are one line naming the law (``ZenswarmError``): a module or attribute that is missing, a
value that is not callable, a return value that is not a finite velocity of shape (2,).

    >>> load_law("math:nope")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: law 'math:nope': module 'math' has no attribute 'nope'
    >>> velocity_from("m:f", [0.5, -1])
    array([ 0.5, -1. ])
    >>> velocity_from("m:f", [0.5, float("nan")])
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: law 'm:f' returned [0.5, nan]: a velocity must be finite
"""

from __future__ import annotations

import importlib
import logging
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.scenario import user_law_parts

log = logging.getLogger(__name__)

__all__ = ["LawInput", "is_user_law", "load_law", "velocity_from", "call_law", "check_scenario_law",
           "offline_velocities", "UserLawStepper"]

UserLaw = Callable[["LawInput"], object]


@dataclass(frozen=True)
class LawInput:
    """What one agent knows at one tick: the only argument of a user law (arrays are read-only)."""
    id: int                                 # this robot's id
    t: float                                # sim time (s)
    dt: float                               # control period (s)
    position: np.ndarray                    # (2,) m, this robot, projected into the domain
    neighbours: Mapping[int, np.ndarray]    # id -> (2,) m: the positions heard this tick
    density: Density                        # the density in force at t: density.phi(q, t), density.dphi_dt(q, t)
    domain: np.ndarray                      # (n, 2) m, the convex domain's vertices, counter-clockwise

    @classmethod
    def of(cls, id: int, t: float, dt: float, position, neighbours: Mapping, density: Density, domain) -> LawInput:
        """A view the law cannot change by accident (read-only copies, an immutable mapping)."""
        return cls(int(id), float(t), float(dt), _frozen(position),
                   MappingProxyType({int(j): _frozen(q) for j, q in neighbours.items()}), density, _frozen(domain))


def _frozen(a) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def is_user_law(law: str) -> bool:
    return user_law_parts(law) is not None


def load_law(spec: str, folder: str | Path | None = None) -> UserLaw:
    """Import ``package.module:function``, with ``folder`` (the scenario's) searched after ``sys.path``."""
    parts = user_law_parts(spec)
    if parts is None:
        raise ZenswarmError(f"law {spec!r} is not a user law ('package.module:function')")
    module_name, attr = parts
    if folder is not None and str(Path(folder).resolve()) not in sys.path:
        sys.path.append(str(Path(folder).resolve()))
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        where = f" (searched {Path(folder)} and the Python path)" if folder is not None else ""
        missing = "" if exc.name == module_name else f" while importing {module_name!r}"
        raise ZenswarmError(f"law {spec!r}: no module named {exc.name!r}{missing}{where}") from exc
    except Exception as exc:  # noqa: BLE001 - any error in the user's module is reported in one line
        raise ZenswarmError(f"law {spec!r}: importing {module_name!r} raised {_one_line(exc)}") from exc
    fn = getattr(module, attr, None)
    if fn is None:
        raise ZenswarmError(f"law {spec!r}: module {module_name!r} has no attribute {attr!r}")
    if not callable(fn):
        raise ZenswarmError(f"law {spec!r}: {module_name}.{attr} is a {type(fn).__name__}, not a function")
    return fn


def velocity_from(spec: str, value) -> np.ndarray:
    """The law's return value as a finite (2,) float array in m/s, or a one-line error naming the law."""
    if value is None:
        raise ZenswarmError(f"law {spec!r} returned None: it must return a velocity [vx, vy] in m/s")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ZenswarmError(f"law {spec!r} returned {_short(value)}: not convertible to a float velocity") from None
    if v.shape != (2,):
        raise ZenswarmError(f"law {spec!r} returned shape {v.shape}: a velocity has shape (2,)")
    if not np.isfinite(v).all():
        raise ZenswarmError(f"law {spec!r} returned {v.tolist()}: a velocity must be finite")
    return v


def call_law(spec: str, fn: UserLaw, inp: LawInput) -> np.ndarray:
    """``fn(inp)`` checked; what the function itself raises goes to the caller, which contains it."""
    return velocity_from(spec, fn(inp))


def check_scenario_law(scenario, scenario_path: str | Path) -> UserLaw:
    """Before anything starts: import the scenario's law and call it once as robot 0 at t = 0
    (hearing every other robot), the input its first tick will see; any failure is one line."""
    spec = scenario.control.law
    fn = load_law(spec, Path(scenario_path).parent)
    p = scenario.initial_positions()
    inp = LawInput.of(0, 0.0, scenario.sim.dt_s or scenario.control.dt, p[0], dict(enumerate(p[1:], start=1)),
                      scenario.density_field(), scenario.domain_polygon())
    try:
        call_law(spec, fn, inp)
    except ZenswarmError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's code: report it in one line (-v shows the traceback)
        raise ZenswarmError(f"law {spec!r} raised {_one_line(exc)} when called as robot 0 at t = 0") from exc
    return fn


def offline_velocities(spec: str, fn: UserLaw, scenario, dt: float) -> Callable[[np.ndarray, float], np.ndarray]:
    """For ``coverage.simulate``: every robot's velocity from the law, each hearing all the others
    (what an agent hears until it has a cell radius); an exception is a one-line error here."""
    density, domain = scenario.density_field(), scenario.domain_polygon()

    def velocities(x: np.ndarray, t: float) -> np.ndarray:
        out = np.empty_like(x)
        for i in range(len(x)):
            inp = LawInput.of(i, t, dt, x[i], {j: x[j] for j in range(len(x)) if j != i}, density, domain)
            try:
                out[i] = call_law(spec, fn, inp)
            except ZenswarmError:
                raise
            except Exception as exc:  # noqa: BLE001 - the user's code
                raise ZenswarmError(f"law {spec!r} raised {_one_line(exc)} as robot {i} at t = {t:g} s") from exc
        return out

    return velocities


class UserLawStepper(Stepper):
    """A user law in every hosted agent: the positions heard in round 0 (no cell, so no listen
    radius: every live robot), then its command. Whatever goes wrong in the user's code is
    contained: logged (the first few times) and counted in ``errors``, and that robot holds still
    this tick; the agent keeps running."""

    role = "coverage"

    def __init__(self, scenario, cfg):
        # imported here, before any session opens: a missing law is a one-line error
        self.cfg, self.fn, self.domain = cfg, load_law(cfg.law, cfg.law_folder), scenario.domain_polygon()

    def start(self, host) -> list:
        # the saturation lives beside the coverage laws, whose import (numba's, 0.1-0.3 s) must come
        # before the first tick: within it, a lockstep swarm's first tick waited for it
        from zenswarm.agents.coverage_step import command

        self.host, self.command = host, command
        return []

    def step(self, tick: Tick, agents: list[HostedAgent]) -> Step:
        cfg, xy, command = self.cfg, tick.xy, self.command
        heard = tick.exchange(0, xy[:, 0], xy[:, 1], 0.0, self.host.live_remote())
        hid, pts = heard["id"], np.stack([heard["a"], heard["b"]], axis=1)
        density = self.host.density.at(tick.t)
        v = np.zeros((len(agents), 2))
        for row, a in enumerate(agents):
            p = xy[row]
            mine = (hid != a.id) & (np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]) > 1e-9)
            a.received += int(mine.sum())
            try:
                inp = LawInput.of(a.id, tick.t, cfg.dt_s, p, dict(zip(hid[mine].tolist(), pts[mine])), density,
                                  self.domain)
                v[row] = command(call_law(cfg.law, self.fn, inp), cfg.vmax)
            except Exception:  # noqa: BLE001 - the user's code may raise anything
                a.errors += 1
                if a.errors <= 3:
                    log.exception("agent %d tick %d: law %s failed; holding still%s", a.id, tick.k, cfg.law,
                                  " (further failures are only counted)" if a.errors == 3 else "")
        return Step(v)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _short(value) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."
