"""The UAV agent roles of ``zenswarm agent --role pursuer|evader`` (``run_role``)."""

from __future__ import annotations

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions

ROLES = ("pursuer", "evader")


def run_role(role: str, scenario_path, pursuer_id: int | None = None, session: SessionOptions = SessionOptions(),
             single_pursuer: int | None = None) -> dict:
    """Run a pursuer (a host of one, its UAV's agent) or the evader/referee (a host of no robot,
    identity ``evader``) in the one host loop (``cli/host.serve``) until it ends; its summary."""
    from zenswarm.cli.host import serve

    if role == "pursuer":
        if pursuer_id is None:
            raise ZenswarmError("--role pursuer needs --id")
        summary = serve(scenario_path, (pursuer_id,), "pursuer", None, None, False, None, single_pursuer, (), session)
        # a host of one: its pursuer's row, with the host's counters beside it (as zenswarm agent prints)
        return {**{k: v for k, v in summary.items() if k != "agents"}, **summary["agents"][0]}
    if role == "evader":    # the referee's summary, with the loop's pid, role, ticks and law_cpu_s
        return serve(scenario_path, (0,), "evader", None, None, False, None, single_pursuer, (), session)
    raise ZenswarmError(f"unknown role {role!r} (expected one of: {', '.join(ROLES)})")

