"""``zenswarm hsi``: manipulability (eq. 4), haptic force (eqs. 5-10), achievability (eqs. 11-21).

    zenswarm hsi manipulability --positions '[[0,0],[1,0],[0.5,0.8]]' --edges '[[0,1],[1,2],[0,2]]' \\
        --leaders 2 --velocity 1,0 --json
    zenswarm hsi force --M 1.5 --followers 4 --map exp --alpha -2 --device 0.02,0.01 --json
    zenswarm hsi achievable --structure single-leader --graph star --n 4 --leaders 0 \\
        --target '[0,1,2,3]' --json
    zenswarm hsi simulate --json          # the leader-follower loop in-process (scripted device)
    zenswarm launch scenarios/leader_follower.toml   # the same over Zenoh: simworld, agents, feedback, device
"""

from __future__ import annotations

import json
import math

import click
import numpy as np

from zenswarm.cli.common import emit, json_option
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import with_session_params


def _json_arg(text: str, name: str):
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ZenswarmError(f"{name} is not valid JSON ({exc.msg} at column {exc.colno})") from None
    _finite(value, name)
    return value


def _finite(value, name: str) -> None:
    if isinstance(value, list):
        for v in value:
            _finite(v, name)
    elif isinstance(value, dict):
        for v in value.values():
            _finite(v, name)
    elif isinstance(value, bool) or value is None:
        return
    elif isinstance(value, int | float):
        if not math.isfinite(value):
            raise ZenswarmError(f"{name} must hold finite numbers, got {value}")


def _numbers(text: str, name: str, count: int | None = None) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ZenswarmError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ZenswarmError(f"{name} must be finite numbers, got {text!r}")
    if count is not None and len(values) != count:
        raise ZenswarmError(f"{name} must have {count} components, got {len(values)}")
    return values


def _ids(text: str, name: str = "--leaders") -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise ZenswarmError(f"{name} must be comma-separated agent ids, got {text!r}") from None


def _clean(a: np.ndarray) -> np.ndarray:
    """Round-off (|v| < 1e-12) printed as 0."""
    return np.where(np.abs(a) < 1e-12, 0.0, a)


@click.group("hsi")
@with_session_params   # `zenswarm hsi --credentials DIR/operator device ...`, as after the subcommand
def hsi() -> None:
    """Human-swarm interaction: manipulability, haptic force, achievability."""


@hsi.command("manipulability", short_help="M~ (eq 4), J and the best and worst push directions.")
@click.option("--positions", required=True, help="JSON list of N points, 2-D or 3-D: '[[0,0],[1,0]]'.")
@click.option("--edges", required=True, help="JSON list of [i, j] pairs (agents keeping their distance).")
@click.option("--leaders", required=True, help="Leader ids, comma-separated (e.g. 4).")
@click.option("--velocity", required=True, help="Leader velocity VX,VY[,VZ] (stacked for several leaders).")
@click.option("--law-gain", type=float, default=None,
              help="Also run the distance-keeping followers (gain k) for 0.5 s and report M_exact (eq. 1).")
@json_option
def manipulability(positions, edges, leaders, velocity, law_gain, as_json):
    """M~ (eq. 4), J = -R_f^+ R_l (eq. 3) and the best and worst push directions."""
    from zenswarm.hsi import manipulability as m
    from zenswarm.hsi.rigidity import as_edges, as_leaders, as_positions, is_connected

    x = as_positions(_json_arg(positions, "--positions"))
    n, d = x.shape
    e = as_edges(_json_arg(edges, "--edges"), n)
    ls = as_leaders(_ids(leaders), n)
    if not is_connected(n, e):
        raise ZenswarmError("the graph in --edges is disconnected: every follower needs a path to a leader")
    v = np.array(_numbers(velocity, "--velocity", len(ls) * d))
    j = m.jacobian(x, e, ls)
    dirs = m.push_directions(j)
    result = {"M": m.approximate_from_jacobian(j, v), "J": _clean(j), "best_direction": _clean(dirs.best),
              "worst_direction": _clean(dirs.worst), "M_max": dirs.m_max, "M_min": dirs.m_min,
              "followers": n - len(ls)}
    if law_gain is not None:
        from zenswarm.hsi.followers import settled_ratio

        if not (math.isfinite(law_gain) and law_gain > 0):
            raise ZenswarmError(f"--law-gain must be > 0, got {law_gain}")
        exact, x_t = settled_ratio(x, e, ls, v, law_gain)
        result["M_exact"] = exact
        result["M_at_settled"] = m.approximate(x_t, e, ls, v)
    emit(result, as_json)


@hsi.command("force", short_help="F(M~) (eq 5 or 6) rendered on the device (eqs 7-10).")
@click.option("--M", "m", type=float, required=True, help="Approximate manipulability M~ (0..N_f).")
@click.option("--followers", type=int, required=True, help="Number of followers N_f.")
@click.option("--map", "kind", type=click.Choice(["linear", "exp"]), required=True, help="eq. 5 or eq. 6.")
@click.option("--alpha", type=float, default=1.0, show_default=True, help="Rate of the exp map (eq. 6).")
@click.option("--H", "h", type=float, default=1.0, show_default=True, help="Maximum force H.")
@click.option("--device", required=True, help="Device deflection X,Z (eqs. 7-8).")
@json_option
def force(m, followers, kind, alpha, h, device, as_json):
    """F(M~) (eq. 5 or 6) rendered on the device as (F_x, 0, F_z) (eqs. 7-10, atan2)."""
    from zenswarm.hsi import haptics

    x, z = _numbers(device, "--device", 2)
    magnitude = haptics.force_magnitude(m, followers, kind, alpha, h)
    emit({"magnitude": magnitude, "F": list(haptics.render(magnitude, x, z, h))}, as_json)


@hsi.command("achievable", short_help="Can a structure reach and hold a target set (eqs 11-21)?")
@click.option("--structure", required=True, help="single-leader | multi-leader | broadcast | a TOML file.")
@click.option("--graph", "graph_spec", required=True, help="path | star (centre 0) | cycle | JSON edge list.")
@click.option("--n", type=int, default=None, help="Number of agents (needed for path/star/cycle).")
@click.option("--leaders", default="", help="Leader ids, comma-separated.")
@click.option("--target", required=True,
              help="JSON: N values or N points (a configuration), or {\"point\": ..., \"translate\": true, "
                   "\"directions\": [...]} for a set.")
@click.option("--time", "t_final", type=float, default=5.0, show_default=True, help="Steering time T.")
@click.option("--initial", default=None, help="JSON initial configuration (default: all agents at 0).")
@json_option
def achievable(structure, graph_spec, n, leaders, target, t_final, initial, as_json):
    """Is the target set reachable and holdable (eq. 20)? Steers there and reports d(x(T), S) (eq. 21)."""
    from zenswarm.hsi import achievability as ach
    from zenswarm.hsi.structures import graph_from_spec, structure_from_spec

    graph = graph_from_spec(graph_spec, n)
    s = structure_from_spec(structure, graph, _ids(leaders))
    target_set, d = _target(_json_arg(target, "--target"), graph.n)
    a, b = np.kron(s.a, np.eye(d)), np.kron(s.b, np.eye(d))
    x0 = np.zeros(graph.n * d) if initial is None else _config(_json_arg(initial, "--initial"), graph.n, d)
    pl = ach.plan(a, b, target_set, d)
    sim = ach.simulate(a, b, target_set, pl, x0, t_final)
    result = {"achievable": pl.achievable, "controllable_dim": pl.controllable_dim,
              "final_distance": sim.final_distance, "hold_distance": sim.hold_distance,
              "x_final": sim.x_final.reshape(graph.n, d) if d > 1 else sim.x_final}
    if pl.reason:
        result["reason"] = pl.reason
    emit(result, as_json)


def _config(raw, n: int, d: int | None = None) -> np.ndarray:
    arr = np.asarray(raw, dtype=float) if isinstance(raw, list) else None
    if arr is None or arr.shape[0] != n or arr.ndim not in (1, 2) or (d is not None and (arr.ndim == 1) != (d == 1)):
        raise ZenswarmError(f"a configuration must be {n} numbers or {n} points, got {raw!r}")
    if d is not None and arr.ndim == 2 and arr.shape[1] != d:
        raise ZenswarmError(f"a configuration must have points of dimension {d}, got {arr.shape[1]}")
    return arr.reshape(-1)


def _target(raw, n: int):
    from zenswarm.hsi.achievability import affine

    spec = raw if isinstance(raw, dict) else {"point": raw}
    unknown = set(spec) - {"point", "translate", "directions"}
    if unknown:
        raise ZenswarmError(f"--target has unknown key(s) {sorted(unknown)}: use point, translate, directions")
    if "point" not in spec:
        raise ZenswarmError("--target needs a 'point'")
    point = _config(spec["point"], n)
    d = point.size // n
    dirs = [np.asarray(v, dtype=float).reshape(-1) for v in spec.get("directions", [])]
    if any(v.size != n * d for v in dirs):
        raise ZenswarmError(f"--target directions must each have {n * d} components")
    if spec.get("translate", False):
        dirs += [np.kron(np.ones(n), np.eye(d)[k]) for k in range(d)]
    return affine(point, np.stack(dirs, axis=1) if dirs else None), d


@hsi.command("simulate", short_help="The leader-follower loop in one process; prints the run summary.")
@click.argument("scenario", required=False, type=click.Path(dir_okay=False, path_type=__import__("pathlib").Path))
@click.option("--device", type=click.Choice(["scripted", "keyboard", "joystick"]), default=None,
              help="Override the scenario's device (joystick: live loop only).")
@click.option("--script", "script", default=None, help="Timed device path file (scripted device).")
@click.option("--duration", type=float, default=None, help="Seconds to run (default: the scenario's).")
@click.option("--plot", "plot_path", default=None, type=click.Path(dir_okay=False), help="Write a PNG figure.")
@click.option("--rrd", "rrd_path", default=None, type=click.Path(dir_okay=False),
              help="Write a Rerun recording (graph, M~, best push, force) to this .rrd file.")
@json_option
def simulate(scenario, device, script, duration, plot_path, rrd_path, as_json):
    """The leader-follower loop in one process (leader, followers, haptic force); prints the summary."""
    from pathlib import Path

    from zenswarm.hsi import loop
    from zenswarm.hsi.devices import load_path
    from zenswarm.hsi.settings import LeaderFollower, load_leader_follower

    settings = load_leader_follower(scenario) if scenario else LeaderFollower()
    kind = device or settings.device
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ZenswarmError(f"--duration must be > 0, got {duration}")
    if kind == "joystick":
        raise ZenswarmError("the game controller drives the live loop: zenswarm launch SCENARIO --realtime, then "
                            "zenswarm hsi device SCENARIO --device joystick")
    if kind == "keyboard":
        from zenswarm.hsi.terminal import drive

        trace = drive(settings, duration or settings.duration_s)
    else:
        base = Path(scenario).parent if scenario else Path("scenarios")
        path = Path(script) if script else base / settings.script
        trace = loop.run(settings, load_path(path), duration)
    if plot_path:
        loop.plot(trace, settings, plot_path)
    if rrd_path:
        from zenswarm.hsi.view import save_recording

        save_recording(trace, settings, rrd_path)
    emit(loop.summarise(trace, settings), as_json)


# --- the live loop over Zenoh -----------------------------------------------------------------------

def _live_settings(scenario):
    from zenswarm.core.scenario import load_scenario
    from zenswarm.hsi.settings import load_leader_follower

    return load_scenario(scenario), load_leader_follower(scenario)


def _session_options(command):
    from zenswarm.core.session import session_options

    return session_options(command)


_scenario_arg = click.argument("scenario", type=click.Path(exists=True, dir_okay=False,
                                                           path_type=__import__("pathlib").Path))


@hsi.command("feedback", short_help="Live haptic feedback process: M~, force, best push from poses.")
@_scenario_arg
@click.option("--rrd", type=click.Path(dir_okay=False), default=None, help="Record the live view to this .rrd.")
@_session_options
def feedback_cmd(scenario, rrd, session):
    """The operator's haptic feedback: M~, force and best push from live poses, until SIGTERM."""
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.operator.haptic import FeedbackProcess

    _, lf = _live_settings(scenario)
    emit(FeedbackProcess(lf, session.as_identity("operator"), wait_for_signal(), rrd).run(), True)


@hsi.command("device", short_help="Live operator device (scripted, keyboard, joystick).")
@_scenario_arg
@click.option("--device", "kind", type=click.Choice(["scripted", "keyboard", "joystick"]), default=None,
              help="Override the scenario's device (keyboard: drive from this terminal; joystick: a game "
                   "controller; for both run the world --realtime).")
@click.option("--script", default=None, help="Timed device path file (default: the scenario's).")
@click.option("--joystick", "js_path", default=None, help="Game controller device (default: the first /dev/input/js*).")
@click.option("--duration", type=float, default=None, help="Sim seconds to drive (default: the scenario's).")
@_session_options
def device_cmd(scenario, kind, script, js_path, duration, session):
    """The operator's device: leader input per sim tick, force back; prints latency on exit."""
    import sys
    from pathlib import Path

    from zenswarm.core.signals import wait_for_signal
    from zenswarm.hsi.devices import KeyboardDevice, load_path
    from zenswarm.operator.haptic import DeviceProcess

    scn, lf = _live_settings(scenario)
    session = session.as_identity("operator")
    duration = duration or scn.launch.duration_s or lf.duration_s
    stop = wait_for_signal()
    if (kind or lf.device) == "scripted":
        dev = load_path(Path(script) if script else Path(scenario).parent / lf.script)
        emit(DeviceProcess(lf, dev, session, stop, duration).run(), True)
        return
    from contextlib import nullcontext

    from zenswarm.hsi.devices import JoystickDevice, find_joystick
    from zenswarm.hsi.terminal import KeyReader, status_line

    n_f = len(lf.positions) - len(lf.leaders)
    if (kind or lf.device) == "joystick":
        path = js_path or find_joystick()
        if path is None:
            raise ZenswarmError("no game controller found (/dev/input/js*); use --device keyboard")
        dev, reader = JoystickDevice(path), nullcontext()
    else:
        dev = KeyboardDevice()
        reader = KeyReader(dev, stop)

    def show(t, deflection, force):
        mag = math.hypot(*deflection)
        resist = math.hypot(force.fx_dev, force.fz_dev) / mag if force is not None and mag else 0.0
        m = force.m_tilde if force is not None and force.moving else None
        best = (force.best_x, force.best_y) if force is not None else (1.0, 0.0)
        sys.stderr.write("\r" + status_line(t, m, n_f, resist, best))
        sys.stderr.flush()

    sys.stderr.write("arrows/WASD push, space centres, q quits\n" if isinstance(dev, KeyboardDevice)
                     else f"left stick of {dev.path} pushes; Ctrl-C quits\n")
    with reader:
        result = DeviceProcess(lf, dev, session, stop, duration, on_tick=show).run()
    sys.stderr.write("\n")
    emit(result, True)


def hsi_result_line(hsi_summary: dict) -> str:
    """The leader-follower part of ``zenswarm launch``'s result."""
    op, dev = hsi_summary.get("feedback") or {}, hsi_summary.get("device") or {}
    marks = ", ".join("-" if t is None else f"{t:.2f} s" for t in op.get("time_to_mark", []))
    m = f"[{op['M_min']:.3g}, {op['M_max']:.3g}]" if op.get("M_min") is not None else "-"
    lat = (f"p50 {dev['latency_ms_p50']:.1f} ms, p99 {dev['latency_ms_p99']:.1f} ms"
           if dev.get("latency_ms_p50") is not None else "-")
    return (f"hsi: marks at {marks}; M~ in {m} of {op.get('followers', '?')}; mean force {op.get('mean_force', 0):.4f}; "
            f"max edge error {op.get('max_edge_error_m', 0) * 100:.1f} cm; {dev.get('forces', 0)} forces for "
            f"{dev.get('inputs', 0)} inputs, input -> force latency {lat}")


@click.command("haptic")
@click.option("--listen", "listen_s", type=float, default=1.5, show_default=True, help="Seconds to listen.")
@json_option
@click.pass_context
def haptic_status(ctx, listen_s, as_json):
    """The haptic feedback as the operator feels it: M~, force, best push and their rate."""
    import threading
    import time

    from zenswarm.cli.operator import operator_client
    from zenswarm.core import keys, wire

    client = operator_client(ctx)
    got: list = []
    lock = threading.Lock()

    def on_force(sample):
        msg = wire.decode(sample.payload, wire.HapticForce)
        if msg is not None:
            with lock:
                got.append((time.monotonic(), msg))

    sub = client.session.declare_subscriber(keys.haptic_force(client.opts.swarm), on_force)
    time.sleep(listen_s)
    sub.undeclare()
    with lock:
        rows = list(got)
    if not rows:
        raise ZenswarmError(f"no haptic force heard on swarm '{client.opts.swarm}' in {listen_s:g} s "
                            "(is a leader-follower scenario running?)")
    last = rows[-1][1]
    moving = [m.m_tilde for _, m in rows if m.moving]
    span = rows[-1][0] - rows[0][0]
    result = {"forces": len(rows), "rate_hz": (len(rows) - 1) / span if span > 0 else None, "tick": last.tick,
              "M": last.m_tilde if last.moving else None, "M_max": last.m_max,
              "M_range": [min(moving), max(moving)] if moving else None, "magnitude": last.magnitude,
              "F": [last.fx_dev, last.fy_dev, last.fz_dev], "best_direction": [last.best_x, last.best_y]}
    m = "-" if result["M"] is None else f"{result['M']:.2f}"
    rate = "-" if result["rate_hz"] is None else f"{result['rate_hz']:.1f}"
    emit(result, as_json, human=f"tick {last.tick}: M~ {m} (best {last.m_max:.2f} along "
                                f"({last.best_x:+.2f}, {last.best_y:+.2f})), F(M~) {last.magnitude:.2f}, "
                                f"force ({last.fx_dev:+.4f}, 0, {last.fz_dev:+.4f}); {len(rows)} forces, {rate} Hz")
