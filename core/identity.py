"""Process identities: one certificate per process role, named so the hub can read its rights off it.

An identity is a folder ``DIR/<name>/{ca.pem, cert.pem, key.pem}`` whose certificate's common name
is ``<name>``; the hub's access control (``core/acl.py``) gives each name its role's rights. Names:
``hub`` (the router), ``operator``, ``sim``, ``bridge``, ``viewer``, ``coordinator``, ``ros2`` (ROS 2
machines and tools, ``core/ros2_acl.py``), ``replay``, ``fleet`` and ``evader`` (UAV pursuit), ``agent-<id>``
for a process running one robot, ``agents-<lo>-<hi>`` for one process hosting robots lo..hi, ``bridge-<id>`` / ``bridge-<lo>-<hi>``
for a bridge linking only those UAVs (a companion computer's share of a fleet, ``zenswarm bridge
--ids``), and ``router-<machine>`` for the router of one machine of a deployment (``runtime/deploy.py``).

    >>> [i.name for i in swarm_identities([[0], [1], [2, 3, 4]])]
    ['hub', 'operator', 'sim', 'bridge', 'viewer', 'coordinator', 'ros2', 'replay', 'agent-0', 'agent-1', 'agents-2-4']
    >>> parse_identity("agents-2-4")
    Identity(name='agents-2-4', role='agent', ids=(2, 3, 4))
    >>> parse_identity("agent-7").chunk, parse_identity("agents-2-4").chunk
    ('7', '2-4')
    >>> parse_identity("viewer").ids, parse_identity("router-rack-a").role
    ((), 'router')
    >>> parse_identity("bridge-3-5"), bridge_identity([7]).name
    (Identity(name='bridge-3-5', role='bridge', ids=(3, 4, 5)), 'bridge-7')
    >>> agent_identity([4, 6])
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: a process hosting several robots needs a contiguous id range, got [4, 6]
    >>> default_credentials_dir("demo", {"XDG_STATE_HOME": "/s"}).as_posix()
    '/s/zenswarm/demo/credentials'
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.keys import check_swarm

#: identities every swarm has, whatever its robots (the hub is the router's own certificate)
#: ros2: ROS 2 machines and tools; replay: zenswarm replay
FIXED = ("hub", "operator", "sim", "bridge", "viewer", "coordinator", "ros2", "replay")
#: UAV pursuit's own processes beside the bridge: the simulated vehicles (they move the target) and
#: the evader (it commands the target and referees); a pursuer is its UAV's agent (``agent-<id>``)
UAV_ROLES = ("fleet", "evader")
_AGENT = re.compile(r"^agent-(\d{1,6})$")
_HOST = re.compile(r"^agents-(\d{1,6})-(\d{1,6})$")
_BRIDGE = re.compile(r"^bridge-(\d{1,6})(?:-(\d{1,6}))?$")
_ROUTER = re.compile(r"^router-[a-z0-9](?:[a-z0-9-]{0,30}[a-z0-9])?$")   # deploy.py's machine names


@dataclass(frozen=True)
class Identity:
    name: str
    role: str                   # one of FIXED or UAV_ROLES, 'agent' or 'router'
    ids: tuple[int, ...] = ()   # the robots an agent identity speaks for

    @property
    def chunk(self) -> str:
        """The id chunk of this identity's keys: ``'7'`` for one robot, ``'lo-hi'`` for a host's range."""
        if not self.ids:
            raise ZenswarmError(f"identity {self.name!r} speaks for no robot")
        return str(self.ids[0]) if len(self.ids) == 1 else f"{self.ids[0]}-{self.ids[-1]}"


def agent_identity(ids: Iterable[int]) -> Identity:
    """The identity of a process running exactly these robots (one id, or a contiguous range)."""
    ids = sorted(int(i) for i in ids)
    if not ids or ids[0] < 0:
        raise ZenswarmError(f"an agent identity needs robot ids >= 0, got {ids}")
    if ids != list(range(ids[0], ids[0] + len(ids))):
        raise ZenswarmError(f"a process hosting several robots needs a contiguous id range, got {ids}")
    name = f"agent-{ids[0]}" if len(ids) == 1 else f"agents-{ids[0]}-{ids[-1]}"
    return Identity(name, "agent", tuple(ids))


def bridge_identity(ids: Iterable[int]) -> Identity:
    """The identity of a bridge linking exactly these UAVs (one id, or a contiguous range)."""
    agent = agent_identity(ids)
    return Identity(agent.name.replace("agents-", "bridge-").replace("agent-", "bridge-"), "bridge", agent.ids)


def parse_identity(name: str) -> Identity:
    """The identity a folder or certificate name stands for; ZenswarmError for any other name."""
    if name in FIXED or name in UAV_ROLES:
        return Identity(name, name)
    if m := _AGENT.match(name):
        return agent_identity([int(m.group(1))])
    if (m := _HOST.match(name)) and int(m.group(1)) < int(m.group(2)):
        return agent_identity(range(int(m.group(1)), int(m.group(2)) + 1))
    if (m := _BRIDGE.match(name)) and (m.group(2) is None or int(m.group(1)) < int(m.group(2))):
        return bridge_identity(range(int(m.group(1)), int(m.group(2) or m.group(1)) + 1))
    if _ROUTER.match(name):
        return Identity(name, "router")
    raise ZenswarmError(f"not a zenswarm identity name: {name!r} (expected one of {', '.join(FIXED + UAV_ROLES)}, "
                        f"agent-<id>, agents-<lo>-<hi>, bridge-<lo>-<hi> or router-<machine>)")


def swarm_identities(groups: Iterable[Iterable[int]]) -> list[Identity]:
    """Every identity a swarm needs: the fixed roles, then one per agent process (its ids)."""
    return [Identity(n, n) for n in FIXED] + [agent_identity(g) for g in groups]


def pursuit_identities(groups: Iterable[Iterable[int]]) -> list[Identity]:
    """A UAV pursuit swarm's identities: a swarm's, then the fleet's and the evader's.

    >>> [i.name for i in pursuit_identities([[0], [1]])][-4:]
    ['agent-0', 'agent-1', 'fleet', 'evader']
    """
    return swarm_identities(groups) + [Identity(n, n) for n in UAV_ROLES]


#: a credentials folder's or bundle's revocation list (``zenswarm credentials revoke``): a JSON list of names
REVOKED = "revoked.json"


def read_revoked(folder: Path) -> set[str]:
    """The identity names revoked in a credentials folder or bundle (none if it has no list)."""
    path = Path(folder) / REVOKED
    try:
        names = json.loads(path.read_text())
    except FileNotFoundError:
        return set()
    except (OSError, ValueError) as exc:
        raise ZenswarmError(f"{path}: unreadable revocation list ({exc}); every router reads it") from None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ZenswarmError(f"{path}: a revocation list is a JSON list of identity names")
    return set(names)


def default_credentials_dir(swarm: str, env: Mapping[str, str] = os.environ) -> Path:
    """``$XDG_STATE_HOME/zenswarm/<swarm>/credentials`` (``~/.local/state`` when unset)."""
    state = env.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "zenswarm" / check_swarm(swarm) / "credentials"
