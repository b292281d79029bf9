"""Fuzz targets shared by tests/test_fuzz.py (short, derandomised: CI) and benchmarks/fuzz.py (a
bounded campaign that reports inputs tried and failures per target).

A target is a hypothesis strategy and a ``check(case)`` that raises on a real failure: an
exception escaping the code under test, or a broken invariant (stated in each check). The code
under test is the real one: ``core/wire.py decode``, the density holder, the scenario loaders the
CLI calls, the simulated autopilot's and the bridge link's state machines, the operator console.

The targets live by what they feed: ``messages`` (wire, density, simworld drive, agent
neighbours), ``mavlink`` (autopilot, bridge link), ``scenarios`` (scenario files), ``console``;
``base`` holds the ``Target`` record, the value strategies and ``campaign``.
"""

from .base import ROOT, Outcome, Target, campaign
from .console import check_console, console_lines, live_console
from .mavlink import AUTOPILOT, BRIDGE
from .messages import DENSITY_EDITS, DENSITY_STATES, DRIVE, NEIGHBOURS, WIRE, check_density_state
from .scenarios import SCENARIO_FILES, SCENARIOS

TARGETS = (WIRE, DENSITY_EDITS, DENSITY_STATES, DRIVE, NEIGHBOURS, AUTOPILOT, BRIDGE, SCENARIOS)

__all__ = ["ROOT", "Outcome", "Target", "campaign", "check_console", "console_lines", "live_console", "AUTOPILOT",
           "BRIDGE", "DENSITY_EDITS", "DENSITY_STATES", "DRIVE", "NEIGHBOURS", "WIRE", "check_density_state",
           "SCENARIO_FILES", "SCENARIOS", "TARGETS"]
