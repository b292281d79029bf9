"""The hub's access control: a default-deny allow-list generated from the swarm's identities.

Why an allow-list: under Zenoh's ``default_permission: "allow"`` a deny rule is bypassed by a
wildcard key (a put on ``zenswarm/<swarm>/**`` reached a subscriber of the denied key, measured with
zenoh 1.10.2), so everything not listed here is refused. Subjects are certificate common names
(``core/identity.py``); ``zids`` are chosen by the client and authenticate nobody.

Each role has a table of (capability, keys) rows; a capability is the set of Zenoh messages and
directions that one kind of use needs under default deny (measured):

- ``publish``: the client's ``put`` in (the router's subscriber declarations go out to every
  identity: a publisher that hears of no subscriber drops its puts locally);
- ``subscribe``: its ``declare_subscriber`` in, matching ``put`` out;
- ``query``: its ``query`` in, the ``reply`` out;
- ``serve`` (a queryable): its ``declare_queryable`` and ``reply`` in, ``query`` out;
- ``token`` (liveliness): its ``liveliness_token`` in. Every identity may watch liveliness;
- ``relay``: everything but ``delete``, both ways: what one router forwards to another. On a
  router-to-router link the subject is the neighbouring router's certificate, not the robot behind
  it (zenoh issue 2137), so routers are trusted infrastructure and each router enforces the rights
  of the clients attached to it (``runtime/deploy.py: enforced_by``).

No identity may ``delete``. Key builders come from ``core/keys.py``; a row's keys are a function of
the swarm and the identity, so rows can be per robot id (``each_id``) or per identity (a host's
``who.chunk`` is its ``lo-hi`` range). Adding a key family is one row.

    >>> from zenswarm.core.identity import parse_identity
    >>> acl = acl_config("demo", [parse_identity("agent-3"), parse_identity("operator")])
    >>> acl["default_permission"], [s["cert_common_names"] for s in acl["subjects"]]
    ('deny', [['agent-3'], ['operator']])
    >>> sorted(allowed(acl, "agent-3", "ingress", "put"))     # as robot 3's agent, and as UAV 3's pursuer
    ['zenswarm/demo/agent/3/**', 'zenswarm/demo/batch/*/3-3', 'zenswarm/demo/cmds/3-3', 'zenswarm/demo/health/agent-3/*', 'zenswarm/demo/pursuit/claim/3', 'zenswarm/demo/uav/3/setpoint']
    >>> [k for k in allowed(acl_config("demo", [parse_identity("agents-0-49")]), "agents-0-49", "ingress", "put") if "0-49" in k]
    ['zenswarm/demo/batch/*/0-49', 'zenswarm/demo/cmds/0-49', 'zenswarm/demo/health/agents-0-49/*']
    >>> "zenswarm/demo/density/edit" in allowed(acl, "operator", "ingress", "query")
    True
    >>> allowed(acl, "agent-3", "ingress", "query")
    ['zenswarm/demo/density/state']
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from zenswarm.core import keys, ros2_acl
from zenswarm.core.identity import Identity
from zenswarm.core.ros2_acl import Ros2Access

#: capability -> ((flow, messages), ...)
CAPABILITIES: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "publish": (("ingress", ("put",)),),
    "subscribe": (("ingress", ("declare_subscriber",)), ("egress", ("put",))),
    "query": (("ingress", ("query",)), ("egress", ("reply",))),
    "serve": (("ingress", ("declare_queryable", "reply")), ("egress", ("query",))),
    "token": (("ingress", ("liveliness_token",)),),
    "relay": tuple((flow, ("put", "declare_subscriber", "query", "declare_queryable", "reply", "liveliness_token",
                           "declare_liveliness_subscriber", "liveliness_query")) for flow in ("ingress", "egress")),
}

Keys = Callable[[str, Identity], list[str]]


def each_id(build: Callable[[str, int], str]) -> Keys:
    """One key per robot the identity speaks for."""
    return lambda swarm, who: [build(swarm, i) for i in who.ids]


def id_range(build: Callable[[str, int, int], str]) -> Keys:
    """One key naming the identity's whole id range ``lo-hi`` (a host's batched keys)."""
    return lambda swarm, who: [build(swarm, min(who.ids), max(who.ids))]


def own_or_all(build: Callable[[str, int | None], str]) -> Keys:
    """One key per robot of an identity that speaks for some (a bridge of a share of the fleet),
    else the whole swarm's (the fleet's one bridge)."""
    return lambda swarm, who: [build(swarm, i) for i in who.ids] if who.ids else [build(swarm, None)]


def one(build: Callable[[str], str]) -> Keys:
    """One key for the whole swarm."""
    return lambda swarm, who: [build(swarm)]


#: role -> rows (capability, keys). The hub is the router itself: the rules filter the others.
TABLE: dict[str, list[tuple[str, Keys]]] = {
    "agent": [
        ("publish", each_id(keys.agent_all)),                     # its stats (and its cmd)
        ("token", each_id(lambda s, i: keys.alive(s, "agent", i))),
        ("subscribe", each_id(keys.sim_pose)),                    # its own robot's mocap pose
        ("subscribe", one(keys.density_state)),
        ("query", one(keys.density_state)),                       # late joiners
        ("subscribe", one(keys.leader_input)),                    # hsi: the leader follows the operator
        ("publish", id_range(lambda s, lo, hi: keys.batch(s, None, lo, hi))),  # a host's batches, any region
        ("publish", id_range(keys.cmd_batch)),                    # a host's commands for its robots
        ("subscribe", one(keys.batch_sub)),                       # other hosts' batches
        ("subscribe", one(keys.sim_frame)),                       # a host reads its robots' poses from the frame
        ("subscribe", one(keys.health)),                          # the other hosts' beats: who is still heard
    ],
    "sim": [
        ("publish", one(keys.sim_pose)),
        ("publish", one(keys.sim_clock)),
        ("publish", one(keys.sim_frame)),
        ("publish", one(keys.density_state)),
        ("serve", one(keys.density_state)),
        ("serve", one(keys.density_edit)),
        ("serve", one(keys.scenario)),                            # the swarm says what it runs
        ("subscribe", one(keys.agent_cmd)),
        ("subscribe", one(keys.cmd_batch)),                       # hosts' batched commands
        ("token", one(lambda s: keys.alive(s, "sim"))),
        ("subscribe", one(keys.health)),                          # the hosts' beats: who is still heard
    ],
    "operator": [
        ("query", one(keys.scenario)),
        ("subscribe", one(keys.health)),                          # the fleet's health (console, status)
        ("query", one(keys.density_edit)),
        ("query", one(keys.density_state)),
        ("publish", one(keys.leader_input)),                      # hsi device
        ("publish", one(keys.haptic_force)),                      # hsi feedback (the operator's side)
        ("subscribe", one(keys.leader_input)),
        ("subscribe", one(keys.haptic_force)),
        ("subscribe", one(keys.sim_clock)),
        ("subscribe", one(keys.sim_frame)),
        ("subscribe", one(keys.agent_stats)),
        ("subscribe", one(keys.density_state)),                   # the web console's live density
        ("token", one(lambda s: keys.alive(s, "operator"))),
        ("token", one(lambda s: keys.alive(s, "device"))),
    ],
    "viewer": [
        ("subscribe", one(keys.swarm_all)),
        ("query", one(keys.density_state)),
        ("query", one(keys.scenario)),
        ("token", one(lambda s: keys.alive(s, "viz"))),
    ],
    "coordinator": [                                              # TVD-C: the centralised baseline
        ("publish", one(keys.agent_cmd)),
        ("token", one(lambda s: keys.alive(s, "agent"))),         # it answers for every robot
        ("token", one(lambda s: keys.alive(s, "coordinator"))),
        ("subscribe", one(keys.sim_frame)),
        ("subscribe", one(keys.density_state)),
    ],
    "bridge": [                                                   # "bridge", or "bridge-<lo>-<hi>": its UAVs only
        ("publish", own_or_all(keys.uav_state)),
        ("subscribe", own_or_all(keys.uav_setpoint)),
        ("token", one(lambda s: keys.alive(s, "bridge"))),
        ("serve", one(keys.scenario)),                            # pursuit runs: the bridge holds the scenario
    ],
    "replay": [                                                   # zenswarm replay: a recorded run, every key it held
        ("publish", one(keys.swarm_all)),
        ("token", one(keys.alive)),                                # the recorded processes' presence
    ],
    "hub": [],
    "ros2": [],       # ROS 2 machines and tools: rights only in a run with [ros2] on (core/ros2_acl.py)
    "router": [("relay", one(keys.swarm_all))],                  # another machine's router (deployments)
}

#: UAV pursuit (issue 20). A pursuer is the agent of its UAV (``agent-<id>``, a host's
#: ``agents-<lo>-<hi>``): it commands only its own vehicles and claims only as itself. The bridge
#: carries telemetry and setpoints between MAVLink and Zenoh and holds each heard vehicle's token;
#: the fleet (simulated vehicles) moves the target, which the evader commands and referees.
UAV_TABLE: dict[str, list[tuple[str, Keys]]] = {
    "agent": [
        ("publish", each_id(keys.uav_setpoint)),                  # its own UAV's setpoint
        ("publish", each_id(keys.pursuit_claim)),                 # its own relay claim
        ("subscribe", each_id(keys.uav_state)),                   # its own UAV's telemetry
        ("subscribe", one(keys.pursuit_claim)),                   # every pursuer's claims
        ("subscribe", one(keys.target_state)),
        ("token", each_id(lambda s, i: keys.alive(s, "pursuer", i))),
    ],
    "bridge": [
        ("token", own_or_all(lambda s, i: keys.alive(s, "uav", i))),  # a vehicle's heartbeat heard
    ],
    "fleet": [
        ("publish", one(keys.target_state)),                      # the target as sensed
        ("subscribe", one(keys.target_command)),
        ("subscribe", one(keys.pursuit_event)),                   # the chase start sets the wind's clock
    ],
    "operator": [                                                 # the web console's pursuit view
        ("subscribe", one(keys.uav_state)),
        ("subscribe", one(keys.pursuit_claim)),
        ("subscribe", one(keys.target_state)),
        ("subscribe", one(keys.pursuit_event)),
    ],
    "evader": [
        ("publish", one(keys.target_command)),
        ("publish", one(keys.pursuit_event)),                     # start, capture, timeout
        ("subscribe", one(keys.uav_state)),                       # the referee watches every vehicle
        ("subscribe", one(keys.pursuit_claim)),
        ("subscribe", one(keys.target_state)),
    ],
}
TABLE = {role: TABLE.get(role, []) + UAV_TABLE.get(role, []) for role in {**TABLE, **UAV_TABLE}}
#: every identity publishes its own processes' health and tokens (``core/health.py``), keyed by its name
#: except ROS 2 machines and tools: they are no zenswarm process, and may publish nothing unasked (issue 21)
NO_HEALTH = ("ros2",)
OWN_HEALTH: list[tuple[str, Keys]] = [("publish", lambda swarm, who: [keys.health(swarm, who.name)]),
                                      ("token", lambda swarm, who: [keys.process_alive(swarm, who.name)])]

#: granted to every identity: declarations flowing out to it (they carry no data) and watching liveliness
COMMON = [
    ("egress", ("declare_subscriber", "declare_queryable"), keys.swarm_all),
    ("ingress", ("declare_liveliness_subscriber", "liveliness_query"), keys.alive),
    ("egress", ("liveliness_token", "reply"), keys.alive),
]


def acl_config(swarm: str, identities: Iterable[Identity], ros2: Ros2Access | None = None) -> dict:
    """The ``access_control`` section of the hub's configuration (pure: same input, same output);
    ``ros2``: this run's ROS 2 side, whose rows ``core/ros2_acl.py`` adds (none when it is off)."""
    identities = list(identities)
    rules, subjects, policies = [], [], []
    for who in identities:
        merged: dict[tuple[str, tuple[str, ...]], list[str]] = {}
        beats = OWN_HEALTH if who.role not in NO_HEALTH else []
        granted = [(capability, build(swarm, who)) for capability, build in [*TABLE[who.role], *beats]]
        granted += ros2_acl.rows(who.role, who, ros2) if ros2 else []
        for capability, key_exprs in granted:
            for flow, messages in CAPABILITIES[capability]:
                bucket = merged.setdefault((flow, messages), [])
                bucket += [k for k in key_exprs if k not in bucket]
        ids = []
        for n, ((flow, messages), key_exprs) in enumerate(merged.items()):
            ids.append(f"{who.name}/{n}")
            rules.append({"id": ids[-1], "permission": "allow", "flows": [flow], "messages": list(messages),
                          "key_exprs": key_exprs})
        subjects.append({"id": who.name, "cert_common_names": [who.name]})
        if ids:
            policies.append({"id": who.name, "rules": ids, "subjects": [who.name]})
    common = []
    for n, (flow, messages, build) in enumerate(COMMON):
        common.append(f"common/{n}")
        rules.append({"id": common[-1], "permission": "allow", "flows": [flow], "messages": list(messages),
                      "key_exprs": [build(swarm)]})
    for n, (flow, messages, key) in enumerate(ros2_acl.common(ros2) if ros2 else []):
        common.append(f"common/ros2/{n}")
        rules.append({"id": common[-1], "permission": "allow", "flows": [flow], "messages": list(messages),
                      "key_exprs": [key]})
    if identities:
        policies.append({"id": "common", "rules": common, "subjects": [w.name for w in identities]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def allowed(acl: dict, name: str, flow: str, message: str) -> list[str]:
    """The key expressions ``acl`` allows identity ``name`` for one message and direction (docs, tests)."""
    rules = {r["id"]: r for r in acl["rules"]}
    out: list[str] = []
    for p in acl["policies"]:
        if name in p["subjects"]:
            for rid in p["rules"]:
                r = rules[rid]
                if flow in r["flows"] and message in r["messages"]:
                    out += [k for k in r["key_exprs"] if k not in out]
    return out
