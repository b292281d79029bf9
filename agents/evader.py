"""The evader agent (``zenswarm agent --role evader``): the target, and the referee of the chase.

The target is a ground vehicle unaffected by the wind (report section 3.4, eq. 117) whose truth the
simulated world owns (simworld/target.py, in the UAV fleet process): this agent *commands* its
ground velocity (``TargetCommand`` at ``evader.rate_hz``) and sees it, as the pursuers do, through
the world's ``TargetState`` (a motion-capture-like fix, ``evader.sensor_noise_m``). Strategies:

- ``straight``: v_T from the chase start (X_T(tau) = start + v_T tau), the report's case
  (v_T = [-0.4, -0.5]);
- ``relay-suboptimal``: the report's suboptimal relay evasion (games.relay_evasion.
  suboptimal_heading) at ``evader.speed_m_s``, against the active pursuer (from the claims) with
  the other pursuers as guards, integrated per tick;
- ``spdg``: the suicidal pedestrian's optimal turn (games.spdg, eq. 44) against the active
  pursuer (the nearest while nobody holds the role), turning radius ``evader.turn_radius_m``;
- ``circuit``: laps the circle about the origin through ``evader.start`` (benchmarks).
The laws are in agents/evader_laws.py.

The chase starts at sim time t0 >= pursuit.start_s, once every vehicle reports ready and every
pursuer has been heard for one claim timeout, its listening time (or ``START_WAIT_S`` after
start_s at the latest): a loaded machine then
delays the chase instead of spoiling it. t0 travels in every TargetState (``chase_start_s``) and
in a PursuitEvent; the simulated world and the pursuers run the wind on the chase clock
max(t - t0, 0), so the report's w(t) has its t = 0 at the chase start whatever the delay.

As referee it watches every VehicleState and PursuerClaim: capture is the first moment the active
pursuer (by its last claim) is within ``capture_radius_m`` of the target in the plane; it records
the active sequence and its switch times from the claims, then prints one JSON summary and exits
(also on max_duration_s).

Like every role it is a stepper of the one host loop (``agents/host.py``): ``EvaderStepper``, the
shell around the pure ``EvaderStep`` (when the chase starts and ends, what the target is
commanded) and ``Referee`` (the bookkeeping).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from zenswarm.agents.evader_laws import opponent, strategy_function
from zenswarm.agents.stepper import Step, Stepper, Tick
from zenswarm.core import keys, wire

#: longest wait past start_s for every vehicle and pursuer (a dead one must not hold the chase
#: forever); bring-up of 12 vehicles, the bridge and 12 agents took over 30 s at load ~54
START_WAIT_S = 60.0
#: how long the referee goes on ticking after the chase ends, so the pursuers hear "captured"
LINGER_S = 0.5


def _react(law, referee, xy, t, last_t) -> np.ndarray:
    """One tick of a reacting evader: the velocity command from the law against its opponent (the
    active pursuer, else the nearest); the simulated world integrates it."""
    dt = 0.0 if last_t["t"] is None else max(0.0, t - last_t["t"])
    last_t["t"] = t
    against = opponent(referee.active, referee.positions, xy)
    if against is None:
        return np.zeros(2)
    guards = [p for i, p in referee.positions.items() if i != against]
    return law(xy, referee.positions[against], np.array(guards).reshape(-1, 2), dt)


@dataclass(frozen=True, eq=False)
class EvaderCommand:
    v: np.ndarray            # (2,) the target's ground velocity command, m/s
    moving: bool             # the chase runs (started, not captured)
    captured: bool
    event: str | None        # "start", "capture" or "timeout" on the tick it happens, else None


class EvaderStep:
    """The evader's tick without its clock or its session (``EvaderStepper`` is only the shell):
    when the chase starts, what the target is commanded, when the chase ends.

    The chase starts at the first tick with t >= ``pursuit.start_s`` at which every vehicle is
    ready and every pursuer has claimed for at least one claim timeout (the stepper counts them: a
    pursuer that just joined only listens that long), or ``START_WAIT_S`` after start_s at the latest. Before
    it and after capture the command is zero; then ``evader.velocity`` (straight) or the law's
    reaction to the referee's view. It ends at capture (the referee's) or past ``max_duration_s``.

        >>> from zenswarm.core.scenario_uav import EvaderSpec, PursuitSpec
        >>> e, p = EvaderSpec(), PursuitSpec(start_s=1.0, max_duration_s=2.0)
        >>> step = EvaderStep(e, p, 2, None, Referee(p.capture_radius_m, 2))
        >>> [step.step(t, np.array(e.start), 2, c).event for t, c in [(0.5, 2), (1.0, 1), (1.1, 2), (2.0, 2), (3.2, 2)]]
        [None, None, 'start', None, 'timeout']
        >>> step.step(3.3, np.array(e.start), 2, 2).v.tolist(), step.t0   # after the end: the same straight line
        ([-0.4, -0.5], 1.1)
    """

    def __init__(self, evader_spec, pursuit_spec, n: int, law, referee: "Referee"):
        self.e, self.p, self.n, self.law, self.referee = evader_spec, pursuit_spec, n, law, referee
        self.t0: float | None = None
        self.ready_at_start: int | None = None
        self.ended = False
        self._last_t = {"t": None}

    def step(self, t: float, target_xy, ready: int, claimed: int) -> EvaderCommand:
        p, event = self.p, None
        if self.t0 is None and t >= p.start_s and ((ready == claimed == self.n) or t >= p.start_s + START_WAIT_S):
            self.t0, self.ready_at_start, event = t, ready, "start"
        tau = -math.inf if self.t0 is None else t - self.t0
        captured = self.referee.capture is not None
        if not self.ended:
            self.referee.sample_paths(tau, target_xy)
        if tau < 0 or captured:
            v = np.zeros(2)
        elif self.law is None:
            v = np.asarray(self.e.velocity, dtype=float)
        else:
            v = _react(self.law, self.referee, target_xy, t, self._last_t)
        if not self.ended and (captured or tau > p.max_duration_s):
            self.ended, event = True, "capture" if captured else "timeout"
        return EvaderCommand(v, tau >= 0 and not captured, captured, event)


class Referee:
    """Pure bookkeeping of the chase: active sequence, overlaps, capture."""

    def __init__(self, capture_radius: float, n_pursuers: int = 0, path_every_s: float = 0.2):
        self.radius = capture_radius
        self.active: dict[int, bool] = {}
        self.sequence: list[tuple[float, tuple[int, ...]]] = []  # (tau, active set) whenever it changes
        self.capture: tuple[float, int] | None = None
        self.capture_point: np.ndarray | None = None
        self.positions: dict[int, np.ndarray] = {}
        # the chase's paths, sampled every path_every_s of chase time (for the report's map)
        self.n, self.path_every_s = n_pursuers, path_every_s
        self.paths: dict = {"t": [], "target": [], "pursuers": [[] for _ in range(n_pursuers)]}

    def on_claim(self, pursuer: int, active: bool, tau: float) -> None:
        self.active[pursuer] = active
        self._record(tau)

    def on_gone(self, pursuer: int, tau: float) -> None:
        """A pursuer's liveliness token went (its process died): it holds nothing any more."""
        if self.active.pop(pursuer, False):
            self._record(tau)

    def _record(self, tau: float) -> None:
        now = tuple(sorted(i for i, a in self.active.items() if a))
        if not self.sequence or self.sequence[-1][1] != now:
            self.sequence.append((round(tau, 3), now))

    def on_position(self, pursuer: int, xy, target_xy, tau: float) -> bool:
        """Capture is by the active pursuer (the report's rule, step c): a target that brushes a
        holding pursuer is not caught by it."""
        self.positions[pursuer] = np.asarray(xy)
        if not self.active.get(pursuer, False):
            return False
        if self.capture is None and tau >= 0 and float(np.hypot(*(np.asarray(xy) - target_xy))) <= self.radius:
            self.capture = (tau, pursuer)
            self.capture_point = np.asarray(target_xy, dtype=float).copy()
            return True
        return False

    def sample_paths(self, tau: float, target_xy) -> None:
        """Record where the target and every pursuer are (None where not heard yet), once per
        ``path_every_s`` of chase time; the last sample before capture is always kept."""
        t = self.paths["t"]
        if tau < 0 or (t and tau < t[-1] + self.path_every_s and self.capture is None):
            return
        t.append(round(tau, 3))
        self.paths["target"].append([round(float(v), 3) for v in target_xy])
        for i, track in enumerate(self.paths["pursuers"]):
            xy = self.positions.get(i)
            track.append(None if xy is None else [round(float(v), 3) for v in xy])

    def summary(self, end_tau: float | None = None, min_hold_s: float = 0.15) -> dict:
        """Active sequence: holders that kept the role alone for at least ``min_hold_s`` (a
        claimant that yields within a round is counted in ``transient_holders``, not as a switch)."""
        chase = [(t, s) for t, s in self.sequence if t >= 0]
        before = [s for t, s in self.sequence if t < 0]
        if before and (not chase or chase[0][0] > 0):
            chase.insert(0, (0.0, before[-1]))
        end = end_tau if end_tau is not None else (chase[-1][0] if chase else 0.0)
        spans = [(t0, s, (chase[k + 1][0] if k + 1 < len(chase) else end) - t0) for k, (t0, s) in enumerate(chase)]
        holders = [(t, s[0]) for t, s, d in spans if len(s) == 1 and d >= min_hold_s]
        transient = sum(1 for t, s, d in spans if len(s) == 1 and d < min_hold_s)
        switches = [(t, b) for (_, a), (t, b) in zip(holders, holders[1:]) if a != b]
        holders = [h for k, h in enumerate(holders) if k == 0 or h[1] != holders[k - 1][1]]
        durations = [d for t, s, d in spans if len(s) > 1]
        return {
            "captured": self.capture is not None,
            "capture_time_s": None if self.capture is None else round(self.capture[0], 3),
            "captured_by": None if self.capture is None else self.capture[1],
            "active_sequence": [h for _, h in [(0, holders[0][1])] + switches] if holders else [],
            "switch_times_s": [round(t, 3) for t, _ in switches],
            "max_overlap_s": round(max(durations), 3) if durations else 0.0,
            "overlaps": [[t, list(ids), round(d, 3)] for t, ids, d in spans if len(ids) > 1 and d > 0.1][:20],
            "transient_holders": transient,
            "capture_point_m": None if self.capture_point is None else [round(float(v), 3) for v in self.capture_point],
            "paths": self.paths,
        }


class EvaderStepper(Stepper):
    """The evader/referee in the host loop, clock-driven at ``evader.rate_hz``, no robot's agent.
    Callbacks store what is heard (the sim clock: the latest vehicle ``t_s`` plus the monotonic
    time since); each tick runs ``EvaderStep`` and puts a ``TargetCommand`` (and a ``PursuitEvent``
    on an event); after capture or timeout it ticks ``LINGER_S`` more, then is ``done``."""

    role = health_role = "evader"
    agent_keys = False

    def __init__(self, scenario):
        e, self.p = scenario.evader, scenario.pursuit
        self.n, self.period_s = len(scenario.initial_positions()), 1.0 / e.rate_hz
        self.referee = Referee(self.p.capture_radius_m, self.n)
        self.chase = EvaderStep(e, self.p, self.n, strategy_function(e, self.p), self.referee)
        self.lock = threading.Lock()
        self.clock: tuple[float, float] | None = None   # (latest vehicle time, monotonic time it came)
        self.ready: set[int] = set()
        self.first_claim: dict[int, float] = {}         # pursuer -> sim time of its first claim
        self.target_xy = np.asarray(e.start, dtype=float)
        self.end, self.linger_until = "stopped", None

    def start(self, host) -> list:
        s, sw = host.session, host.swarm
        self.stats = host.stats
        self.cmd_pub = s.declare_publisher(keys.target_command(sw))
        self.event_pub = s.declare_publisher(keys.pursuit_event(sw))
        return [s.declare_subscriber(keys.uav_state(sw), self._on_state),
                s.declare_subscriber(keys.pursuit_claim(sw), self._on_claim),
                s.declare_subscriber(keys.target_state(sw), self._on_target),
                s.liveliness().declare_subscriber(keys.alive(sw, "pursuer"), self._on_alive),
                self.cmd_pub, self.event_pub]

    def _sim_time(self) -> float | None:
        return None if self.clock is None else self.clock[0] + (time.monotonic() - self.clock[1])

    def _tau(self) -> float:
        t, t0 = self._sim_time(), self.chase.t0
        return (t - t0) if t is not None and t0 is not None else -math.inf

    def _on_state(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.VehicleState, self.stats)
        if msg is None:
            return
        with self.lock:
            if self.clock is None or msg.t_s > self.clock[0]:
                self.clock = (msg.t_s, time.monotonic())
            if msg.ready:
                self.ready.add(msg.id)
            if self.chase.t0 is not None:
                self.referee.on_position(msg.id, (msg.x_m, msg.y_m), self.target_xy, self._tau())

    def _on_target(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.TargetState, self.stats)
        if msg is not None:
            with self.lock:
                self.target_xy = np.array([msg.x_m, msg.y_m])

    def _on_claim(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.PursuerClaim, self.stats)
        if msg is not None:
            with self.lock:
                self.first_claim.setdefault(msg.id, msg.t_s)
                t0 = math.inf if self.chase.t0 is None else self.chase.t0
                self.referee.on_claim(msg.id, msg.active, msg.t_s - t0)

    def _on_alive(self, sample) -> None:
        import zenoh

        who = keys.alive_of(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.DELETE and who is not None and who[1].isdigit():
            with self.lock:
                self.referee.on_gone(int(who[1]), self._tau())

    def step(self, tick: Tick, agents) -> Step:
        try:
            self._referee_tick()
        except Exception:
            self.end, self.done = "failed", True      # the host logs why; a referee that cannot go on ends
            raise
        return Step(None)

    def _referee_tick(self) -> None:
        with self.lock:
            t = self._sim_time()
            if t is None:       # no vehicle heard yet: no clock
                return
            # a pursuer counts once it has listened one claim timeout (agents/relay.py): one that
            # just joined claims nothing yet, and a chase started then begins with the wrong holder
            settled = sum(1 for at in self.first_claim.values() if t - at >= self.p.claim_timeout_s)
            cmd = self.chase.step(t, self.target_xy, len(self.ready), settled)
        self.cmd_pub.put(wire.encode(wire.TargetCommand(
            vx_m_s=float(cmd.v[0]), vy_m_s=float(cmd.v[1]), moving=cmd.moving, captured=cmd.captured,
            chase_start_s=self.chase.t0, stamp=time.time())))
        if cmd.event is not None:
            self.event_pub.put(wire.encode(wire.PursuitEvent(
                kind=cmd.event, t_s=t, pursuer=self.referee.capture[1] if cmd.event == "capture" else None,
                stamp=time.time())))
        if cmd.event in ("capture", "timeout"):
            self.end, self.linger_until = cmd.event, time.monotonic() + LINGER_S
        self.done = self.linger_until is not None and time.monotonic() >= self.linger_until

    def summary(self) -> dict:
        r, t0, p = self.referee, self.chase.t0, self.p
        with self.lock:
            return r.summary(r.capture[0] if r.capture else None) | {
                "end": self.end, "vehicles_ready_at_start": self.chase.ready_at_start,
                "chase_start_s": None if t0 is None else round(t0, 3),
                "start_delay_s": None if t0 is None else round(t0 - p.start_s, 3),
                "pursuers": self.n, "single_pursuer": p.single_pursuer,
                "target_final_m": [round(float(x), 3) for x in self.target_xy],
                "dropped_messages": dict(self.stats.by_reason),
                "cpu_s": round(time.process_time(), 2)}  # own CPU (the launcher cannot read it after exit)
