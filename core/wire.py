"""The wire language: typed messages, their encoding, and decoding that never raises.

Every message is a frozen msgspec Struct, tagged with its type name and carrying the schema version
``v`` and the sender's wall-clock timestamp ``stamp`` (seconds since the epoch; age is the only
signal of a queued link, since Zenoh does not drop under load). Units are in field names.
Messages travel as msgpack maps (field names included: robust to field order, ~2x larger than
arrays, still < 200 bytes), with unknown fields refused.

``decode(payload, Type)`` returns the message or ``None``. A malformed payload, a wrong type, a
wrong schema version, a non-finite number, an out-of-range id or an oversized list is counted in
``WireStats`` and logged at most once per second per reason; it never raises.

    >>> msg = Command(stamp=1.5, tick=7, id=3, vx_m_s=0.1, vy_m_s=-0.2)
    >>> decode(encode(msg), Command) == msg
    True
    >>> stats = WireStats()
    >>> decode(b"garbage", Command, stats) is None, stats.malformed
    (True, 1)
    >>> decode(encode(msg), Pose, stats) is None, stats.malformed    # right bytes, wrong type
    (True, 2)
    >>> bad = Command(stamp=1.5, tick=7, id=3, vx_m_s=float("nan"), vy_m_s=0.0)
    >>> decode(encode(bad), Command, stats) is None, stats.by_reason["non-finite"]
    (True, 1)
    >>> old = msgspec.msgpack.encode(dict(type="cmd", v=0, stamp=1.5, tick=7, id=3, vx_m_s=0.1, vy_m_s=0.2))
    >>> decode(old, Command, stats) is None, stats.by_reason["version"]
    (True, 1)
    >>> ragged = msgspec.msgpack.encode(dict(type="frame", v=1, tick=1, t_s=0.0, ids=[0, 1], x_m=[0.5], y_m=[0.5, 0.6],
    ...                                      theta_rad=[0.0, 0.0]))
    >>> decode(ragged, Frame, fresh := WireStats()) is None, fresh.by_reason["schema"]  # receivers index x_m by ids
    (True, 1)

Batches (hosts, ``agents/host.py``) carry many robots' entries packed as a numpy array of
``ENTRY`` records, so that a receiver handles a thousand entries with a few array operations
instead of a thousand structs; ``unpack`` drops (and counts) the entries outside the id range the
key names and the non-finite ones:

    >>> b = ExchangeBatch(tick=3, round=0, lo=10, hi=19, entries=pack([10, 12, 25], [0.1, 0.2, 0.3],
    ...                   [1.0, float("nan"), 1.0], [0.2, 0.2, 0.2]))
    >>> unpack(b, (10, 19), stats)["id"].tolist(), stats.by_reason["out-of-range"], stats.by_reason["non-finite"]
    ([10], 1, 2)
    >>> unpack(b, (10, 12), stats) is None, stats.by_reason["key-mismatch"]       # the key names another range
    (True, 1)

Other areas add their messages here (vehicle state/setpoint, leader input, haptic force, ...):
subclass ``Message`` with a unique ``tag`` and list the type in ``MESSAGES``.
"""

from __future__ import annotations

import logging
import math
import operator
import struct
import time
from collections import Counter
from typing import Annotated, Any, TypeVar, get_args, get_origin

import msgspec
import numpy as np

from zenswarm.core import keys  # noqa: F401  (re-exported: wire.keys.agent_state(...))

log = logging.getLogger(__name__)

WIRE_VERSION = 1
MAX_ID = 9999
MAX_LIST = 4096
MAX_PAYLOAD = 1 << 20

AgentId = Annotated[int, msgspec.Meta(ge=0, le=MAX_ID)]
Tick = Annotated[int, msgspec.Meta(ge=0)]
Round = Annotated[int, msgspec.Meta(ge=0, le=16)]
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
Floats = Annotated[list[float], msgspec.Meta(max_length=MAX_LIST)]
Ids = Annotated[list[AgentId], msgspec.Meta(max_length=MAX_LIST)]


class Message(msgspec.Struct, frozen=True, tag_field="type", kw_only=True, forbid_unknown_fields=True):
    """Base of every wire message: schema version and sender wall-clock stamp (s since epoch)."""

    v: int = WIRE_VERSION
    stamp: float = 0.0


class Pose(Message, tag="pose"):
    """Motion-capture pose of one robot at sim tick ``tick`` (time ``t_s``)."""

    tick: Tick
    t_s: float
    id: AgentId
    x_m: float
    y_m: float
    theta_rad: float


class Frame(Message, tag="frame"):
    """All poses of one tick, for viewers, monitors and the operator's status."""

    tick: Tick
    t_s: float
    ids: Ids
    x_m: Floats
    y_m: Floats
    theta_rad: Floats

    def __post_init__(self):  # on decode too: a frame of ragged lists is refused at the door (schema)
        if not len(self.ids) == len(self.x_m) == len(self.y_m) == len(self.theta_rad):
            raise ValueError(f"frame lists differ in length: ids {len(self.ids)}, x_m {len(self.x_m)}, "
                             f"y_m {len(self.y_m)}, theta_rad {len(self.theta_rad)}")


class Clock(Message, tag="clock"):
    """Sim time; ``mode`` is 'lockstep' or 'realtime'; ``dt_s`` the tick length."""

    tick: Tick
    t_s: float
    dt_s: float
    mode: str


class AgentState(Message, tag="state"):
    """Round 0 of the exchange: position and cell radius (0 if unknown) at a tick."""

    tick: Tick
    id: AgentId
    x_m: float
    y_m: float
    cell_radius_m: float = 0.0


class LawMsg(Message, tag="law"):
    """Round r >= 1 of the exchange: the agent's current vector z^(r-1) (e_i for r = 1), in m/s."""

    tick: Tick
    id: AgentId
    round: Round
    zx_m_s: float
    zy_m_s: float


class Command(Message, tag="cmd"):
    """Planar velocity command of one robot for one tick."""

    tick: Tick
    id: AgentId
    vx_m_s: float
    vy_m_s: float


class AgentStats(Message, tag="stats"):
    """Counters and message ages an agent publishes about itself (about once a second)."""

    id: AgentId
    pid: int
    ticks: int
    sent: int
    received: int
    dropped_malformed: int
    dropped_stale: int
    age_p50_ms: float
    age_p99_ms: float
    rate_hz: float
    centroid_error_m: float = 0.0
    neighbors: Ids = []
    density_version: Annotated[int, msgspec.Meta(ge=0)] = 0   # the newest density version it holds
    density_updates: Annotated[int, msgspec.Meta(ge=0)] = 0   # versions it took since it started (each once)
    cell_mass: float = 0.0                    # coverage: the mass of its Voronoi cell (the console's robot details)
    cmd_vx_m_s: float = 0.0                   # its last velocity command
    cmd_vy_m_s: float = 0.0


class ProcessStats(Message, tag="process"):
    """One process's health, a few times a second (``core/health.py``): who and where it is, and
    its figures (agents' control rate and message age, drops, restarts by its launcher). The
    console's fleet panel and ``operator status`` are built from these and from liveliness."""

    role: Name                                   # agent, host, sim, hub, console, viewer, operator, ...
    pid: int
    machine: Annotated[str, msgspec.Meta(max_length=253)] = ""   # the host name, or the deployment's name
    identity: Annotated[str, msgspec.Meta(max_length=64)] = ""   # the certificate's name ("" if insecure)
    ids: Ids = []                                # the robots it runs
    rate_hz: float | None = None                 # its loop's rate (a host: its slowest agent's); None: no loop
    age_p99_ms: float | None = None              # the age of what it hears, p99 (a host: its worst agent's)
    drops: Annotated[int, msgspec.Meta(ge=0)] = 0
    restarts: Annotated[int, msgspec.Meta(ge=0)] = 0


class ScenarioFile(Message, tag="scenario"):
    """The scenario the swarm runs, as its holder (simworld) read it: the file's name and TOML text."""

    name: Annotated[str, msgspec.Meta(max_length=255)]
    toml: Annotated[str, msgspec.Meta(max_length=MAX_PAYLOAD // 2)]


class DensityState(Message, tag="density"):
    """The shared density: ``version`` increases by one per change, in force from ``t_effective_s``.

    ``density`` is ``zenswarm.core.density.Density.to_dict()``; receivers validate it with
    ``Density.from_dict`` (a bad one is dropped and counted like any malformed message).
    """

    version: Annotated[int, msgspec.Meta(ge=0)]
    t_effective_s: float
    density: dict[str, Any]
    # the edit that made this version (empty for version 0 and for holders before authors existed)
    op: str = ""
    name: str = ""
    author: str = ""


class DensityEdit(Message, tag="edit"):
    """An operator's request: op is add | move | remove | weight | set; fields used by the op only.

    ``author`` is who asks, ``IDENTITY:NAME`` (the session's identity, the console's ``--name``,
    default user@host); the holder records it with the version it makes. Self-declared: the hub's
    access control is what limits edits to the operator identity.
    """

    op: str
    name: str = ""
    mean: Floats = []
    sigma: float = 0.0
    weight: float = 0.0
    velocity: Floats = []
    to: Floats = []
    over_s: float = 0.0
    density: dict[str, Any] = {}
    author: str = ""


class EditReply(Message, tag="reply"):
    ok: bool
    message: str
    version: int = 0
    t_effective_s: float = 0.0


class LeaderInput(Message, tag="leader"):
    """hsi: the operator device's input for the leader ``id`` at sim tick ``tick`` (time ``t_s``).

    ``seq`` increases by one per sample; the leader's velocity is (vx_m_s, vy_m_s); the device's
    deflection (dev_x_m, dev_z_m) is what the force is rendered against (eqs. 7-10).
    """

    tick: Tick
    t_s: float
    seq: Annotated[int, msgspec.Meta(ge=0)]
    id: AgentId
    vx_m_s: float
    vy_m_s: float
    dev_x_m: float
    dev_z_m: float


class HapticForce(Message, tag="haptic"):
    """hsi: the force the device renders, computed from the input ``seq`` (sent at ``input_stamp``)
    and the poses of tick ``tick``. ``moving`` is False when the leader input was zero (M~ undefined,
    no force). Force components are in device deflection units (H = 1: never more than the push);
    ``best_x``, ``best_y`` is the unit leader direction of largest M~."""

    tick: Tick
    seq: Annotated[int, msgspec.Meta(ge=0)]
    input_stamp: float
    moving: bool
    m_tilde: float
    m_max: float
    magnitude: float
    fx_dev: float
    fy_dev: float
    fz_dev: float
    best_x: float
    best_y: float


# ---- UAV pursuit (mavlink area). Vectors in the world frame (x east, y north, z up).

class VehicleState(Message, tag="uav_state"):
    """One UAV's telemetry as the bridge publishes it. ``t_s`` is the vehicle's clock (simulated
    vehicles: the simulation clock); ``mode`` the autopilot's MAVLink custom_mode; ``ready`` means
    airborne and taking velocity setpoints (PX4 offboard / ArduPilot guided)."""

    id: AgentId
    t_s: float
    x_m: float
    y_m: float
    z_m: float
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    armed: bool
    mode: int
    ready: bool


class VehicleSetpoint(Message, tag="uav_setpoint"):
    """A ground-velocity setpoint from a UAV's agent to the bridge."""

    id: AgentId
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float = 0.0


class PursuerClaim(Message, tag="claim"):
    """One round of the distributed relay assignment: own Zermelo time (eq. 118; None when the
    target is unreachable) and whether this pursuer holds the active role."""

    id: AgentId
    t_s: float
    time_to_target_s: float | None
    active: bool
    valid_s: float | None = None  # how long the claim stands (a slow claimant's period; None: the timeout)


class TargetState(Message, tag="target"):
    """The target as the simulated world's sensor sees it at sim time ``t_s`` (truth plus optional
    noise, like a motion-capture fix); ``moving`` once the chase has started, at sim time
    ``chase_start_s`` (None before): the origin of the chase clock, the wind's included. The flags
    are the referee's, passed on from its last TargetCommand."""

    t_s: float
    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    moving: bool
    captured: bool = False
    chase_start_s: float | None = None


class TargetCommand(Message, tag="target_cmd"):
    """The evader agent's ground-velocity command for the target, which the simulated world
    integrates (the world owns the target's truth), and the referee's chase flags."""

    vx_m_s: float
    vy_m_s: float
    moving: bool
    captured: bool = False
    chase_start_s: float | None = None


class PursuitEvent(Message, tag="pursuit_event"):
    """``kind``: start | capture | timeout."""

    kind: str
    t_s: float
    pursuer: AgentId | None = None


#: one entry of a batch: a robot id and three numbers, whose meaning the batch type gives
ENTRY = np.dtype([("id", "<u4"), ("a", "<f8"), ("b", "<f8"), ("c", "<f8")])
#: one ``ENTRY`` record for ``struct`` (a batch of a few entries is read in Python, not numpy)
ENTRY_STRUCT = struct.Struct("<Iddd")
assert ENTRY_STRUCT.size == ENTRY.itemsize
Entries = Annotated[bytes, msgspec.Meta(max_length=MAX_LIST * ENTRY.itemsize)]


class ExchangeBatch(Message, tag="batch"):
    """A host's exchange entries of one round for robots lo..hi (the range its key names).

    Round 0: (x_m, y_m, cell_radius_m) per robot; round r >= 1: (zx_m_s, zy_m_s, 0), the robot's
    z^(r-1) (e_i for r = 1). ``entries`` are packed ``ENTRY`` records (``pack``/``unpack``)."""

    tick: Tick
    round: Round
    lo: AgentId
    hi: AgentId
    entries: Entries


class CommandBatch(Message, tag="cmds"):
    """A host's planar velocity commands for tick ``tick``: (vx_m_s, vy_m_s, 0) per robot lo..hi."""

    tick: Tick
    lo: AgentId
    hi: AgentId
    entries: Entries


def pack(ids, a, b, c) -> bytes:
    """Entries (id, a, b, c) as the bytes of an ``ENTRY`` array."""
    out = np.empty(len(ids), dtype=ENTRY)
    out["id"], out["a"], out["b"], out["c"] = ids, a, b, c
    return out.tobytes()


def joined(parts) -> np.ndarray:
    """``ENTRY`` arrays end to end, through their bytes: ``np.concatenate`` promotes a structured
    dtype array by array (73 us for 25 one-robot batches on this machine, against 1.6 us so)."""
    return np.frombuffer(b"".join([p.tobytes() for p in parts]), dtype=ENTRY)


def unpack(batch: ExchangeBatch | CommandBatch, key_range: tuple[int, int], stats: WireStats) -> np.ndarray | None:
    """The batch's entries whose id lies in the range its key names and whose numbers are finite.

    A batch whose own range differs from its key's, or whose bytes are not whole entries, is
    dropped whole (None, counted); single bad entries are dropped and counted by reason."""
    arr = entries_of(batch, key_range, stats)
    if arr is None:
        return None
    ok = valid_entries(arr, *key_range, stats)
    return arr if ok.all() else arr[ok]


def entries_of(batch: ExchangeBatch | CommandBatch, key_range: tuple[int, int], stats: WireStats) -> np.ndarray | None:
    """The batch's entries, not yet checked one by one (``valid_entries``); None (counted) if the
    batch's own range differs from its key's or its bytes are not whole entries."""
    data = entry_bytes(batch, key_range, stats)
    return None if data is None else np.frombuffer(data, dtype=ENTRY)


def entry_bytes(batch: ExchangeBatch | CommandBatch, key_range: tuple[int, int], stats: WireStats) -> bytes | None:
    """``entries_of``, as the packed records (``ENTRY``, ``ENTRY_STRUCT``)."""
    lo, hi = key_range
    if (batch.lo, batch.hi) != (lo, hi):
        stats.drop("key-mismatch", f"key names {lo}-{hi}, the batch {batch.lo}-{batch.hi}")
        return None
    if len(batch.entries) % ENTRY.itemsize:
        stats.drop("malformed", f"{len(batch.entries)} bytes are not whole {ENTRY.itemsize}-byte entries")
        return None
    return batch.entries


def valid_entries(arr: np.ndarray, lo, hi, stats: WireStats) -> np.ndarray:
    """Mask of the entries whose id lies in lo..hi (numbers, or one pair per entry: several batches
    checked at once) and whose numbers are finite; the others are counted by reason."""
    ok = (arr["id"] >= lo) & (arr["id"] <= hi)
    if not ok.all():
        stats.drop("out-of-range", f"{int((~ok).sum())} entries outside their batch's range")
        stats.by_reason["out-of-range"] += int((~ok).sum()) - 1
    fin = np.isfinite(arr["a"]) & np.isfinite(arr["b"]) & np.isfinite(arr["c"])
    if not fin.all():
        stats.drop("non-finite", f"{int((~fin).sum())} entries")
        stats.by_reason["non-finite"] += int((~fin).sum()) - 1
    return ok & fin


MESSAGES: tuple[type[Message], ...] = (
    Pose, Frame, Clock, AgentState, LawMsg, Command, AgentStats, ProcessStats, ScenarioFile, DensityState, DensityEdit, EditReply,
    LeaderInput, HapticForce,
    VehicleState, VehicleSetpoint, PursuerClaim, TargetState, TargetCommand, PursuitEvent,
    ExchangeBatch, CommandBatch,
)

M = TypeVar("M", bound=Message)
_encoder = msgspec.msgpack.Encoder()
_decoders: dict[type, msgspec.msgpack.Decoder] = {}


def encode(msg: Message) -> bytes:
    return _encoder.encode(msg)


def stamped(msg: M) -> M:
    """A copy of ``msg`` with ``stamp`` set to now."""
    return msgspec.structs.replace(msg, stamp=time.time())


class WireStats:
    """Counts of dropped messages by reason, with a rate-limited log (one line per reason per second)."""

    def __init__(self, log_interval_s: float = 1.0):
        self.by_reason: Counter[str] = Counter()
        self.received = 0
        self._last_log: dict[str, float] = {}
        self._interval = log_interval_s

    @property
    def malformed(self) -> int:
        return sum(n for reason, n in self.by_reason.items() if reason != "stale")

    @property
    def stale(self) -> int:
        return self.by_reason["stale"]

    def drop(self, reason: str, detail: str = "") -> None:
        self.by_reason[reason] += 1
        now = time.monotonic()
        if now - self._last_log.get(reason, -math.inf) >= self._interval:
            self._last_log[reason] = now
            log.warning("dropped message (%s, %d so far): %s", reason, self.by_reason[reason], detail[:200])


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list | tuple):
        return all(_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    return True


_float_fields: dict[type, tuple[Any, Any, tuple[str, ...]]] = {}


def _plain(t: Any) -> Any:
    return get_args(t)[0] if get_origin(t) is Annotated else t


def _floatless(t: Any) -> bool:
    """An int, str or bool field, or a list of them (constrained or not): it cannot hold a NaN."""
    t = _plain(t)
    return t in (int, str, bool, bytes) or (get_origin(t) is list and _floatless(get_args(t)[0]))


def _getter(names: list[str]):
    """A function of a message: the tuple of its fields ``names``."""
    if len(names) > 1:
        return operator.attrgetter(*names)
    return (lambda m, n=names[0]: (getattr(m, n),)) if names else (lambda m: ())


def _all_finite(msg: Message) -> bool:
    """Every float in ``msg`` finite. The plain float fields and lists of floats (all the hot
    messages have) are summed: NaN and inf propagate through a sum, and a sum of finite floats
    overflows only past 1e307, which no field of ours can mean. Fields that can hold floats
    otherwise (dicts, optionals) are checked one by one."""
    fields = _float_fields.get(type(msg))
    if fields is None:
        hints = msgspec.structs.fields(type(msg))
        lists = [f.name for f in hints if _plain(f.type) == list[float]]
        fields = _float_fields[type(msg)] = (
            _getter([f.name for f in hints if f.type is float]), _getter(lists),
            tuple(f.name for f in hints if f.type is not float and f.name not in lists and not _floatless(f.type)))
    flat, lists, nested = fields
    return (math.isfinite(sum(flat(msg)) + sum(map(sum, lists(msg))))
            and (not nested or all(_finite(getattr(msg, name)) for name in nested)))


def decode(payload: Any, kind: type[M], stats: WireStats | None = None) -> M | None:
    """Decode ``payload`` (bytes, ZBytes) as ``kind``; on any problem count, log and return None."""
    stats = stats if stats is not None else WireStats()
    try:
        data = payload if isinstance(payload, bytes | bytearray | memoryview) else payload.to_bytes()
    except Exception as exc:  # noqa: BLE001 - whatever the transport hands us
        stats.drop("malformed", f"unreadable payload: {exc}")
        return None
    if len(data) > MAX_PAYLOAD:
        stats.drop("oversize", f"{len(data)} bytes")
        return None
    decoder = _decoders.get(kind)
    if decoder is None:
        decoder = _decoders[kind] = msgspec.msgpack.Decoder(kind)
    try:
        msg = decoder.decode(data)
    except msgspec.ValidationError as exc:
        reason = "version" if _looks_like_other_version(data, kind) else "schema"
        stats.drop(reason, f"{kind.__name__}: {exc}")
        return None
    except Exception as exc:  # noqa: BLE001 - msgspec.DecodeError and anything a fuzzer finds
        stats.drop("malformed", f"{kind.__name__}: {exc}")
        return None
    if msg.v != WIRE_VERSION:
        stats.drop("version", f"{kind.__name__} v{msg.v}, expected v{WIRE_VERSION}")
        return None
    if not _all_finite(msg):
        stats.drop("non-finite", f"{kind.__name__}: {msg!r}")
        return None
    stats.received += 1
    return msg


def _looks_like_other_version(data: bytes, kind: type) -> bool:
    try:
        raw = msgspec.msgpack.decode(data)
        return isinstance(raw, dict) and raw.get("type") == kind.__struct_config__.tag and raw.get("v") != WIRE_VERSION
    except Exception:  # noqa: BLE001
        return False


def age_s(msg: Message, now: float | None = None) -> float:
    """Wall-clock age of a message (sender and receiver on one clock, or NTP-synchronised hosts)."""
    return (time.time() if now is None else now) - msg.stamp
