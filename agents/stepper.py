"""The one interface between the agent runtime (``agents/host.py``) and a role's law.

A process hosts K >= 1 agents of one role over one Zenoh session (``zenswarm agent --id 3`` is a
host of one). The host owns everything that is not the law: the session, each agent's liveliness
token and stats key, the batched exchange, the tick loop, counters, fault containment and
restarts. A role brings a ``Stepper``: the host calls ``step`` once per tick with ALL its running
agents and gets their commands back. Each role's stepper lives in its own file (coverage laws:
``agents/coverage_step.py``; user-written laws: ``agents/user_law.py``; leader-follower:
``agents/leader_follower.py``; pursuers: ``agents/pursuer.py``; the evader/referee:
``agents/evader.py``).

What a stepper declares (class attributes, read once):

- ``role``: its name in the host's summary;
- ``alive_kind``: the kind of its agents' liveliness tokens, ``alive/<alive_kind>/<id>``
  ("agent"; pursuers: "pursuer", which the relay and the referee watch);
- ``period_s``: None to be ticked by the sim's frame (every robot's pose, ``Tick.xy`` holds the
  hosted agents'); a number to be ticked by the host's clock at that period (``Tick.frame`` and
  ``Tick.xy`` are then None: e.g. pursuers, which hear their vehicles' own states);
- ``rounds``: how many exchange rounds it makes per tick after the first: in real time each round
  may wait ``0.6 dt / (rounds + 1)`` (in lockstep ``network.round_timeout_s``);
- ``kernels``: True if ``coverage.compiled.load_kernels`` must run before the first tick;
- ``agent_keys``: False for a role that is no robot's agent (the evader/referee): the host declares
  none of a robot's keys (token, stats, frame, exchange, density, command batches) and sums up no
  robots' counters; such a stepper is clock-driven, publishes its own outputs, and its one agent
  (id 0) only runs the loop;
- ``health_role``: its health beat's role (None: "agent" for a host of one, else "host");
- ``done``: the host ends its loop after a tick that leaves it True (the referee, after the chase).

What it gets:

- ``start(host)`` once, with the session open and before the first tick: declare the role's own
  subscriptions and publishers on ``host.session`` under ``host.swarm`` and return them (the host
  holds them until its session closes; callbacks only decode and store, the law runs in
  ``step``). ``host.stats`` counts what it drops, ``host.ages`` the ages of what it uses,
  ``host.live_remote()`` is the (n,) mask of the live agents of other hosts, ``host.density.at(t)``
  the density in force;
- ``fresh(agent_id)``: the law state of an agent that starts or restarts (kept in
  ``HostedAgent.law``; the default has none);
- ``step(tick, agents)``: ``agents`` are the running ``HostedAgent``s, row k of every array in
  ``tick`` is ``agents[k]``. ``tick.exchange(rnd, a, b, c, expected)`` sends one round of the
  batched exchange (entry k = (a[k], b[k], c[k]) from agents[k], one message per region and id
  chunk), waits for the ids set in the (n,) mask ``expected`` (the live remote ones) within the
  tick's budget, and returns what was heard for that round from live agents, own agents
  included, as a ``wire.ENTRY`` array. Round 0's (a, b) are the agents' positions (the host drops
  entries outside the domain); later rounds carry what the law needs. A stepper may exchange any
  number of rounds, or none.

What it returns: a ``Step``. ``v`` is the (K, 2) planar velocity command of each agent (m/s; a
non-finite row is sent as zero), published by the host as one ``CommandBatch`` per id chunk, or
None when the stepper published its own outputs. ``failed`` maps an agent id to the text of what
stopped it (a traceback: ``contain`` makes one): the host logs it, undeclares that agent's
token (the others see it go as if its process had died), stops it, and with ``--restart-agents``
starts it again, fresh, on the next tick; every other agent goes on. An error the law survives
(an agent without a cell this tick, a user law that raised) is not a failure: count it in
``agent.errors``, log it, and command zero. An exception out of ``step`` itself fails every agent
of that call. ``listen`` (optional, (K,) metres, inf: everything) says how far around each agent
the host must hear other hosts' entries; it subscribes to the batch regions that meet those disks.

``row(agent)`` adds the role's fields to the agent's summary row and stats message
(``centroid_error_m`` and ``neighbors`` go into ``AgentStats``), ``summary()`` the role's own keys
to the host's summary.

    >>> class Still(Stepper):
    ...     role = "still"
    ...     def step(self, tick, agents):
    ...         return Step(np.zeros((len(agents), 2)))
    >>> Still().step(None, [HostedAgent(3)]).v.tolist(), Still().fresh(3), Still().row(HostedAgent(3))
    ([[0.0, 0.0]], None, {})
    >>> v, failed = contain([1, 2], lambda i: (1.0 / (i - 2), 0.0))
    >>> v.tolist(), failed[2].splitlines()[-1]
    ([[-1.0, 0.0], [0.0, 0.0]], 'ZeroDivisionError: float division by zero')
"""

from __future__ import annotations

import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass
class HostedAgent:
    """One agent inside a host: its counters and its law state (``law``, the stepper's ``fresh``)."""

    id: int
    law: object = None
    token: object = None
    stats_pub: object = None
    failed: str | None = None               # the traceback that stopped it
    failed_tick: int = -1
    restarts: int = 0
    ticks: int = 0
    sent: int = 0
    received: int = 0
    errors: int = 0
    tick_times: deque = field(default_factory=lambda: deque(maxlen=100))

    def rate_hz(self) -> float:
        t = self.tick_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0


@dataclass(frozen=True)
class Tick:
    """One tick of a host, as its stepper sees it (row k: the k-th running agent)."""

    k: int                                   # the sim tick (frame-driven) or the host's own tick count
    t: float                                 # sim time (s), or the host's monotonic clock when clock-driven
    ids: np.ndarray                          # (K,) the running agents' robot ids, ascending
    xy: np.ndarray | None                    # (K, 2) their poses from the frame, projected into the domain
    frame: object                            # the sim's wire.Frame, or None when clock-driven
    exchange: Callable[..., np.ndarray]      # exchange(rnd, a, b, c, expected) -> wire.ENTRY heard (docstring)


@dataclass
class Step:
    """What a stepper returns for one tick (module docstring)."""

    v: np.ndarray | None                     # (K, 2) m/s, or None: the stepper published its own outputs
    failed: dict[int, str] = field(default_factory=dict)   # agent id -> traceback text: stop that agent
    listen: np.ndarray | None = None         # (K,) m: hear other hosts within this of each agent


class Stepper:
    """Base of every role's stepper: the defaults of the interface (module docstring)."""

    role = "agent"
    alive_kind = "agent"
    period_s: float | None = None
    rounds = 0
    kernels = False
    agent_keys = True
    health_role: str | None = None
    done = False

    def start(self, host) -> list:
        """Declare the role's own subscriptions and publishers on ``host.session``; returns them."""
        return []

    def fresh(self, agent_id: int) -> object:
        """The law state of an agent that starts or restarts."""
        return None

    def step(self, tick: Tick, agents: Sequence[HostedAgent]) -> Step:
        raise NotImplementedError

    def row(self, agent: HostedAgent) -> dict:
        """The role's fields of this agent's summary row (``centroid_error_m``, ``neighbors``, ...)."""
        return {}

    def summary(self) -> dict:
        """The role's own keys in the host's summary (the referee's outcome)."""
        return {}


def contain(ids: Sequence[int], law: Callable[[int], tuple[float, float]]) -> tuple[np.ndarray, dict[int, str]]:
    """Run a per-agent law for each id: the (K, 2) commands, and the traceback of each id whose law
    raised (its row is zero). For steppers whose agents fail one by one (``Step.failed``)."""
    v, failed = np.zeros((len(ids), 2)), {}
    for row, i in enumerate(ids):
        try:
            v[row] = law(i)
        except Exception:  # noqa: BLE001 - one agent's failure must not stop the others
            failed[int(i)] = traceback.format_exc()
    return v, failed
