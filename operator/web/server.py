"""The console's web server: the Python standard library's threading HTTP server, no framework.

Routes (every ``/api/`` call needs the run's token, ``?token=`` or the ``X-Zenswarm-Token`` header;
a wrong or missing token is 401, compared in constant time):

    GET  /                    the page (static/index.html; it reads the token from its own URL)
    GET  /static/NAME         its script and style
    GET  /api/state           t, kind, domain, robots [{id, x, y}], density (components), density_version,
                              alive, processes (the fleet's health, operator/health.py)
    GET  /api/robot?id=I      robot I's position and its agent's own figures (rate, neighbours, cell mass, ...)
    GET  /api/events          server-sent events: one JSON scene per update (a few per second)
    GET  /api/scene?t=T       the scene as it was at sim time T (the look back; a replay's playhead)
    POST /api/density         {"op", "name", "mean", "sigma", "weight"} -> {"accepted", "reason", "t"}
    POST /api/leader          {"x", "y"} stick in [-1, 1]: drives the leader (leader-follower)

Server-sent events rather than WebSockets: the stream is one-way (edits are ordinary POSTs, each
with its own reply), the browser reconnects by itself, and the standard library serves it.
"""

from __future__ import annotations

import hmac
import json
import logging
import mimetypes
import secrets
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from zenswarm.core.errors import ZenswarmError
from zenswarm.operator.web import api

log = logging.getLogger(__name__)

STATIC = Path(__file__).parent / "static"
MAX_BODY = 64 * 1024
EVENT_KEEPALIVE_S = 5.0
CSP = "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; frame-ancestors 'none'"


def new_token() -> str:
    return secrets.token_urlsafe(18)


class ConsoleServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address, live, token: str):
        self.live, self.token = live, token
        self.closing = threading.Event()
        super().__init__(address, Handler)

    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/?token={self.token}"

    def shutdown(self) -> None:
        self.closing.set()
        with self.live.changed:
            self.live.changed.notify_all()      # event streams wake and leave
        super().shutdown()


class Handler(BaseHTTPRequestHandler):
    server: ConsoleServer
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt, *args) -> None:  # quiet: the console prints its URL, not every request
        log.debug("%s " + fmt, self.address_string(), *args)

    # ---- plumbing --------------------------------------------------------------------------------
    def _send(self, status: int, body: bytes, ctype: str = "application/json") -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        # the page loads nothing from elsewhere and is never framed by another site
        self.send_header("Content-Security-Policy", CSP)
        self.send_header("X-Frame-Options", "DENY")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, value) -> None:
        self._send(status, json.dumps(value, allow_nan=False).encode())

    def _error(self, status: int, reason: str) -> None:
        self._json(status, {"error": reason})

    def _authorised(self) -> bool:
        given = self.headers.get("X-Zenswarm-Token") or parse_qs(urlsplit(self.path).query).get("token", [""])[0]
        if hmac.compare_digest(given.encode(), self.server.token.encode()):
            return True
        self._error(HTTPStatus.UNAUTHORIZED, "missing or wrong token (use the URL the console printed)")
        return False

    def _body(self) -> bytes | None:
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            n = -1
        if not 0 <= n <= MAX_BODY:
            self._error(HTTPStatus.BAD_REQUEST, f"Content-Length must be 0..{MAX_BODY}")
            return None
        return self.rfile.read(n)

    # ---- routes ----------------------------------------------------------------------------------
    def do_GET(self) -> None:
        path = urlsplit(self.path).path
        if path == "/":
            return self._static("index.html")
        if path.startswith("/static/"):
            return self._static(path.removeprefix("/static/"))
        if not path.startswith("/api/"):
            return self._error(HTTPStatus.NOT_FOUND, f"no such page: {path}")
        if not self._authorised():
            return
        if path == "/api/state":
            return self._json(HTTPStatus.OK, self.server.live.state())
        if path == "/api/events":
            return self._events()
        if path == "/api/scene":
            return self._scene_at()
        if path == "/api/robot":
            return self._robot()
        self._error(HTTPStatus.NOT_FOUND, f"no such API: GET {path}")

    def do_POST(self) -> None:
        path = urlsplit(self.path).path
        if not path.startswith("/api/"):
            return self._error(HTTPStatus.NOT_FOUND, f"no such page: {path}")
        if not self._authorised():
            return
        body = self._body()
        if body is None:
            return
        if path == "/api/density":
            return self._density(body)
        if path == "/api/leader":
            return self._leader(body)
        self._error(HTTPStatus.NOT_FOUND, f"no such API: POST {path}")

    def _static(self, name: str) -> None:
        target = (STATIC / name).resolve()
        if STATIC.resolve() not in target.parents or not target.is_file():
            return self._error(HTTPStatus.NOT_FOUND, f"no such file: {name}")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        if ctype.startswith("text/") or ctype.endswith("javascript"):
            ctype += "; charset=utf-8"
        self._send(HTTPStatus.OK, target.read_bytes(), ctype)

    def _scene_at(self) -> None:
        try:
            t = api.moment(parse_qs(urlsplit(self.path).query).get("t", [""])[0])
        except api.BadRequest as exc:
            return self._error(HTTPStatus.BAD_REQUEST, str(exc))
        self._json(HTTPStatus.OK, self.server.live.scene_at(t))

    def _density(self, body: bytes) -> None:
        live = self.server.live
        if live.replay:
            return self._error(HTTPStatus.CONFLICT, "a replay takes no edits (edit a running swarm's console)")
        try:
            edit = api.density_edit(body)
        except api.BadRequest as exc:
            return self._error(HTTPStatus.BAD_REQUEST, str(exc))
        except ZenswarmError as exc:               # refused before sending, as the CLI does
            reply = api.refused(str(exc), live.sim_time())
        else:
            try:
                reply = api.edit_reply(live.client.edit(edit), live.sim_time())
            except ZenswarmError as exc:           # nobody holds the density: no swarm running
                return self._error(HTTPStatus.SERVICE_UNAVAILABLE, str(exc))
        self._json(HTTPStatus.OK, reply)

    def _robot(self) -> None:
        raw = parse_qs(urlsplit(self.path).query).get("id", [""])[0]
        if not raw.isdigit():
            return self._error(HTTPStatus.BAD_REQUEST, f"id must be a robot id (0, 1, ...), got {raw!r}")
        figures = self.server.live.robot(int(raw))
        if figures is None:
            return self._error(HTTPStatus.NOT_FOUND, f"no robot {raw} in this swarm")
        self._json(HTTPStatus.OK, figures)

    def _leader(self, body: bytes) -> None:
        try:
            data = api.parse_json(body)
            x, y = api.number(data, "x"), api.number(data, "y")
        except api.BadRequest as exc:
            return self._error(HTTPStatus.BAD_REQUEST, str(exc))
        try:
            self._json(HTTPStatus.OK, self.server.live.drive(x, y))
        except ZenswarmError as exc:
            self._error(HTTPStatus.CONFLICT, str(exc))

    def _events(self) -> None:
        live, closing = self.server.live, self.server.closing
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.close_connection = True
        seq = 0         # scene 0 is the empty one before the first is computed: wait for scene 1
        try:
            while not closing.is_set():
                with live.changed:
                    live.changed.wait_for(lambda: live.scene_seq != seq or closing.is_set(), EVENT_KEEPALIVE_S)
                    data, new = live.scene_bytes, live.scene_seq
                if closing.is_set():
                    break
                if new == seq:
                    self.wfile.write(b": keepalive\n\n")
                else:
                    seq = new
                    self.wfile.write(b"data: " + data + b"\n\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass                                     # the tab closed
