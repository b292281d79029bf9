"""The operator's side of the leader-follower loop: the device and the haptic feedback.

Two thin processes around pure code (``hsi.devices``, ``hsi.roles.operator_feedback``):

* ``DeviceProcess`` (the haptic device's driver): on every sim ``Clock`` tick it samples the device
  (a scripted path in sim time, or the keyboard), publishes a ``LeaderInput`` and renders the latest
  ``HapticForce`` that comes back (a motorless device applies it as resistance). It measures the
  latency from each input's send stamp to the arrival of the force computed from it.
* ``FeedbackProcess`` (the operator console's computation): keeps the latest mocap ``Frame``; on each
  ``LeaderInput`` it computes M~, F(M~), the rendered force and the best push direction from those
  live poses and publishes a ``HapticForce``. It records the run for the summary (time to each mark,
  M~ range, mean force felt) and, with ``rrd``, a Rerun recording of the live view.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.hsi.haptics import device_velocity
from zenswarm.hsi.loop import Trace, summarise
from zenswarm.hsi.roles import operator_feedback

log = logging.getLogger(__name__)


def _percentile(values, q) -> float | None:
    return float(np.percentile(values, q)) if values else None


class DeviceProcess:
    def __init__(self, settings, device, opts: SessionOptions, stop: threading.Event, duration_s: float,
                 on_tick=None):
        self.lf, self.device, self.opts, self.stop, self.duration_s = settings, device, opts, stop, duration_s
        self.on_tick = on_tick                    # (t_s, deflection, last HapticForce or None): a status display
        self.last_force: wire.HapticForce | None = None
        self.stats = wire.WireStats()
        self.cond = threading.Condition()
        self.clock: wire.Clock | None = None
        self.force = (0.0, 0.0, 0.0)
        self.sent: dict[int, float] = {}          # seq -> send stamp
        self.latency_ms: list[float] = []
        self.forces = 0
        self.first_force_wall: float | None = None
        self.last_force_wall: float | None = None

    def _on_clock(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.Clock, self.stats)
        if msg is not None:
            with self.cond:
                self.clock = msg
                self.cond.notify_all()

    def _on_force(self, sample) -> None:
        now = time.time()
        msg = wire.decode(sample.payload, wire.HapticForce, self.stats)
        if msg is None:
            return
        with self.cond:
            if msg.seq in self.sent:
                self.latency_ms.append(1000.0 * (now - self.sent[msg.seq]))
            self.force = (msg.fx_dev, msg.fy_dev, msg.fz_dev)
            self.last_force = msg
            self.forces += 1
            self.cond.notify_all()
            self.first_force_wall = self.first_force_wall or now
            self.last_force_wall = now

    def run(self) -> dict:
        swarm, leader = self.opts.swarm, self.lf.leaders[0]
        session = open_session(self.opts, role="client")
        seq, last_tick, t_s = 0, -1, 0.0
        try:
            token = session.liveliness().declare_token(keys.alive(swarm, "device", "0"))
            subs = [session.declare_subscriber(keys.sim_clock(swarm), self._on_clock),
                    session.declare_subscriber(keys.haptic_force(swarm), self._on_force),
                    HealthBeat(session, self.opts, "operator").start()]          # its row of the fleet's health
            pub = session.declare_publisher(keys.leader_input(swarm))
            print("hsi device: ready", flush=True)
            while not self.stop.is_set() and t_s < self.duration_s - 1e-9:
                with self.cond:
                    self.cond.wait_for(lambda: self.clock is not None and self.clock.tick > last_tick, 0.5)
                    clock, force = self.clock, self.force
                if clock is None or clock.tick <= last_tick:
                    continue
                last_tick, t_s = clock.tick, clock.t_s
                cmd = self.device.command(t_s, (force[0], force[2]))
                defl = self.device.sample(t_s)
                v = device_velocity(*cmd, gain=self.lf.device_gain, vmax=self.lf.vmax_m_s)
                stamp = time.time()
                with self.cond:
                    self.sent[seq] = stamp
                pub.put(wire.encode(wire.LeaderInput(stamp=stamp, tick=clock.tick, t_s=t_s, seq=seq, id=leader,
                                                     vx_m_s=float(v[0]), vy_m_s=float(v[1]),
                                                     dev_x_m=float(defl[0]), dev_z_m=float(defl[1]))))
                seq += 1
                if self.on_tick is not None:
                    self.on_tick(t_s, defl, self.last_force)
            with self.cond:                       # let the last forces arrive (at most 3 s)
                self.cond.wait_for(lambda: self.forces >= seq, 3.0)
            for sub in subs:
                sub.undeclare()
            token.undeclare()
        finally:
            session.close()
        with self.cond:
            wall = (self.last_force_wall or 0) - (self.first_force_wall or 0)
            return {"inputs": seq, "forces": self.forces, "t_s": t_s,
                    "latency_ms_p50": _percentile(self.latency_ms, 50),
                    "latency_ms_p99": _percentile(self.latency_ms, 99),
                    "latency_ms_max": max(self.latency_ms) if self.latency_ms else None,
                    "force_rate_hz_wall": (self.forces - 1) / wall if wall > 0 else None,
                    "dropped": dict(self.stats.by_reason)}


class FeedbackProcess:
    def __init__(self, settings, opts: SessionOptions, stop: threading.Event, rrd=None):
        self.lf, self.opts, self.stop, self.rrd = settings, opts, stop, rrd
        self.stats = wire.WireStats()
        self.cond = threading.Condition()
        self.frame: wire.Frame | None = None
        self.frames: dict[int, wire.Frame] = {}      # recent frames by tick, to pair input k with frame k
        self.inputs: list[wire.LeaderInput] = []
        self.trace = Trace()
        self.compute_us: list[float] = []

    def _on_frame(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.Frame, self.stats)
        if msg is not None:
            with self.cond:
                self.frame = msg
                self.frames[msg.tick] = msg
                self.frames.pop(msg.tick - 100, None)

    def _on_input(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.LeaderInput, self.stats)
        if msg is not None:
            with self.cond:
                self.inputs.append(msg)
                self.cond.notify_all()

    def run(self) -> dict:
        swarm = self.opts.swarm
        rec = None
        if self.rrd:
            import rerun as rr

            rec = rr.RecordingStream("zenswarm_hsi_live")
            rec.save(str(self.rrd))
        session = open_session(self.opts, role="client")
        try:
            token = session.liveliness().declare_token(keys.alive(swarm, "operator", "hsi"))
            subs = [session.declare_subscriber(keys.sim_frame(swarm), self._on_frame),
                    session.declare_subscriber(keys.leader_input(swarm), self._on_input),
                    HealthBeat(session, self.opts, "operator").start()]
            pub = session.declare_publisher(keys.haptic_force(swarm))
            print("hsi feedback: ready", flush=True)
            draining = False
            while True:
                with self.cond:
                    if not draining:
                        self.cond.wait_for(lambda: bool(self.inputs), 0.5)
                    batch, self.inputs = self.inputs, []
                    frame, frames = self.frame, dict(self.frames)
                if draining and not batch:
                    break
                draining = self.stop.is_set()            # on stop: answer what is queued, then leave
                if not batch or frame is None:
                    continue
                for k, msg in enumerate(batch):          # one force per input: the control rate
                    self._answer(pub, msg, frames.get(msg.tick, frame), rec if k == len(batch) - 1 else None)
            for sub in subs:
                sub.undeclare()
            token.undeclare()
        finally:
            session.close()
            if rec is not None:
                rec.flush()
        return self.summary()

    def _answer(self, pub, msg: wire.LeaderInput, frame: wire.Frame, rec) -> None:
        t0 = time.perf_counter()
        poses = {i: (x, y) for i, x, y in zip(frame.ids, frame.x_m, frame.y_m)}
        fb = operator_feedback(poses, (msg.vx_m_s, msg.vy_m_s), (msg.dev_x_m, msg.dev_z_m), self.lf)
        if fb is None:
            return
        self.compute_us.append(1e6 * (time.perf_counter() - t0))
        pub.put(wire.encode(wire.HapticForce(
            stamp=time.time(), tick=frame.tick, seq=msg.seq, input_stamp=msg.stamp, moving=fb.m is not None,
            m_tilde=float(fb.m or 0.0), m_max=float(fb.m_max), magnitude=float(fb.magnitude),
            fx_dev=float(fb.force[0]), fy_dev=float(fb.force[1]), fz_dev=float(fb.force[2]),
            best_x=float(fb.best[0]), best_y=float(fb.best[1]))))
        x = np.array([poses[i] for i in range(len(self.lf.positions))])
        self._record(frame.t_s, x, fb)
        if rec is not None:
            from zenswarm.hsi.view import log_tick

            log_tick(rec, frame.t_s, x, self.lf, fb)

    def _record(self, t, x, fb) -> None:
        from zenswarm.hsi.followers import desired_lengths
        from zenswarm.hsi.loop import max_edge_error

        edges = [tuple(e) for e in self.lf.edges]
        tr = self.trace
        tr.t.append(t)
        tr.positions.append(x)
        tr.m.append(fb.m)
        tr.force.append(fb.force)
        tr.best.append(fb.best)
        tr.edge_error.append(max_edge_error(x, edges, desired_lengths(self.lf.positions, edges)))

    def summary(self) -> dict:
        if not self.trace.t:
            return {"ticks": 0, "dropped": dict(self.stats.by_reason)}
        out = summarise(self.trace, self.lf)
        out["feedback_compute_us_p50"] = _percentile(self.compute_us, 50)
        out["dropped"] = dict(self.stats.by_reason)
        return out
