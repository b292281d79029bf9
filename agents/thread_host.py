"""Hosting for the pursuers, whose agents still run their own loops (the other roles are steppers
of the one host loop, ``agents/host.py``; the pursuers move there with their vectorised law).

Each agent runs its unchanged loop (``agents/pursuer.py``) on a thread of the host, over the
host's one Zenoh session: its own liveliness token, its own keys and counters. Zenoh hands a session's own publications to its own subscribers, so an agent hears its
host-mates exactly as it hears remote agents. An exception in one agent is contained: its
traceback goes to the host's log, its token is undeclared by its loop's ``finally`` (the others
see it go as if its process had died), and with ``restart_agents`` it starts again after a second.
"""

from __future__ import annotations

import logging
import os
import threading
import traceback

from zenswarm.core.session import SessionOptions, open_session

log = logging.getLogger(__name__)

RESTART_AFTER_S = 1.0


def _runner(role: str, scenario, scenario_path, opts: SessionOptions, lockstep: bool | None):
    """agent id, stop, session -> the agent's summary dict."""
    if role == "pursuer":
        from zenswarm.agents.pursuer import main

        return lambda i, stop, session: main(scenario, i, opts, stop, session=session)
    raise ValueError(f"thread hosting runs pursuer agents, got {role!r}")


def run_threads(role: str, scenario, scenario_path, ids, opts: SessionOptions, stop: threading.Event,
                restart_agents: bool = False, faults=(), lockstep: bool | None = None) -> dict:
    """Run one agent per id on its own thread over one session until ``stop``; the host's summary."""
    run = _runner(role, scenario, scenario_path, opts, lockstep)
    rows: dict[int, dict] = {}
    restarts = dict.fromkeys(ids, 0)
    fault_at = dict(faults)   # thread roles: the fault fires when the agent starts (its first round)

    def body(i: int) -> None:
        while not stop.is_set():
            try:
                if fault_at.pop(i, None) is not None:
                    raise RuntimeError(f"injected fault in agent {i}'s law")
                rows[i] = {**run(i, stop, session), "failed": None}
                return
            except Exception:  # noqa: BLE001 - one agent's failure must not stop the others
                tb = traceback.format_exc()
                log.error("agent %d (host pid %d) failed%s:\n%s", i, os.getpid(),
                          " (restarting)" if restart_agents else "", tb)
                rows[i] = {"id": i, "failed": tb.strip().splitlines()[-1]}
                if not restart_agents:
                    return
                restarts[i] += 1
                stop.wait(RESTART_AFTER_S)

    session = open_session(opts, role="client")
    try:
        threads = [threading.Thread(target=body, args=(i,), name=f"agent-{i}", daemon=True) for i in ids]
        for t in threads:
            t.start()
        log.info("host up (pid %d, %d %s agents)", os.getpid(), len(ids), role)
        for t in threads:
            t.join()
    finally:
        session.close()
    agents = [{**rows.get(i, {"id": i}), "id": i, "pid": os.getpid(), "restarts_in_host": restarts[i]} for i in ids]
    return {"pid": os.getpid(), "ids": list(ids), "role": role, "agents": agents}
