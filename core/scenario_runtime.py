"""The runtime tables of the scenario schema: [sim], [network], [launch], [runtime].

Imported by core/scenario.py (one field per table on ``Scenario``). Defaults run the main job,
``zenswarm launch scenarios/coverage.toml``, on one machine with the embedded router hub.

    >>> s = SimSpec(); s.mode, s.robot_radius_m, s.max_wheel_speed_m_s
    ('lockstep', 0.035, 0.4)
    >>> RuntimeSpec().agents_per_process, check_runtime(RuntimeSpec(agents_per_process="auto"))
    (1, None)
    >>> check_runtime(RuntimeSpec(agents_per_process=0))
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: runtime.agents_per_process must be >= 1 or "auto", got 0
    >>> check_runtime_tables(SimSpec(dt_s=-1.0), NetworkSpec(), LaunchSpec())
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: sim.dt_s must be > 0, got -1.0
"""

from __future__ import annotations

import math
from typing import Literal

import msgspec

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.keys import check_swarm

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)


class SimSpec(msgspec.Struct, **_STRUCT):
    """[sim] the pymunk world: Khepera II-like robots (70 mm, 53 mm wheel base) and the clock."""
    mode: Literal["lockstep", "realtime"] = "lockstep"
    dt_s: float | None = None              # tick length; default control.dt
    robot_radius_m: float = 0.035
    wheel_base_m: float = 0.053
    max_wheel_speed_m_s: float = 0.4
    lookahead_m: float = 0.02              # near-identity diffeomorphism offset (single integrator -> unicycle)
    substeps: int = 4                      # physics steps per tick
    watchdog_s: float = 0.5                # a command older than this (wall time) stops the robot
    mocap_noise_m: float = 0.0             # std of Gaussian noise on published positions
    tick_timeout_s: float = 2.0            # lockstep: advance without a silent agent after this
    start_timeout_s: float = 60.0          # wait this long for every agent before the first tick
    seed: int = 0


class NetworkSpec(msgspec.Struct, **_STRUCT):
    """[network] swarm name, hub endpoint, who hears which exchange messages, staleness."""
    swarm: str = "default"
    endpoint: str = "tls/127.0.0.1:7447"     # tls (mutual TLS + access control); tcp needs --insecure
    # ignored (the launcher says so in one line): every agent runs the batched exchange of
    # agents/host.py, whose regions localise by themselves; the old values stay valid so that
    # existing scenario files still run (a misspelt value is still an error)
    exchange: Literal["all", "addressed", "regions"] | None = None
    broadcast_every: int = 5               # ignored too (was: the addressed exchange's discovery period)
    region_size_m: float = 0.25
    max_age_s: float = 1.0                 # messages later than this are dropped as stale (core/clock_offset.py: skew cancels)
    round_timeout_s: float = 1.0           # lockstep: wait at most this per exchange round


class LaunchSpec(msgspec.Struct, **_STRUCT):
    """[launch] what the launcher starts and how it supervises."""
    duration_s: float | None = None        # sim seconds; default control.duration
    coordinator: bool = False              # run TVD-C in one coordinator process (law = "tvd-c")
    viewer: Literal["auto", "always", "never"] = "auto"   # auto: only if $DISPLAY/$WAYLAND_DISPLAY is set
    restart_agents: bool = False
    restart_hub: bool = True
    sample_every_s: float = 0.25           # sim-time spacing of the centroid_error / cost series


class RuntimeSpec(msgspec.Struct, **_STRUCT):
    """[runtime] how agents map to processes (agents/host.py, docs/runtime.md "Hosting")."""
    # 1: one process per robot (zenswarm agent); K > 1: hosts of K agents over one Zenoh session
    # each (zenswarm host, the batched exchange); "auto": ceil(N / cpu_count) agents per host
    agents_per_process: int | Literal["auto"] = 1
    # hosts: side of the batch keys' regions; "auto": about one host's share of the domain,
    # sqrt(area K / N) (agents/host.py: batch_region_side); inf: one region, no localisation
    batch_region_m: float | Literal["auto"] = "auto"


def check_runtime(runtime: RuntimeSpec) -> None:
    k = runtime.agents_per_process
    if k != "auto" and k < 1:
        raise ZenswarmError(f'runtime.agents_per_process must be >= 1 or "auto", got {k}')
    if runtime.batch_region_m != "auto" and not runtime.batch_region_m > 0:
        raise ZenswarmError(f"runtime.batch_region_m must be > 0, got {runtime.batch_region_m}")


def check_runtime_tables(sim: SimSpec, network: NetworkSpec, launch: LaunchSpec) -> None:
    for table, spec, names in (
        ("sim", sim, ("robot_radius_m", "wheel_base_m", "max_wheel_speed_m_s", "lookahead_m", "watchdog_s",
                      "tick_timeout_s", "start_timeout_s")),
        ("network", network, ("region_size_m", "max_age_s", "round_timeout_s")),
        ("launch", launch, ("sample_every_s",)),
    ):
        for name in names:
            _positive(f"{table}.{name}", getattr(spec, name))
    if sim.dt_s is not None:
        _positive("sim.dt_s", sim.dt_s)
    if launch.duration_s is not None:
        _positive("launch.duration_s", launch.duration_s)
    if network.broadcast_every < 1:
        raise ZenswarmError(f"network.broadcast_every must be >= 1, got {network.broadcast_every}")
    if sim.substeps < 1:
        raise ZenswarmError(f"sim.substeps must be >= 1, got {sim.substeps}")
    if not (math.isfinite(sim.mocap_noise_m) and sim.mocap_noise_m >= 0):
        raise ZenswarmError(f"sim.mocap_noise_m must be >= 0, got {sim.mocap_noise_m}")
    check_swarm(network.swarm)
    if not network.endpoint.startswith(("tls/", "tcp/", "udp/", "unixsock-stream/")):
        raise ZenswarmError(f"network.endpoint must look like tls/HOST:PORT, got {network.endpoint!r}")


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ZenswarmError(f"{name} must be > 0, got {value}")
