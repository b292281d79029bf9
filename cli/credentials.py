"""``zenswarm credentials``: a deployment's CA, identities and per-machine bundles (runtime/credentials.py).

    zenswarm credentials init --deployment lab.toml --dir creds    # CA, every identity, creds/bundles/<machine>/
    zenswarm credentials list --dir creds [--json]                  # identity, machine, expiry, fingerprint
    zenswarm credentials revoke agents-0-99 --dir creds             # refused from now on, by every router
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from zenswarm.cli.common import json_option

_deployment = click.option("--deployment", "deployment_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                           default=None, help="The deployment file (docs/deploy.md).")
_dir = click.option("--dir", "folder", type=click.Path(file_okay=False, path_type=Path), default=None,
                    help="The credentials folder [default: $XDG_STATE_HOME/zenswarm/deploy/<deployment file's "
                         "name>/credentials].")


def default_folder(deployment_path: Path | None, folder: Path | None) -> Path:
    from zenswarm.core.errors import ZenswarmError

    if folder is not None:
        return folder
    if deployment_path is None:
        raise ZenswarmError("pass --dir DIR (the credentials folder) or --deployment FILE")
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "zenswarm" / "deploy" / deployment_path.stem / "credentials"


@click.group("credentials")
def credentials() -> None:
    """A swarm's CA, identities and per-machine bundles."""


@credentials.command("init")
@click.option("--deployment", "deployment_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              required=True, help="The deployment file (docs/deploy.md).")
@_dir
def init(deployment_path: Path, folder: Path | None) -> None:
    """Create the CA, every machine's identities and one bundle per machine (never the CA key)."""
    from zenswarm.runtime.credentials import init_deployment
    from zenswarm.runtime.deploy import load_deployment

    dep = load_deployment(deployment_path)
    folder = default_folder(deployment_path, folder)
    issued, bundles = init_deployment(dep, folder)
    click.echo(f"credentials: {len(issued)} identities issued in {folder} (the CA key stays in {folder / '.ca'})")
    for machine, bundle in bundles.items():
        names = sorted(p.name for p in bundle.iterdir() if p.is_dir())
        click.echo(f"  {machine}: {bundle} ({', '.join(names)})")
    click.echo("copy each bundle to its machine and pass it as --credentials BUNDLE (docs/deploy.md)")


@credentials.command("list")
@_deployment
@_dir
@json_option
def list_(deployment_path: Path | None, folder: Path | None, as_json: bool) -> None:
    """Each identity with its machine, expiry and SHA-256 fingerprint."""
    from zenswarm.runtime.credentials import list_credentials

    rows = list_credentials(default_folder(deployment_path, folder))
    if as_json:
        click.echo(json.dumps(rows))
        return
    width = max([len(r["identity"]) for r in rows] + [8])
    click.echo(f"{'identity':{width}}  {'machine':12}  {'expires':20}  fingerprint (SHA-256)")
    for r in rows:
        mark = "  REVOKED" if r["revoked"] else ""
        click.echo(f"{r['identity']:{width}}  {r['machine'] or '-':12}  {r['expires'] or 'unreadable':20}  "
                   f"{(r['fingerprint'] or '-')[:47]}{mark}")


@credentials.command("revoke")
@click.argument("identity")
@_deployment
@_dir
def revoke_(identity: str, deployment_path: Path | None, folder: Path | None) -> None:
    """Withdraw IDENTITY's rights: every router that enforces it rebuilds its access control and
    restarts (a running launcher sees its bundle's list change); it stays refused after any restart."""
    from zenswarm.core.identity import parse_identity
    from zenswarm.runtime.credentials import revoke

    parse_identity(identity)
    written = revoke(default_folder(deployment_path, folder), identity)
    click.echo(f"revoked {identity} in {len(written)} lists ({', '.join(str(p.parent) for p in written)})")
