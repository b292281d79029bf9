"""The operator's Zenoh side: send density edits, read the shared density, watch status.

Edits are Zenoh queries to the density holder (simworld) on ``density/edit``; it replies with an
``EditReply`` (accepted and in force from sim time t, or refused with the reason). The current
density is read by querying ``density/state`` (the same queryable late-joining agents use).

``require_swarm`` is the one test of "is a swarm running?" that every operator tool (these
commands, the web console) makes before and after opening its session, so that the answer is the
same everywhere: where to start one, not a raw Zenoh error.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import msgspec

from zenswarm.core import keys, running_scenario, wire
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, config_dict, open_session, port_in_use
from zenswarm.simworld.density_keeper import pick

TIMEOUT_S = 3.0
START_HINT = "start one with 'zenswarm launch scenarios/coverage.toml'"


def require_swarm(opts: SessionOptions, session=None) -> None:
    """A ``ZenswarmError`` saying that no swarm ``opts.swarm`` is running and how to start one, if
    nothing listens at the endpoints a client would connect to (a TCP probe, at once: no Zenoh
    retries), or, given an open ``session``, if a router answers but no process of the swarm holds
    a liveliness token. Endpoints it cannot probe (udp, a ``--zenoh-config`` file without
    ``--connect``) are given the benefit of the doubt.
    """
    config_dict(opts, "client")  # a session these options could never open is refused first, for its own reason
    targets = list(opts.connect) or ([] if opts.zenoh_config else [opts.endpoint])
    where = ", ".join(targets) or "the configured endpoints"
    addresses = [_probe_address(e) for e in targets]
    if targets and None not in addresses and not any(port_in_use(a) for a in addresses):
        raise ZenswarmError(f"no swarm '{opts.swarm}' is running at {where}: {START_HINT}")
    if session is not None and not _swarm_alive(session, opts.swarm):
        raise ZenswarmError(f"no swarm '{opts.swarm}' is running at {where} (a Zenoh router answers there, but no "
                            f"process of swarm '{opts.swarm}' is alive: another --swarm name?): {START_HINT}")


def _swarm_alive(session, swarm: str, within_s: float = TIMEOUT_S) -> bool:
    """Whether some process of ``swarm`` holds a liveliness token, asked until ``within_s`` passes: a
    swarm whose router has just come up may not have declared its processes' tokens yet."""
    deadline = time.monotonic() + within_s
    while True:
        if any(r.ok is not None for r in session.liveliness().get(keys.alive(swarm), timeout=0.5)):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.1)


def _probe_address(endpoint: str) -> str | None:
    """``tcp/HOST:PORT`` to probe for a tcp, tls or ws IPv4/name endpoint (? and # metadata dropped), else None."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in ("tcp", "tls", "ws") or rest.startswith("["):   # IPv6: not probed
        return None
    return "tcp/" + rest.split("?")[0].split("#")[0]


def default_name() -> str:
    """user@host: who sits at this console or terminal, unless ``--name`` says otherwise."""
    import getpass
    import socket

    try:
        user = getpass.getuser()
    except (KeyError, OSError):     # no login name (a container's bare uid)
        user = "operator"
    return f"{user}@{socket.gethostname()}"


def author_of(opts: SessionOptions, name: str | None = None) -> str:
    """``IDENTITY:NAME``, what a ``DensityEdit`` carries as its author: the session's identity
    (``insecure`` without credentials) and the console's or terminal's name.

        >>> from pathlib import Path
        >>> author_of(SessionOptions(credentials=Path("/c/operator")), "ann@tablet")
        'operator:ann@tablet'
        >>> author_of(SessionOptions(insecure=True), "bo@hq")
        'insecure:bo@hq'
    """
    identity = opts.credentials.name if opts.credentials is not None else "insecure"
    return f"{identity}:{name or default_name()}"


class OperatorClient:
    def __init__(self, opts: SessionOptions, name: str | None = None):
        self.opts = opts
        self.author = author_of(opts, name)
        self._session = None
        self.t = None
        self._clock = threading.Event()

    @property
    def session(self):
        if self._session is None:
            require_swarm(self.opts)
            session = open_session(self.opts, role="client", wait_s=5.0)
            try:
                require_swarm(self.opts, session)
            except ZenswarmError:
                session.close()
                raise
            self._session = session
            self._clock_sub = self._session.declare_subscriber(keys.sim_clock(self.opts.swarm), self._on_clock)
        return self._session

    def _on_clock(self, sample) -> None:
        m = wire.decode(sample.payload, wire.Clock)
        if m is not None:
            self.t = m.t_s
            self._clock.set()

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None

    def edit(self, edit: wire.DensityEdit) -> wire.EditReply:
        """Send one edit (signed with this client's author unless it names one) and wait for the holder's reply."""
        edit = edit if edit.author else msgspec.structs.replace(edit, author=self.author)
        replies = self.session.get(keys.density_edit(self.opts.swarm), payload=wire.encode(wire.stamped(edit)),
                                   timeout=TIMEOUT_S)
        for reply in replies:
            if reply.ok is not None:
                msg = wire.decode(reply.ok.payload, wire.EditReply)
                if msg is not None:
                    return msg
        raise ZenswarmError(self._unanswered("edit the density"))

    def _unanswered(self, what: str) -> str:
        """Why a query got no reply. The hub's access control drops a refused query without a word
        (zero replies at once), so a live density holder that stays silent means: not authorised."""
        sw = self.opts.swarm
        holder = any(r.ok is not None for r in self.session.liveliness().get(keys.alive(sw, "sim"), timeout=1.0))
        if holder and not self.opts.insecure:
            who = self.opts.credentials.name if self.opts.credentials else "?"
            return (f"not authorised: identity '{who}' may not {what} of swarm '{sw}' (the hub's access control "
                    f"dropped the request; only the operator identity may)")
        if holder:
            return f"the density holder of swarm '{sw}' did not answer"
        return f"no density holder answered on swarm '{sw}' (is zenswarm sim running?)"

    def scenario(self, given: Path | None = None) -> Path:
        """The scenario file the swarm runs (``core/running_scenario.py``); ``given`` must match it."""
        return running_scenario.resolve(running_scenario.fetch(self.session, self.opts.swarm), given, self.opts.swarm)

    def density(self) -> tuple[wire.DensityState, Density, float]:
        """(state in force now, its density, sim time) from the holder."""
        states = []
        for reply in self.session.get(keys.density_state(self.opts.swarm), timeout=TIMEOUT_S):
            if reply.ok is not None:
                m = wire.decode(reply.ok.payload, wire.DensityState)
                if m is not None:
                    states.append(m)
        if not states:
            raise ZenswarmError(self._unanswered("read the density"))
        t = self.sim_time(1.0) or 0.0
        state = pick(states, t)
        return state, Density.from_dict(state.density), t

    def sim_time(self, wait_s: float = 2.0) -> float | None:
        _ = self.session
        self._clock.wait(wait_s)
        return self.t

    def wait_until(self, t_target: float, stalled_s: float = 5.0) -> None:
        """Block until sim time reaches ``t_target``; ZenswarmError if the clock stops or never starts."""
        last, since = None, time.monotonic()
        while self.sim_time(0.5) is None or self.t < t_target:
            if self.t != last:
                last, since = self.t, time.monotonic()
            elif time.monotonic() - since > (stalled_s if last is not None else 60.0):
                where = "never heard" if last is None else f"stopped at t = {last:.2f} s"
                raise ZenswarmError(f"sim clock {where}; cannot wait for t = {t_target} s")
            time.sleep(0.02)

    def status(self, listen_s: float = 1.5) -> dict:
        """Live processes (liveliness), the fleet's health (one row per process, ``operator/health.py``)
        and each agent's last published counters."""
        stats: dict[int, wire.AgentStats] = {}
        alive: dict[str, set[str]] = {}

        def on_stats(sample):
            m = wire.decode(sample.payload, wire.AgentStats)
            if m is not None:
                stats[m.id] = m

        from zenswarm.operator.health import FleetWatch

        fleet = FleetWatch(self.session, self.opts.swarm).start()
        sub = self.session.declare_subscriber(keys.agent_stats(self.opts.swarm), on_stats)
        for reply in self.session.liveliness().get(keys.alive(self.opts.swarm), timeout=TIMEOUT_S):
            if reply.ok is not None:
                kn = keys.alive_of(str(reply.ok.key_expr))
                if kn:
                    alive.setdefault(kn[0], set()).add(kn[1])
        time.sleep(listen_s)
        sub.undeclare()
        processes = fleet.rows()
        fleet.close()
        return {"t_s": self.t, "processes": processes, "alive": {k: sorted(v, key=lambda s: (len(s), s)) for k, v in alive.items()},
                "agents": {i: {"rate_hz": m.rate_hz, "age_p50_ms": m.age_p50_ms, "age_p99_ms": m.age_p99_ms,
                               "sent": m.sent, "received": m.received, "dropped_malformed": m.dropped_malformed,
                               "neighbors": list(m.neighbors)} for i, m in sorted(stats.items())}}
