"""Entry point of the UAV agent roles: ``python -m zenswarm.agents.uav_main --role pursuer --id 3 SCENARIO``.

``zenswarm agent --role pursuer|evader`` calls ``run_role`` (the same options); this module also
runs on its own so the roles can be started before the shared ``zenswarm agent`` command exists.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import INSECURE_ENDPOINT, SessionOptions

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zenswarm.agents.uav_main")
    ap.add_argument("scenario")
    ap.add_argument("--role", required=True, choices=ROLES)
    ap.add_argument("--id", type=int, default=None)
    ap.add_argument("--swarm", default="default")
    ap.add_argument("--endpoint", default=INSECURE_ENDPOINT, help="the hub's endpoint (plain tcp here; `zenswarm agent --role` runs secure)")
    ap.add_argument("--single-pursuer", type=int, default=None)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s: %(message)s")
    try:
        summary = run_role(args.role, args.scenario, args.id, SessionOptions(args.swarm, args.endpoint, insecure=True),
                           args.single_pursuer)
        print(json.dumps(summary), flush=True)
    except ZenswarmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
