"""Every test gets its own state directory: credentials created by a launch (in the default folder,
``$XDG_STATE_HOME/zenswarm/<swarm>/credentials``) never land in the user's home or leak between tests.

With pytest-xdist (``-n 2 --dist loadgroup``, the default in pyproject.toml), the tests that start real
processes or network namespaces run one at a time on one worker, while the pure tests share the other:
the process tests are written to hold beside two CPU-bound processes (docs/reliability.md), not beside
a second swarm of their own on 2 cores (which also lets them share one session fixture's run)."""

import pytest


def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("processes") or item.get_closest_marker("netns"):
            item.add_marker(pytest.mark.xdist_group("processes"))


@pytest.fixture(autouse=True)
def _state_home(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))


@pytest.fixture(scope="session")
def section_34_chase(tmp_path_factory):
    """The section-3.4 relay chase of twelve UAVs, secure (the default), with its identities in its
    own folder: ``(summary, credentials folder)``. Launched once for the tests that read it
    (test_pursuit_scenario.py, test_pursuit_security.py): it is among the suite's longest runs."""
    from test_pursuit_scenario import copy_scenario

    from zenswarm.bridge.pursuit_launch import launch_pursuit
    from zenswarm.core.session import free_port

    tmp = tmp_path_factory.mktemp("chase")
    with pytest.MonkeyPatch.context() as mp:    # as every test's own state directory (_state_home)
        mp.setenv("XDG_STATE_HOME", str(tmp / "state"))
        return launch_pursuit(copy_scenario(tmp), zenoh_port=free_port(), credentials=tmp / "creds"), tmp / "creds"
