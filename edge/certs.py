"""The cell's TLS material: one CA, the router's certificate and one client certificate per Zenoh user, plus the
router's password file, made with the `openssl` command line.

    gesturelink deploy certs --cell cell1 --stations s1,s2 --router-name cell1-router.plant.example --out /etc/gesturelink

writes OUT/tls/ (ca.crt, ca.key, router.key/.crt, <user>.key/.crt) and OUT/zenoh-users.txt: the paths the generated
router config (edge.acl) and the client configs name under /etc/gesturelink.

Why openssl and not a Python package: every plant host already has it, the edge install gains no dependency for a
step done once at install time, and each file is what the plant's own PKI scripts would write (PEM, PKCS#8 keys).
Keys are ECDSA P-256 (rustls, which zenohd uses, accepts it; fast to make). Every certificate is X.509 v3 with the
extensions rustls insists on: the CA `basicConstraints CA:TRUE`, leaves `CA:FALSE`; the router's names in its
subjectAltName (zenoh's `verify_name_on_connect` checks the name a client connects to against them, never the CN);
each client's user name as its CN, with `extendedKeyUsage clientAuth` (mTLS).
"""

from __future__ import annotations

import logging
import os
import secrets
import subprocess
import tempfile
from pathlib import Path

from edge import acl
from edge.errors import GesturelinkError

log = logging.getLogger(__name__)
DAYS = 825  # leaf lifetime (the CA/B limit; a plant renews at its own pace), the CA ten years


def _openssl(*args: str) -> None:
    try:
        proc = subprocess.run(["openssl", *args], capture_output=True, text=True)
    except FileNotFoundError:
        raise GesturelinkError("deploy certs needs the openssl command (apt install openssl)") from None
    if proc.returncode != 0:
        raise GesturelinkError(f"openssl {args[0]} failed: {proc.stderr.strip().splitlines()[-1]}")


def _key(path: Path) -> None:
    _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", str(path))
    path.chmod(0o600)


def make_ca(out: Path, cell: str) -> None:
    _key(out / "ca.key")
    _openssl("req", "-x509", "-new", "-key", str(out / "ca.key"), "-subj", f"/CN=gesturelink {cell} CA",
             "-days", str(DAYS * 5), "-sha256", "-out", str(out / "ca.crt"),
             "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign,cRLSign")


def make_leaf(out: Path, name: str, cn: str, sans: list[str], usage: str) -> Path:
    """`name`.key and `name`.crt signed by out/ca.*; `sans` like ["DNS:localhost", "IP:127.0.0.1"]."""
    _key(out / f"{name}.key")
    ext = ["basicConstraints=critical,CA:FALSE", "keyUsage=critical,digitalSignature,keyAgreement",
           f"extendedKeyUsage={usage}"] + ([f"subjectAltName={','.join(sans)}"] if sans else [])
    with tempfile.TemporaryDirectory() as tmp:
        csr, extfile = Path(tmp) / "leaf.csr", Path(tmp) / "ext.cnf"
        extfile.write_text("\n".join(ext) + "\n")
        _openssl("req", "-new", "-key", str(out / f"{name}.key"), "-subj", f"/CN={cn}", "-out", str(csr))
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(out / "ca.crt"), "-CAkey", str(out / "ca.key"),
                 "-CAcreateserial", "-days", str(DAYS), "-sha256", "-extfile", str(extfile),
                 "-out", str(out / f"{name}.crt"))
    return out / f"{name}.crt"


def router_sans(names: list[str]) -> list[str]:
    import ipaddress

    out = []
    for n in names:
        try:
            out.append(f"IP:{ipaddress.ip_address(n)}")
        except ValueError:
            out.append(f"DNS:{n}")
    return out


def make_cell(spec: acl.RouterCell, root: Path, router_names: list[str], passwords: dict[str, str] | None = None,
              force: bool = False) -> dict[str, Path]:
    """ROOT/tls: the CA, router.{key,crt}, <user>.{key,crt} for every user of the cell; ROOT/zenoh-users.txt (mode
    0600, a random password per user unless given). Refuses to replace an existing CA unless `force`."""
    out = root / "tls"
    out.mkdir(parents=True, exist_ok=True)
    out.chmod(0o755)  # keys are 0600 each; the installer gives each host only its own (README, Install)
    if (out / "ca.key").exists() and not force:
        raise GesturelinkError(f"{out / 'ca.key'}: a CA is already there; --force replaces it (and every "
                               "certificate it signed)")
    if not router_names:
        raise GesturelinkError("--router-name: give the name (or address) clients connect to, e.g. "
                               "cell1-router.plant.example")
    make_ca(out, spec.cell)
    files = {"ca": out / "ca.crt",
             "router": make_leaf(out, "router", router_names[0], router_sans(router_names), "serverAuth")}
    log.info("Router certificate for %s", ", ".join(router_names))
    for user in acl.users(spec):
        files[user] = make_leaf(out, user, user, [], "clientAuth")
    passwords = passwords or {u: secrets.token_urlsafe(18) for u in acl.users(spec)}
    users = root / "zenoh-users.txt"
    fd = os.open(users, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("".join(f"{u}:{passwords[u]}\n" for u in acl.users(spec)))
    users.chmod(0o600)
    files["users"] = users
    (out / "ca.srl").unlink(missing_ok=True)
    return files
