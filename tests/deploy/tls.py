"""The shipped TLS settings on loopback: certificates made by `gesturelink deploy certs` (edge.certs) in a temporary
/etc/gesturelink, the shipped router and client configs with only their /etc paths and endpoints moved there.
(tests/deploy/test_deploy_cell.py runs a cell from `deploy cell`'s output alone, with nothing moved.)"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from edge import acl, bus, certs

from .cell import PASSWORDS, ROUTER_FILE, SHIPPED

DEPLOY = ROUTER_FILE.parent


def _moved(value, etc: Path):
    """A config value with every /etc/gesturelink path moved under `etc`."""
    if isinstance(value, dict):
        return {k: _moved(v, etc) for k, v in value.items()}
    if isinstance(value, str) and value.startswith(acl.ETC + "/"):
        return str(etc / value[len(acl.ETC) + 1:])
    return value


def make_pki(etc: Path, router_names=("localhost", "127.0.0.1")) -> dict[str, Path]:
    return certs.make_cell(SHIPPED, etc, list(router_names), passwords=PASSWORDS)


def shipped(name: str, key: str):
    return json.loads(zenoh.Config.from_file(str(DEPLOY / name)).get_json(key))


def write_router(etc: Path, endpoint: str) -> Path:
    """The shipped router.json5 (mTLS, name checks, password file, access control), listening on `endpoint`."""
    conf = {"mode": "router", "listen": {"endpoints": [endpoint]},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": _moved(shipped("router.json5", "transport"), etc),
            "access_control": shipped("router.json5", "access_control")}
    path = etc / "router.json5"
    path.write_text(json.dumps(conf, indent=1))
    return path


def write_client(etc: Path, endpoint: str, user: str, role_file: str | None = None, **tls) -> Path:
    """The shipped client config of `user` (zenoh/edge-s1.json5 ...) with this user's certificate, key and password,
    connecting to `endpoint`; `tls` replaces single TLS settings (a test's wrong certificate)."""
    role = role_file or f"{user}.json5"
    transport = _moved(shipped(role, "transport"), etc)
    link = transport["link"]["tls"]
    link["connect_private_key"] = str(etc / "tls" / f"{user}.key")
    link["connect_certificate"] = str(etc / "tls" / f"{user}.crt")
    link.update(tls)
    transport["auth"]["usrpwd"] = {"user": user, "password": PASSWORDS[user]}
    conf = {"mode": "client", "connect": {"endpoints": [endpoint]}, "scouting": {"multicast": {"enabled": False}},
            "transport": transport}
    path = etc / f"{user}-client.json5"
    path.write_text(json.dumps(conf, indent=1))
    return path


def opens(config: Path) -> bool:
    """Whether a client session with `config` opens (False: the router refused it, with Zenoh's own error)."""
    try:
        bus.open_session(bus.ZenohConfig(config_file=config)).close()
        return True
    except Exception as e:
        assert "cannot open Zenoh session" in str(e)
        return False
