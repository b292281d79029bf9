"""A host's side of the batched exchange: what it sends, what it hears, which regions it hears.

A round (``Tick.exchange``, ``agents/stepper.py``) is one ``ExchangeBatch`` per (region, contiguous id
chunk) of the host's agents on ``batch/<region>/<lo>-<hi>``, then a wait for the live remote robots
the stepper expects. Batches wait in Zenoh ring buffers until the host drains them on its own
thread (``pump``): per message only its header is read (type, key, age, tick), then the drain's
entries are checked together (range, finite, not the host's own ids, round 0 inside the domain)
and filed in the ``BatchBox``. The host subscribes to the regions that meet its agents' listen
disks (``Step.listen``, widened to 1.5x at once, shrunk only when the need falls to half; all at
first and while an agent listens everywhere), so at a thousand robots it hears only its neighbourhood.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from zenswarm.agents.batchbox import BatchBox
from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.clock_offset import ClockOffsets
from zenswarm.core.geometry import REPORTED_POSITION_TOL_M
from zenswarm.core.presence import ZENOH_LEASE_S, Presence, RunningClock

log = logging.getLogger(__name__)

#: exchange samples held per region subscription between drains (a tick brings a few per host)
RING_CAPACITY = 4096
#: "auto" batch regions: up to this many hosts hear each other whole (``batch_region_side``)
LOCALISE_ABOVE_HOSTS = 50
#: a drain of at most this many entries is checked entry by entry in Python, a larger one in numpy:
#: measured on this machine, a drain of one-robot batches cost a host of one more in numpy calls
#: than the old per-agent loop spent on the same messages (docs/runtime.md, "Hosting")
FEW_ENTRIES = 64
#: a pause of the host (no tick) counts at most this much of a robot's silence (``RunningClock``)
PAUSE_COUNTS_S = 0.5


def batch_region_side(setting, domain, n: int, k: int) -> float:
    """The batch keys' region side: a number as given, or "auto".

    "auto" is one region (no localisation) while there are at most ``LOCALISE_ABOVE_HOSTS`` hosts,
    else about one host's share of the domain, sqrt(area K / N). Localising pays only when hosts
    are many: each region change declares and undeclares subscriptions that every session hears
    of, and hosts of one robot localised at N = 12 and 25 ran at a quarter to an eighth of the
    rate of hearing everyone (docs/runtime.md); at N = 200, K = 25 (8 hosts) 1 m regions gave 3.1
    messages per agent-tick, one region 0.56.

    >>> batch_region_side("auto", [[0, 0], [10, 0], [10, 10], [0, 10]], 1000, 10)   # 100 hosts: sqrt(100 * 10 / 1000)
    1.0
    >>> batch_region_side("auto", [[0, 0], [10, 0], [10, 10], [0, 10]], 25, 1), batch_region_side(2.0, None, 1000, 100)
    (inf, 2.0)
    """
    if setting != "auto":
        return float(setting)
    if -(-n // max(k, 1)) <= LOCALISE_ABOVE_HOSTS:
        return math.inf
    poly = np.asarray(domain, dtype=float)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return math.sqrt(area * k / max(n, 1))


@dataclass(frozen=True)
class RegionGrid:
    """Square regions of side ``size`` over the domain's bounding box (the batch keys' ``<r>``).

    >>> g = RegionGrid.for_domain([[0, 0], [1, 0], [1, 1], [0, 1]], 0.3)
    >>> g.shape, g.of(np.array([[0.1, 0.95], [1.0, 0.0]])).tolist(), g.boxes()[-1].round(6).tolist()
    ((4, 4), [[0, 3], [3, 0]], [0.9, 0.9, 1.0, 1.0])
    """

    lo: tuple[float, float]
    hi: tuple[float, float]
    size: float

    @staticmethod
    def for_domain(polygon, size: float) -> RegionGrid:
        poly = np.asarray(polygon, dtype=float)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        return RegionGrid((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), float(size))

    @property
    def shape(self) -> tuple[int, int]:
        return (max(1, math.ceil((self.hi[0] - self.lo[0]) / self.size - 1e-9)),
                max(1, math.ceil((self.hi[1] - self.lo[1]) / self.size - 1e-9)))

    def regions(self) -> list[tuple[int, int]]:
        nx, ny = self.shape
        return [(i, j) for i in range(nx) for j in range(ny)]

    def of(self, xy: np.ndarray) -> np.ndarray:
        """(M, 2) region indices of the points ``xy`` (clipped to the grid)."""
        g = np.floor((np.asarray(xy, float).reshape(-1, 2) - self.lo) / self.size).astype(int)
        return np.clip(g, 0, np.array(self.shape) - 1)

    def boxes(self) -> np.ndarray:
        """(M, 4) x0, y0, x1, y1 of each region, in ``regions()`` order (the last row and column end at ``hi``)."""
        r = np.array(self.regions(), dtype=float)
        nx, ny = self.shape
        size = min(self.size, np.finfo(float).max)      # one infinite region: 0 * inf is nan
        x0, y0 = self.lo[0] + r[:, 0] * size, self.lo[1] + r[:, 1] * size
        x1 = np.where(r[:, 0] == nx - 1, self.hi[0], x0 + size)
        y1 = np.where(r[:, 1] == ny - 1, self.hi[1], y0 + size)
        return np.stack([x0, y0, x1, y1], axis=1)


def half_planes(poly: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(m, 2) inward unit normals and (m,) offsets of a CCW convex polygon's edges, moved out by
    ``tol``: q lies inside (within tol) iff ``normal @ q >= offset`` for every edge, as
    ``core.geometry.inside_convex`` says, in one product for a whole batch.

    >>> normal, offset = half_planes(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), 1e-3)
    >>> (np.array([[0.5, 1.0005], [0.5, 1.1]]) @ normal.T >= offset).all(axis=1).tolist()
    [True, False]
    """
    e = np.roll(poly, -1, axis=0) - poly
    normal = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return normal, (normal * poly).sum(axis=1) - tol


def regions_meeting(boxes: np.ndarray, xy: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(M,) mask of the region boxes (x0, y0, x1, y1) that meet some disk (centre ``xy[k]``, radius
    ``radius[k]``): the nearest-point test, region by region (tests/test_runtime_simworld.py)."""
    dx = np.maximum(np.maximum(boxes[None, :, 0] - xy[:, None, 0], 0.0), xy[:, None, 0] - boxes[None, :, 2])
    dy = np.maximum(np.maximum(boxes[None, :, 1] - xy[:, None, 1], 0.0), xy[:, None, 1] - boxes[None, :, 3])
    return (dx * dx + dy * dy <= (radius * radius)[:, None]).any(axis=0)


class Exchange:
    """The batched exchange of a host's agents ``ids`` among ``n`` robots (module docstring)."""

    def __init__(self, swarm: str, domain: np.ndarray, n: int, ids, region_size_m: float, max_age_s: float,
                 stats: wire.WireStats, ages: AgeHistogram, silence_s: float = ZENOH_LEASE_S):
        self.swarm, self.domain, self.n, self.max_age_s = swarm, domain, n, max_age_s
        self.stats, self.ages = stats, ages
        self.grid = RegionGrid.for_domain(domain, region_size_m)
        self._regions = self.grid.regions()
        self._boxes = self.grid.boxes()
        self._half_planes = normal, offset = half_planes(domain, REPORTED_POSITION_TOL_M)
        self._planes = list(zip(normal[:, 0].tolist(), normal[:, 1].tolist(), offset.tolist()))
        self.chunks = keys.id_chunks(ids)
        self._chunk_lo = np.array([c[0] for c in self.chunks])
        self.hosted = np.zeros(n, dtype=bool)
        self.hosted[list(ids)] = True
        self._hosted_set = frozenset(int(i) for i in ids)
        self.box = BatchBox(n, self.pump)
        # remote agents: a token, and batches not silent for the link's lease while the host runs
        # (core/presence.py: the batches are the beats)
        self.presence = Presence(n, silence_s)
        self.clock = RunningClock(min(PAUSE_COUNTS_S, silence_s / 2))
        self.clocks = ClockOffsets()             # each sending chunk's clock, for the ages (core/clock_offset.py)
        self._lock = threading.Lock()
        self._routes: dict[str, tuple] = {}
        self._pubs: dict[tuple, object] = {}
        self._rings: list = []
        self._subs: dict[object, object] = {}          # region (None: all) -> subscriber
        self._resubscribing = threading.Event()
        self.session = None
        self.tick_now = -1             # the tick in progress: a batch of an earlier one is late
        self.batches_sent = self.batches_received = self.late = 0

    def open(self, session) -> list:
        """Hear every region and the agents' liveliness; returns what the session must hold."""
        self.session = session
        self.set_regions(None)
        return [session.liveliness().declare_subscriber(keys.alive(self.swarm, "agent"), self._on_alive, history=True)]

    def live_remote(self) -> np.ndarray:
        """(n,) the live agents of other hosts (whom an exchange round can wait for)."""
        with self._lock:
            return self.presence.present(self.clock.read()) & ~self.hosted

    def _on_alive(self, sample) -> None:
        with self._lock:
            self.presence.on_token(sample)

    # what is heard ---------------------------------------------------------------------------------
    def pump(self) -> int:
        """Drain the ring buffers and file what they held; how many samples that was."""
        samples = []
        for sub in self._rings:
            try:
                while (sample := sub.try_recv()) is not None:
                    samples.append(sample)
            except Exception as exc:  # noqa: BLE001 - a region subscription undeclared under us
                log.debug("batch drain: %s", exc)
        if samples:
            self.file(samples)
        return len(samples)

    def file(self, samples) -> None:
        """Check the batches of one drain and file their entries (module docstring)."""
        parts, heads, now = [], [], time.time()
        for sample in samples:
            key = str(sample.key_expr)
            route = self._routes.get(key)
            if route is None:
                if len(self._routes) > 65536:
                    self._routes.clear()
                route = self._routes[key] = keys.batch_of(key) or ()
            if not route:
                self.stats.drop("unexpected-key", key)
                continue
            msg = wire.decode(sample.payload, wire.ExchangeBatch, self.stats)
            if msg is None:
                continue
            self.batches_received += 1
            age, late_s = now - msg.stamp, self.clocks.age_s(route[1:], msg.stamp, now)   # skew cancels in late_s
            if late_s > self.max_age_s or msg.tick < self.tick_now:
                if late_s > self.max_age_s:
                    self.stats.drop("stale", f"batch {route[1]}-{route[2]} late by {late_s:.3f} s")
                else:
                    self.late += 1
                self._heard(np.arange(route[1], route[2] + 1))   # too late to use: its host is alive all the same
            elif (data := wire.entry_bytes(msg, route[1:], self.stats)) is not None and data:
                parts.append(data)
                heads.append((msg.tick, msg.round, route[1], route[2], age, len(data) // wire.ENTRY.itemsize))
        if sum(h[5] for h in heads) > FEW_ENTRIES:
            self._file_entries(np.frombuffer(b"".join(parts), dtype=wire.ENTRY), np.array(heads))
        elif parts:
            self._file_few(parts, heads)

    def _file_few(self, parts: list[bytes], heads: list[tuple]) -> None:
        """``_file_entries``'s checks and counts, entry by entry (tests/test_host_exchange.py: the same
        result); a batch whose entries all pass is filed as the bytes it came in."""
        kept: dict[tuple[int, int], tuple[list, list]] = {}
        bad = dict.fromkeys(("out-of-range", "non-finite", "unknown-id", "out-of-domain"), 0)
        planes, hosted, n, finite = self._planes, self._hosted_set, self.n, math.isfinite
        for data, (tick, rnd, lo, hi, age, count) in zip(parts, heads):
            good = []
            for entry in wire.ENTRY_STRUCT.iter_unpack(data):
                i, a, b, c = entry
                out, nonfinite = not lo <= i <= hi, not (finite(a) and finite(b) and finite(c))
                if out or nonfinite:
                    bad["out-of-range"] += out
                    bad["non-finite"] += nonfinite
                elif i >= n or i in hosted:
                    bad["unknown-id"] += 1
                elif rnd == 0 and any(nx * a + ny * b < off for nx, ny, off in planes):
                    bad["out-of-domain"] += 1
                else:
                    good.append(entry)
            if good:
                self.ages.add(age)
                chunks, ids = kept.setdefault((tick, rnd), ([], []))
                chunks.append(data if len(good) == count else b"".join(wire.ENTRY_STRUCT.pack(*e) for e in good))
                ids += [e[0] for e in good]
        for reason, count in bad.items():
            self._drop(reason, count)
        for (tick, rnd), (chunks, ids) in kept.items():
            self.box.put_bytes(tick, rnd, b"".join(chunks), ids)
            self._heard(ids)

    def _heard(self, ids) -> None:
        """Robots ``ids`` sent a batch: they are not silent (core/presence.py, the batches are the beats)."""
        with self._lock:
            self.presence.beat(ids, self.clock.read())

    def _file_entries(self, arr: np.ndarray, heads: np.ndarray) -> None:
        """``arr``: the entries of the messages ``heads`` (tick, round, lo, hi, age, count), in order."""
        msg = np.repeat(np.arange(len(heads)), heads[:, 5].astype(int))
        ok = wire.valid_entries(arr, heads[msg, 2], heads[msg, 3], self.stats)
        ids = arr["id"]
        own = ok & ((ids >= self.n) | self.hosted[np.minimum(ids, self.n - 1)])   # beyond the scenario, or ours
        self._drop("unknown-id", int(own.sum()))
        ok &= ~own
        if (first := heads[msg, 1] == 0).any():   # positions: one outside would be a phantom neighbour
            normal, offset = self._half_planes
            inside = (np.outer(arr["a"], normal[:, 0]) + np.outer(arr["b"], normal[:, 1]) >= offset).all(axis=1)
            self._drop("out-of-domain", int((ok & first & ~inside).sum()))
            ok &= inside | ~first
        used = np.bincount(msg[ok], minlength=len(heads)) > 0
        for age in heads[used, 4].tolist():
            self.ages.add(age)
        tick_round = heads[msg, 0] * 1024 + heads[msg, 1]
        for key in np.unique(tick_round[ok]).tolist():
            self.box.put(int(key // 1024), int(key % 1024), arr[ok & (tick_round == key)])
        self._heard(ids[ok])

    def _drop(self, reason: str, count: int) -> None:
        if count:
            self.stats.drop(reason, f"{count} entries")
            self.stats.by_reason[reason] += count - 1

    # what is sent ----------------------------------------------------------------------------------
    def round(self, k: int, rnd: int, ids: np.ndarray, xy: np.ndarray, a, b, c, expected: np.ndarray,
              budget: float) -> np.ndarray:
        """Send one round of the agents' entries, wait for ``expected`` up to ``budget``; the round's live entries."""
        self._send(k, rnd, ids, xy, a, b, c)
        self.box.wait_for(k, rnd, expected & self.live_remote(), budget)
        got = self.box.entries(k, rnd)
        # a robot heard in this round is not silent: only its token (gone: its process died) counts
        return got[(self.presence.tokens | self.hosted)[got["id"]]]

    def _send(self, k: int, rnd: int, ids: np.ndarray, xy: np.ndarray, a, b, c) -> None:
        """One batch per (region, id chunk) of the agents at ``xy``; also filed for the host's own agents."""
        local = np.empty(len(ids), dtype=wire.ENTRY)
        local["id"], local["a"], local["b"], local["c"] = ids, a, b, c
        self.box.put(k, rnd, local)
        now = time.time()
        if len(self._regions) == 1 and len(self.chunks) == 1:   # one message: no grouping to do
            self._put_batch(k, rnd, (0, 0), *self.chunks[0], local, now)
            return
        g = self.grid.of(xy)
        ny = self.grid.shape[1]
        chunk = np.searchsorted(self._chunk_lo, ids, side="right") - 1
        group = (g[:, 0] * ny + g[:, 1]) * len(self.chunks) + chunk
        for grp in np.unique(group):
            pick = group == grp
            self._put_batch(k, rnd, tuple(g[pick][0].tolist()), *self.chunks[int(grp % len(self.chunks))], local[pick], now)

    def _put_batch(self, k: int, rnd: int, region: tuple, lo: int, hi: int, entries: np.ndarray, now: float) -> None:
        pub = self._pubs.get((region, lo, hi))
        if pub is None:
            pub = self._pubs[(region, lo, hi)] = self.session.declare_publisher(keys.batch(self.swarm, region, lo, hi))
        pub.put(wire.encode(wire.ExchangeBatch(stamp=now, tick=k, round=rnd, lo=lo, hi=hi, entries=entries.tobytes())))
        self.batches_sent += 1

    # which regions are heard -----------------------------------------------------------------------
    def maybe_resubscribe(self, xy: np.ndarray, listen: np.ndarray) -> None:
        if len(self._boxes) == 1 or self._resubscribing.is_set():
            return
        held = set(self._regions) if None in self._subs else set(self._subs)
        wanted = self._wanted_regions(xy, listen)
        if wanted <= held and 2 * len(wanted) > len(held):
            return
        self._resubscribing.set()   # declaring subscribers blocks: off the tick's path
        threading.Thread(target=self._resubscribe, args=(self._wanted_regions(xy, 1.5 * listen),), daemon=True).start()

    def _wanted_regions(self, xy: np.ndarray, radius: np.ndarray) -> set:
        return {self._regions[m] for m in np.flatnonzero(regions_meeting(self._boxes, xy, radius))}

    def _resubscribe(self, wanted: set) -> None:
        try:
            self.set_regions(None if wanted >= set(self._regions) else wanted)
        except Exception as exc:  # noqa: BLE001 - the session may be closing under us
            log.debug("resubscribe failed: %s", exc)
        finally:
            self._resubscribing.clear()

    def set_regions(self, wanted: set | None) -> None:
        """One ring-buffered subscription per wanted region, or one wildcard (None: every region)."""
        import zenoh

        want = {None} if wanted is None else set(wanted)
        for r in [r for r in self._subs if r not in want]:
            self._subs.pop(r).undeclare()
        for r in want - set(self._subs):
            self._subs[r] = self.session.declare_subscriber(keys.batch_sub(self.swarm, r),
                                                            zenoh.handlers.RingChannel(RING_CAPACITY),
                                                            allowed_origin=zenoh.Locality.REMOTE)
        self._rings = list(self._subs.values())    # one assignment: the pump sees old or new

    def regions_heard(self) -> int:
        return len(self._regions) if None in self._subs else len(self._subs)
