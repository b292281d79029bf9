"""Every test gets its own state directory: credentials created by a launch (in the default folder,
``$XDG_STATE_HOME/zenswarm/<swarm>/credentials``) never land in the user's home or leak between tests."""

import pytest


@pytest.fixture(autouse=True)
def _state_home(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))
