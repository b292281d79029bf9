"""One way for every zenswarm process to open Zenoh: an embedded router hub and clients.

Default (one machine, nothing to install): one process, the *hub* (the launcher's hub child, or
``zenswarm sim`` run alone), opens a Zenoh session in router mode listening on
``tls/127.0.0.1:7447``; every other process is a client connecting to it. Multicast scouting is off
(nothing leaves loopback unless you ask). Measured with zenoh 1.10 on 2 cores: 60 processes at
20 Hz through such a hub, p50 7.9 ms / p99 42 ms message age; a gossip peer mesh saturates from
about 30 processes.

Secure by default: every session uses mutual TLS with one identity (``--credentials DIR/<name>``,
``core/identity.py``), TLS is the only transport (a second, plain listener would bypass it), and
the hub enforces a default-deny access control generated from the identities beside its own
(``core/acl.py``). ``--insecure`` gives plain tcp without access control; without it, every
endpoint must be ``tls/``.

Multi-host deployments use ordinary Zenoh configuration: ``--zenoh-config FILE`` is read first,
then ``--mode``, ``--connect``, ``--listen`` and ``--zenoh-cfg KEY:JSON5`` override it.

    >>> me = SessionOptions(credentials=Path("/c/operator"))
    >>> conf = config_dict(me.with_(credentials=Path("/c/hub")), role="hub")
    >>> conf["mode"], conf["listen/endpoints"], conf["scouting/multicast/enabled"]
    ('router', ['tls/127.0.0.1:7447'], False)
    >>> conf["transport/link/protocols"], conf["transport/link/tls/listen_certificate"]
    (['tls'], '/c/hub/cert.pem')
    >>> config_dict(me, role="client")["connect/endpoints"]
    ['tls/127.0.0.1:7447']
    >>> opts = SessionOptions(connect=("tcp/10.0.0.2:7447",), mode="peer", insecure=True)
    >>> d = config_dict(opts, role="client"); d["mode"], d["connect/endpoints"], "transport/link/protocols" in d
    ('peer', ['tcp/10.0.0.2:7447'], False)
    >>> insecure = SessionOptions(endpoint=INSECURE_ENDPOINT, insecure=True)
    >>> config_dict(insecure.with_(endpoint="tcp/127.0.0.1:7500"), role="hub")["listen/endpoints"]
    ['tcp/127.0.0.1:7500']
    >>> config_dict(me.with_(listen=("tcp/0.0.0.0:7447",)), role="hub")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: tcp/0.0.0.0:7447 is plain tcp, with no authentication or access control: use tls/HOST:PORT, or pass --insecure
"""

from __future__ import annotations

import functools
import json
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import click

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import default_credentials_dir, parse_identity
from zenswarm.core.keys import check_swarm

log = logging.getLogger(__name__)

DEFAULT_ENDPOINT = "tls/127.0.0.1:7447"
INSECURE_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_SWARM = "default"
MODES = ("router", "peer", "client")
IDENTITY_FILES = ("ca.pem", "cert.pem", "key.pem")


def plain(endpoint: str) -> str:
    """The plain-tcp twin of a ``tls/`` endpoint (what ``--insecure`` makes of a default endpoint)."""
    return "tcp/" + endpoint.removeprefix("tls/") if endpoint.startswith("tls/") else endpoint


@dataclass(frozen=True)
class SessionOptions:
    """How to reach the Zenoh network; ``endpoint`` is the embedded hub's address.

    ``credentials`` is one identity's folder (``DIR/<name>``); ``zenswarm launch`` alone reads it
    as the folder holding every identity.
    """

    swarm: str = DEFAULT_SWARM
    endpoint: str = DEFAULT_ENDPOINT
    mode: str | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: Path | None = None
    zenoh_cfg: tuple[str, ...] = ()
    credentials: Path | None = None
    insecure: bool = False

    def to_args(self) -> list[str]:
        """The command-line flags that reproduce these options (for the launcher's children)."""
        args = ["--swarm", self.swarm, "--endpoint", self.endpoint]
        if self.mode:
            args += ["--mode", self.mode]
        for e in self.connect:
            args += ["--connect", e]
        for e in self.listen:
            args += ["--listen", e]
        if self.zenoh_config:
            args += ["--zenoh-config", str(self.zenoh_config)]
        for c in self.zenoh_cfg:
            args += ["--zenoh-cfg", c]
        if self.insecure:
            args += ["--insecure"]
        elif self.credentials:
            args += ["--credentials", str(self.credentials)]
        return args

    def with_(self, **changes) -> SessionOptions:
        return replace(self, **changes)

    def as_identity(self, name: str) -> SessionOptions:
        """These options with identity ``name`` from the swarm's default folder, unless one is given."""
        if self.insecure or self.credentials is not None:
            return self
        return replace(self, credentials=default_credentials_dir(self.swarm) / name)


def _refuse_plain(endpoints) -> None:
    for e in endpoints:
        if not str(e).startswith("tls/"):
            proto = str(e).partition("/")[0] or "an endpoint"
            raise ZenswarmError(f"{e} is plain {proto}, with no authentication or access control: "
                                f"use tls/HOST:PORT, or pass --insecure")


def _tls(identity: Path) -> dict:
    """Mutual TLS with one identity, as listener and as connector (peers and routers are both)."""
    files = {name: str(identity / name) for name in IDENTITY_FILES}
    return {"transport/link/protocols": ["tls"],   # a second, plain listener would bypass TLS entirely
            "transport/link/tls/root_ca_certificate": files["ca.pem"],
            "transport/link/tls/enable_mtls": True,
            "transport/link/tls/listen_certificate": files["cert.pem"],
            "transport/link/tls/listen_private_key": files["key.pem"],
            "transport/link/tls/connect_certificate": files["cert.pem"],
            "transport/link/tls/connect_private_key": files["key.pem"]}


DATA_QUEUE_BATCHES = 16


def config_dict(opts: SessionOptions, role: str) -> dict:
    """The configuration overrides (key path -> value) for ``role`` 'hub' or 'client'."""
    if role not in ("hub", "client"):
        raise ZenswarmError(f"session role must be 'hub' or 'client', got {role!r}")
    if opts.mode is not None and opts.mode not in MODES:
        raise ZenswarmError(f"--mode must be one of {', '.join(MODES)}, got {opts.mode!r}")
    out: dict = {"scouting/multicast/enabled": False}
    if opts.zenoh_config is None:  # embedded default, unless a file says otherwise
        # no shared-memory transport: messages are ~100 bytes over loopback TCP, and its timer thread
        # and per-message checks cost each of 50 processes ~0.1 % of a core (docs/runtime.md)
        out["transport/shared_memory/enabled"] = False
        # a tick of 1,000 robots is ~130 KB on a link that carries every pose (the recorder's): Zenoh's
        # default data queue of 2 batches (64 KB each) fills when the receiver is scheduled late, and a
        # put then waits 1 ms and is dropped while the hub reads no other link, so the world stalls
        # too. 16 batches hold about 8 such ticks; they are allocated only when used (docs/runtime.md)
        out["transport/link/tx/queue/size/data"] = DATA_QUEUE_BATCHES
        if role == "hub":
            out["mode"] = "router"
            out["listen/endpoints"] = [opts.endpoint]
        else:
            out["mode"] = "client"
            out["connect/endpoints"] = [opts.endpoint]
    if opts.mode:
        out["mode"] = opts.mode
    if opts.connect:
        out["connect/endpoints"] = list(opts.connect)
    if opts.listen:
        out["listen/endpoints"] = list(opts.listen)
    if out.get("mode") in ("peer", "router") and "listen/endpoints" not in out and opts.zenoh_config is None:
        # peers listen on all interfaces otherwise
        out["listen/endpoints"] = ["tcp/127.0.0.1:0" if opts.insecure else "tls/127.0.0.1:0"]
    if not opts.insecure:
        _refuse_plain([*out.get("listen/endpoints", ()), *out.get("connect/endpoints", ())])
        if opts.credentials is None:
            raise ZenswarmError("a secure session needs an identity: pass --credentials DIR/<identity> "
                                "(zenswarm launch creates them), or --insecure")
        out.update(_tls(Path(opts.credentials)))
    return out


def _endpoints(conf, key: str) -> list[str]:
    """The endpoints a finished configuration will use in its own mode."""
    value = json.loads(conf.get_json(key))
    if isinstance(value, dict):  # per-mode form {router: [...], peer: [...], client: [...]}
        value = value.get(json.loads(conf.get_json("mode")), [])
    return list(value or [])


def hub_acl(opts: SessionOptions) -> dict:
    """The hub's access control for the identities in the folder beside its own (``DIR/*``), less
    those its ``revoked.json`` lists (``zenswarm credentials revoke``)."""
    from zenswarm.core.acl import acl_config
    from zenswarm.core.identity import read_revoked

    folder = Path(opts.credentials).parent
    identities, revoked = [], read_revoked(folder)
    for p in sorted(folder.iterdir()):
        if p.is_dir() and not p.name.startswith(".") and p.name not in revoked:
            try:
                identities.append(parse_identity(p.name))
            except ZenswarmError:  # a stray folder gets no rights, and must not take the hub down
                log.warning("hub: %s is not an identity folder; ignored", p)
    from zenswarm.core.ros2_acl import read_access

    return acl_config(opts.swarm, identities, read_access(folder))


def check_identity(opts: SessionOptions) -> None:
    """A clear error if the identity folder is missing or incomplete (before Zenoh says less)."""
    if opts.insecure or opts.credentials is None:
        return
    where = Path(opts.credentials)
    missing = [f for f in IDENTITY_FILES if not (where / f).is_file()]
    if missing:
        raise ZenswarmError(f"no identity {where.name!r} in {where.parent} (missing {', '.join(missing)}): "
                            f"zenswarm launch creates it there, or pass --credentials DIR/<identity>, or --insecure")


def zenoh_config(opts: SessionOptions, role: str, acl: dict | None = None):
    """The finished configuration; a secure hub enforces ``acl`` if given (a deployment's router:
    ``runtime/deploy.py``), else ``hub_acl``."""
    import zenoh

    overrides = config_dict(opts, role)  # refuses plain endpoints before asking for an identity
    check_identity(opts)
    if role == "hub" and not opts.insecure:
        overrides["access_control"] = acl if acl is not None else hub_acl(opts)
    conf = zenoh.Config.from_file(str(opts.zenoh_config)) if opts.zenoh_config else zenoh.Config()
    for key, value in overrides.items():
        conf.insert_json5(key, json.dumps(value))
    for item in opts.zenoh_cfg:
        key, sep, value = item.partition(":")
        if not sep:
            raise ZenswarmError(f"--zenoh-cfg expects KEY:JSON5, got {item!r}")
        try:
            conf.insert_json5(key, value)
        except Exception as exc:  # noqa: BLE001 - zenoh.ZError
            raise ZenswarmError(f"--zenoh-cfg {item!r}: {exc}") from None
    if not opts.insecure:  # a file or an override must not reopen a plain door
        _refuse_plain(_endpoints(conf, "listen/endpoints") + _endpoints(conf, "connect/endpoints"))
        if json.loads(conf.get_json("transport/link/protocols")) != ["tls"]:
            raise ZenswarmError("transport/link/protocols must stay [\"tls\"] in a secure session (or pass --insecure)")
    return conf


#: a client that reaches the hub's port but is refused this many times in a row gives up at once
REFUSED_TRIES = 6


def _refused_message(opts: SessionOptions, where: str) -> str:
    if opts.insecure:
        return (f"cannot open Zenoh session (client) on {where}: something listens there but refused a plain "
                f"connection; if it is a secure hub, drop --insecure and use tls/")
    ident = Path(opts.credentials)
    named = certificate_problem(opts.endpoint, ident)
    if named:
        return f"cannot open Zenoh session (client) on {where} as identity {ident.name!r}: {named}"
    return (f"cannot open Zenoh session (client) on {where} as identity {ident.name!r} ({ident}): the hub refused "
            f"the TLS handshake. Check that it is this swarm's secure hub (tls/, not --insecure) and that the "
            f"identity comes from the same credentials folder as the hub's (one CA per folder); zenoh's reason "
            f"is in its log (RUST_LOG=zenoh=warn)")


def endpoint_host(endpoint: str) -> str:
    """``tls/10.0.0.1:7447`` -> ``10.0.0.1`` (``[::1]`` -> ``::1``).

    >>> endpoint_host("tls/10.0.0.1:7447"), endpoint_host("tls/[::1]:7447"), endpoint_host("tls/base.lab:7447")
    ('10.0.0.1', '::1', 'base.lab')
    """
    return endpoint.partition("/")[2].rpartition(":")[0].strip("[]")


def san_of(cert) -> list[str]:
    """The names and addresses in a certificate's subject alternative names, as text."""
    from cryptography import x509

    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [*san.get_values_for_type(x509.DNSName), *(str(a) for a in san.get_values_for_type(x509.IPAddress))]


def certificate_problem(endpoint: str, identity: Path) -> str | None:
    """What is wrong with the certificate the router at ``endpoint`` presents, seen from ``identity``
    (its CA, the name dialled), or None: zenoh says only "Unable to connect" (the reason is in its
    log), and the client, not the hub, is the side that rejects a name the certificate lacks."""
    import socket
    import ssl

    from cryptography import x509

    host, port = endpoint_host(endpoint), int(endpoint.rpartition(":")[2])
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE   # read it whatever it is, then judge it
    try:
        ctx.load_cert_chain(identity / "cert.pem", identity / "key.pem")
        with socket.create_connection((host, port), timeout=2) as raw, ctx.wrap_socket(raw) as tls:
            der = tls.getpeercert(binary_form=True)
        cert = x509.load_der_x509_certificate(der)
        ca = x509.load_pem_x509_certificate((identity / "ca.pem").read_bytes())
    except (OSError, ValueError, ssl.SSLError):
        return None
    cn = cert.subject.get_attributes_for_oid(x509.oid.NameOID.COMMON_NAME)
    who = f"the router's certificate ({cn[0].value if cn else 'no name'})"
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, Exception):  # noqa: BLE001 - InvalidSignature and friends: another CA
        return (f"{who} is not issued by this identity's CA ({identity / 'ca.pem'}): the identity must come from "
                f"the same credentials folder or deployment bundle as the router's")
    names = [n for n in san_of(cert) if n.lower() != (cn[0].value.lower() if cn else "")]
    if host.lower() not in {n.lower() for n in san_of(cert)}:
        return (f"{who} does not name {host}, the address dialled (it names {', '.join(names) or 'nothing'}); "
                f"dial one of those, or reissue it with this address (zenswarm credentials init, or a launch "
                f"with --endpoint tls/{host}:PORT)")
    return None


def open_session(opts: SessionOptions, role: str = "client", wait_s: float = 30.0, acl: dict | None = None):
    """Open a Zenoh session; a client retries until the hub answers or ``wait_s`` passes.

    Clients reconnect by themselves if the hub restarts (measured: about 1 s gap). A client whose
    hub port accepts connections but whose session is refused (TLS, wrong CA, plain vs tls) stops
    after a few tries with a message saying what to check: zenoh itself only says "Unable to connect".
    """
    import zenoh

    # zenoh logs only to stdout, where --json output and the processes' JSON summaries are contracts
    # (under load an ERROR line "Received Data for unknown expr_id" landed inside `operator --json`):
    # its log is opt-in, with RUST_LOG=error (or warn, debug) set
    zenoh.try_init_log_from_env()
    conf = zenoh_config(opts, role, acl)
    deadline = time.monotonic() + wait_s
    delay, refused = 0.05, 0
    where = opts.endpoint if role == "hub" else ", ".join(opts.connect or (opts.endpoint,))
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as exc:
            if role == "hub" or time.monotonic() > deadline:
                raise ZenswarmError(f"cannot open Zenoh session ({role}) on {where}: {exc}".split(" at /")[0]) from None
            refused = refused + 1 if not opts.connect and port_in_use(opts.endpoint) else 0
            if refused >= REFUSED_TRIES:
                raise ZenswarmError(_refused_message(opts, where)) from None
            time.sleep(delay)
            delay = min(delay * 2, 0.5)
            conf = zenoh_config(opts, role, acl)  # zenoh.open consumes its configuration


#: where the session options given on one command line are kept: the root context's ``meta``
_GIVEN = "zenswarm.session"


def _record(ctx: click.Context, param: click.Parameter, value):
    """Keep a session option the user typed, at whichever level of the command line (a later one
    wins; repeatable ones add up)."""
    from click.core import ParameterSource

    if ctx.get_parameter_source(param.name) in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT):
        given = ctx.find_root().meta.setdefault(_GIVEN, {})
        given[param.name] = (*given.get(param.name, ()), *value) if param.multiple else value
    return value


#: the shared options: (flag, click.Option settings); every one is recorded by ``_record``
_SESSION_SPECS: tuple[tuple[str, dict], ...] = (
    ("--swarm", dict(metavar="NAME", help=f"Swarm name (key prefix) [default: {DEFAULT_SWARM}].")),
    ("--endpoint", dict(help=f"The embedded hub's endpoint (hub listens, clients connect) [default: "
                             f"{DEFAULT_ENDPOINT}, or {INSECURE_ENDPOINT} with --insecure].")),
    ("--mode", dict(type=click.Choice(MODES), help="Zenoh session mode override.")),
    ("--connect", dict(multiple=True, metavar="ENDPOINT", help="Endpoint to connect to (repeatable).")),
    ("--listen", dict(multiple=True, metavar="ENDPOINT", help="Endpoint to listen on (repeatable).")),
    ("--zenoh-config", dict(type=click.Path(exists=True, dir_okay=False, path_type=Path),
                            help="A Zenoh JSON5 configuration file, read first.")),
    ("--zenoh-cfg", dict(multiple=True, metavar="KEY:JSON5", help="One Zenoh config override.")),
    ("--credentials", dict(type=click.Path(file_okay=False, path_type=Path),
                           help="This process's identity folder DIR/<identity> (ca.pem, cert.pem, key.pem) [default: "
                                "the swarm's folder in $XDG_STATE_HOME/zenswarm/<swarm>/credentials]; for launch: "
                                "DIR itself.")),
    ("--insecure", dict(is_flag=True, default=None, help="Plain tcp, no TLS and no access control (anyone who can "
                                                         "reach the hub may publish anything).")),
)


def _session_option(flag: str, settings: dict) -> click.Option:
    return click.Option([flag], expose_value=False, callback=_record, **settings)


def session_given(ctx: click.Context) -> dict:
    """The session options typed on this command line, by name (anywhere on it)."""
    return dict(ctx.find_root().meta.get(_GIVEN, {}))


def session_from(ctx: click.Context) -> SessionOptions:
    """The ``SessionOptions`` of this command line: what was typed, at any level, over the defaults."""
    given = session_given(ctx)
    insecure = bool(given.get("insecure"))
    if insecure and given.get("credentials") is not None:
        raise ZenswarmError("--insecure and --credentials contradict each other: pick one")
    endpoint = given.get("endpoint") or (INSECURE_ENDPOINT if insecure else DEFAULT_ENDPOINT)
    return SessionOptions(check_swarm(given.get("swarm", DEFAULT_SWARM)), endpoint, given.get("mode"),
                          tuple(given.get("connect", ())), tuple(given.get("listen", ())), given.get("zenoh_config"),
                          tuple(given.get("zenoh_cfg", ())), given.get("credentials"), insecure)


def with_session_params(command):
    """Click decorator adding the shared options without handing them over (a group's level: the
    command that opens the session reads them with ``session_from``)."""
    for flag, settings in reversed(_SESSION_SPECS):
        command = click.option(flag, expose_value=False, callback=_record, **settings)(command)
    return command


def session_options(command):
    """Click decorator adding the shared options; the command receives ``session: SessionOptions``,
    built from the options given anywhere on the command line (before or after a subcommand)."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        return command(*args, session=session_from(click.get_current_context()), **kwargs)

    return with_session_params(wrapper)


class SessionGroup(click.Group):
    """A group whose subcommands, at every depth, accept the session options too: a user types
    them before or after the subcommand (``operator density add ... --credentials DIR``)."""

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        _spread(cmd)
        super().add_command(cmd, name)


def _spread(cmd: click.Command) -> None:
    """Add the session options a command lacks; a flag it defines itself keeps its own meaning there
    (``operator status --listen SECONDS``: the endpoint option goes before the subcommand)."""
    own = {flag for p in cmd.params for flag in p.opts}
    if "--swarm" not in own:
        cmd.params.extend(_session_option(flag, settings) for flag, settings in _SESSION_SPECS if flag not in own)
    for sub in getattr(cmd, "commands", {}).values():
        _spread(sub)


def free_port() -> int:
    """A currently free TCP port on loopback (tests and second launches)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_in_use(endpoint: str) -> bool:
    """True if something already listens on a ``tcp/HOST:PORT`` or ``tls/HOST:PORT`` endpoint."""
    import socket

    host, _, port = endpoint.partition("/")[2].rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=0.3):
            return True
    except (OSError, ValueError):
        return False
