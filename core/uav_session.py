"""Zenoh session settings for the UAV processes until the shared ``core/session.py`` lands.

Same defaults as the design: one process (here the bridge, or the launcher's hub) is a router
listening on ``tcp/127.0.0.1:7447``; every other process is a client connecting to it; multicast
scouting is off, so nothing leaves loopback.

    >>> import json; json.loads(zenoh_config_json("client", ["tcp/127.0.0.1:7447"], []))["mode"]
    'client'
"""

from __future__ import annotations

import json

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def zenoh_config_json(mode: str = "client", connect=(DEFAULT_ENDPOINT,), listen=()) -> str:
    conf = {"mode": mode, "scouting": {"multicast": {"enabled": False}}}
    if connect:
        conf["connect"] = {"endpoints": list(connect)}
    if listen:
        conf["listen"] = {"endpoints": list(listen)}
    elif mode != "client":
        conf["listen"] = {"endpoints": ["tcp/127.0.0.1:0"]}
    return json.dumps(conf)


def open_session(mode: str = "client", connect=(DEFAULT_ENDPOINT,), listen=()):
    import zenoh

    return zenoh.open(zenoh.Config.from_json5(zenoh_config_json(mode, connect, listen)))
