"""With no swarm running, the operator commands say so and how to start one (operator/client.py
``require_swarm``), instead of a raw Zenoh error: real CLI processes, real (free or hub) ports."""

import pytest
from runtime_helpers import hub, options, zenswarm

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, free_port
from zenswarm.operator.client import require_swarm

HINT = "start one with 'zenswarm launch scenarios/coverage.toml'"


@pytest.mark.parametrize("command", [["status"], ["density", "list", "--json"], ["density", "remove", "hot"],
                                     ["haptic"]])
def test_operator_commands_against_a_free_port_say_no_swarm_is_running(command):
    endpoint = f"tls/127.0.0.1:{free_port()}"                     # nothing listens there (the secure default)
    proc = zenswarm("operator", "--endpoint", endpoint, *command)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and out == ""
    assert err == f"error: no swarm 'default' is running at {endpoint}: {HINT}\n"


def test_a_router_without_that_swarm_is_told_apart():
    opts = options(swarm="here")
    with hub(opts):
        require_swarm(opts)                                         # the hub's port answers
        proc = zenswarm("operator", "--endpoint", opts.endpoint, "--insecure", "--swarm", "elsewhere", "status")
        out, err = proc.communicate(timeout=60)
        ok = zenswarm("operator", "--endpoint", opts.endpoint, "--insecure", "--swarm", "here", "status",
                      "--listen", "0.1")
        ok_out, ok_err = ok.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert err.startswith(f"error: no swarm 'elsewhere' is running at {opts.endpoint} (a Zenoh router answers "
                          "there, but no process of swarm 'elsewhere' is alive") and err.endswith(f"{HINT}\n")
    assert ok.returncode == 0 and "alive: hub 1" in ok_out, ok_err    # the hub's own swarm is running


def test_endpoints_that_cannot_be_probed_get_the_benefit_of_the_doubt():
    require_swarm(SessionOptions(connect=("udp/127.0.0.1:1",), insecure=True))
    require_swarm(SessionOptions(connect=("tcp/[::1]:1",), insecure=True))
    closed = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(ZenswarmError, match=r"^no swarm 'default' is running at tls/127.0.0.1:\d+, "):
        require_swarm(SessionOptions(connect=(closed.replace("tcp/", "tls/"), closed), insecure=True))
