"""Every test gets its own state directory: credentials created by a launch (in the default folder,
``$XDG_STATE_HOME/zenswarm/<swarm>/credentials``) never land in the user's home or leak between tests.

With pytest-xdist (``-n 2 --dist loadgroup``, the default in pyproject.toml), the tests that start real
processes or network namespaces run one at a time on one worker, while the pure tests share the other:
the process tests are written to hold beside two CPU-bound processes (docs/reliability.md), not beside
a second swarm of their own on 2 cores."""

import pytest


def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("processes") or item.get_closest_marker("netns"):
            item.add_marker(pytest.mark.xdist_group("processes"))


@pytest.fixture(autouse=True)
def _state_home(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))
