"""A swarm's local certificate authority and one certificate per process identity (mutual TLS).

``ensure_credentials(DIR, identities)`` creates, once per folder, a CA (``DIR/.ca/``, its key never
leaves it) and for each identity ``DIR/<name>/{ca.pem, cert.pem, key.pem}``: an ECDSA P-256 key and
a certificate whose common name is the identity's name (the hub's access control matches on it).
A router's certificate (``hub``, ``router-<machine>``) carries in its subject alternative names
every address and DNS name it is dialled by (``127.0.0.1`` at least), which the connecting side
checks (zenoh's ``verify_name_on_connect``). Identities already present and valid (issued by this
CA, right name, key matching, every wanted name in the SAN, not expiring within a week) are kept;
missing or broken ones are (re)issued.

For a deployment (``runtime/deploy.py``), ``init_deployment`` issues every machine's identities
and copies each machine's into ``DIR/bundles/<machine>/`` with ``ca.pem`` (never the CA key);
``revoke`` lists an identity in ``revoked.json`` (the folder's and every bundle's), which every
router reads when it builds its access control, so a revoked identity stays refused.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import REVOKED, Identity, default_credentials_dir, read_revoked, swarm_identities
from zenswarm.core.session import san_of

CA_FOLDER = ".ca"
VALID_DAYS = 825           # the longest lifetime common TLS stacks accept for a leaf certificate
RENEW_WITHIN = dt.timedelta(days=7)
HUB_ADDRESSES = ("127.0.0.1",)


def _write(path: Path, data: bytes, private: bool = False) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _pem_key(key) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "zenswarm"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _ca(folder: Path, swarm_label: str):
    """The folder's CA (certificate, key), created on first use."""
    ca_dir = folder / CA_FOLDER
    cert_path, key_path = ca_dir / "ca.pem", ca_dir / "ca-key.pem"
    if cert_path.exists() and key_path.exists():
        try:
            return (x509.load_pem_x509_certificate(cert_path.read_bytes()),
                    serialization.load_pem_private_key(key_path.read_bytes(), None))
        except ValueError as exc:
            raise ZenswarmError(f"{ca_dir}: the CA is unreadable ({exc}); remove the folder to start afresh") from None
    ca_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(_name(f"zenswarm CA {swarm_label}"))
            .issuer_name(_name(f"zenswarm CA {swarm_label}")).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=3650))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    _write(key_path, _pem_key(key), private=True)
    _write(cert_path, cert.public_bytes(serialization.Encoding.PEM))
    return cert, key


def _general_name(text: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(text))
    except ValueError:
        return x509.DNSName(text)


def _issue(identity: Identity, ca_cert, ca_key, addresses=()) -> tuple[bytes, bytes]:
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.timezone.utc)
    names = [_general_name(n) for n in dict.fromkeys([identity.name, *addresses])]
    cert = (x509.CertificateBuilder().subject_name(_name(identity.name)).issuer_name(ca_cert.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=VALID_DAYS))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(names), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return cert.public_bytes(serialization.Encoding.PEM), _pem_key(key)


def is_valid(folder: Path, name: str, ca_cert, addresses=()) -> bool:
    """True if ``folder`` holds a usable identity ``name`` issued by ``ca_cert`` naming ``addresses``."""
    try:
        cert = x509.load_pem_x509_certificate((folder / "cert.pem").read_bytes())
        key = serialization.load_pem_private_key((folder / "key.pem").read_bytes(), None)
        ca_copy = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
        cert.verify_directly_issued_by(ca_cert)
    except (OSError, ValueError, TypeError, InvalidSignature):
        return False
    cn = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return (ca_copy == ca_cert and bool(cn) and cn[0].value == name
            and key.public_key().public_numbers() == cert.public_key().public_numbers()
            and set(addresses) <= {n.lower() for n in san_of(cert)}
            and cert.not_valid_after_utc - dt.datetime.now(dt.timezone.utc) > RENEW_WITHIN)


def router_addresses(identity: Identity, addresses: Mapping[str, Iterable[str]]) -> list[str]:
    """What a router's certificate must name: loopback, and what ``addresses`` lists for it."""
    if identity.role not in ("hub", "router"):
        return []
    return [a.lower() for a in dict.fromkeys([*HUB_ADDRESSES, *addresses.get(identity.name, ())])]


def ensure_credentials(folder: Path, identities: Iterable[Identity], swarm_label: str = "",
                       addresses: Mapping[str, Iterable[str]] | None = None) -> list[str]:
    """Create the CA and every missing or invalid identity in ``folder``; returns the names issued.
    ``addresses``: identity name -> the addresses and names its router certificate must hold."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    ca_cert, ca_key = _ca(folder, swarm_label or folder.parent.name)
    ca_pem = ca_cert.public_bytes(serialization.Encoding.PEM)
    issued = []
    for identity in identities:
        where = folder / identity.name
        names = router_addresses(identity, addresses or {})
        if is_valid(where, identity.name, ca_cert, names):
            continue
        where.mkdir(exist_ok=True, mode=0o700)
        cert_pem, key_pem = _issue(identity, ca_cert, ca_key, names)
        _write(where / "key.pem", key_pem, private=True)
        _write(where / "cert.pem", cert_pem)
        _write(where / "ca.pem", ca_pem)
        issued.append(identity.name)
    return issued


def ensure_swarm_credentials(swarm: str, groups, folder: Path | None = None,
                             hub_addresses: Iterable[str] = ()) -> tuple[Path, list[str]]:
    """Every identity of a swarm whose agent processes run these id groups (``[[0], [1], ...]`` for
    one process per robot), in ``folder`` or the swarm's default folder; returns (folder, names issued).
    ``hub_addresses``: what the hub is dialled by beyond 127.0.0.1 (the endpoint's host)."""
    folder = Path(folder) if folder is not None else default_credentials_dir(swarm)
    return folder, ensure_credentials(folder, swarm_identities(groups), swarm, {"hub": list(hub_addresses)})


# --- deployments: bundles, the list, revocation --------------------------------------------------------

BUNDLES = "bundles"


def init_deployment(dep, folder: Path, swarm_label: str = "") -> tuple[list[str], dict[str, Path]]:
    """Every machine's identities in ``folder`` (one CA), and ``folder/bundles/<machine>/`` holding
    only that machine's identities, ``ca.pem`` and the revocation list; returns (issued, bundles)."""
    from zenswarm.runtime.deploy import machine_identities, router_identity, san_names

    folder = Path(folder)
    per_machine = {m.name: machine_identities(dep, m.name) for m in dep.machine}
    addresses = {router_identity(m.name).name: san_names(m) for m in dep.machine}
    issued = ensure_credentials(folder, [i for ids in per_machine.values() for i in ids],
                                swarm_label or folder.name, addresses)
    revoked = read_revoked(folder)
    bundles = {}
    for machine, identities in per_machine.items():
        bundle = folder / BUNDLES / machine
        if bundle.exists():
            shutil.rmtree(bundle)      # a bundle is a copy: rebuilt whole, so nothing stale stays in it
        bundle.mkdir(parents=True, mode=0o700)
        shutil.copyfile(folder / CA_FOLDER / "ca.pem", bundle / "ca.pem")
        for identity in identities:
            (bundle / identity.name).mkdir(mode=0o700)
            for f in ("ca.pem", "cert.pem", "key.pem"):
                shutil.copy2(folder / identity.name / f, bundle / identity.name / f)
        _write(bundle / REVOKED, json.dumps(sorted(revoked)).encode())
        bundles[machine] = bundle
    return issued, bundles


def revoke(folder: Path, name: str) -> list[Path]:
    """Revoke identity ``name`` in ``folder`` (a credentials folder or one bundle) and every bundle
    under it; returns the lists written. The routers that enforce it pick the change up."""
    folder = Path(folder)
    lists = [folder, *sorted(p for p in (folder / BUNDLES).glob("*") if p.is_dir())]
    known = any((p / name / "cert.pem").exists() for p in lists)
    if not known:
        raise ZenswarmError(f"no identity {name!r} in {folder} or its bundles (zenswarm credentials list shows them)")
    for where in lists:
        _write(where / REVOKED, json.dumps(sorted(read_revoked(where) | {name})).encode())
    return [p / REVOKED for p in lists]


def list_credentials(folder: Path) -> list[dict]:
    """One row per identity of ``folder`` (a credentials folder or a bundle): identity, machine
    (the bundle that holds it, "" outside a deployment), expiry, SHA-256 fingerprint, revoked."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ZenswarmError(f"{folder}: no credentials folder (zenswarm credentials init --deployment FILE --dir DIR)")
    machines: dict[str, str] = {}
    for bundle in sorted(p for p in (folder / BUNDLES).glob("*") if p.is_dir()):
        for p in bundle.iterdir():
            if (p / "cert.pem").exists():
                machines[p.name] = bundle.name
    revoked = read_revoked(folder)
    rows = []
    for p in sorted(folder.iterdir()):
        if not (p / "cert.pem").exists():
            continue
        try:
            cert = x509.load_pem_x509_certificate((p / "cert.pem").read_bytes())
        except ValueError:
            rows.append({"identity": p.name, "machine": machines.get(p.name, ""), "expires": None,
                         "fingerprint": None, "revoked": p.name in revoked})
            continue
        rows.append({"identity": p.name, "machine": machines.get(p.name, ""),
                     "expires": cert.not_valid_after_utc.strftime("%Y-%m-%dT%H:%M:%SZ"),
                     "fingerprint": cert.fingerprint(hashes.SHA256()).hex(":"),
                     "revoked": p.name in revoked, "san": [n for n in san_of(cert) if n != p.name]})
    return rows
