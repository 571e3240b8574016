"""What a plant installs and drills: deploy cell (and its parts, deploy acl and deploy certs), router, drill
freeze|flood.

    gesturelink deploy cell deploy/cell.toml --out runs/etc --prefix /etc/gesturelink
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from edge.cli.common import _ZENOH_CFG, _ZENOH_CONFIG, _csv, _interrupt_on_stop, app


deploy_app = typer.Typer(no_args_is_help=True, help="What a plant installs, from the cell spec: the certificates, "
                                                    "the router's access control and password file, every "
                                                    "process's config.")
app.add_typer(deploy_app, name="deploy")


@deploy_app.command("cell")
def deploy_cell(
    spec: Path = typer.Argument(..., help="the cell spec (TOML), e.g. deploy/cell.toml"),
    out: Path = typer.Option(..., "--out", help="folder to write the cell's files into"),
    prefix: Optional[str] = typer.Option(None, "--prefix", help="where the files will be installed (on a plant "
                                         "/etc/gesturelink): the Zenoh configs name their certificates there "
                                         "(default: OUT itself, for a cell run from OUT)"),
    no_secrets: bool = typer.Option(False, "--no-secrets", help="the configs alone: no CA, certificates or password "
                                    "file, a placeholder password in each client config (what deploy/ ships)"),
    force: bool = typer.Option(False, "--force", help="replace a CA already in OUT/tls (and every certificate and "
                               "password)"),
) -> None:
    """Everything a plant installs, from the cell spec alone: OUT/cell.toml (the spec, which every process reads),
    the CA and every user's certificate (OUT/tls), the router's password file and config with its access control
    (OUT/zenoh-users.txt, OUT/zenoh/router.json5), and one config per process: controller.toml,
    edge-<station>.toml, keyboard-<station>.toml, display.toml, each with its Zenoh client config
    (OUT/zenoh/<user>.json5: the router's name, the user's certificate, key and password).

    Example: gesturelink deploy cell deploy/cell.toml --out runs/etc --prefix /etc/gesturelink
    """
    from edge import deploy

    cell, text = deploy.read_spec(spec)
    made_by = f"gesturelink deploy cell {deploy.SPEC_NAME} --out DIR" + (f" --prefix {prefix}" if prefix else "")
    written = deploy.write(cell, text, out, prefix, secrets=not no_secrets, force=force, made_by=made_by)
    typer.echo(f"{out}: cell {cell.cell}, {len(written.files)} files; users "
               f"{', '.join(written.users)}; router at tls/{cell.router.name}:{cell.router.port}")


@deploy_app.command("acl")
def deploy_acl(
    cell: str = typer.Option(..., "--cell", help="cell id"),
    stations: str = typer.Option(..., "--stations", help="the cell's station ids, comma-separated"),
    cobot: str = typer.Option("arm1", "--cobot", help="the cell's cobot ids, comma-separated"),
    out: Optional[Path] = typer.Option(None, "--out", help="write the router config here (default: print it)"),
) -> None:
    """Generate the cell router's zenohd config: mTLS, user/password, and access control that binds each edge box
    and keyboard to its own station's keys, lets the controller alone drive its cobot, and the monitor only read.

    Example: gesturelink deploy acl --cell cell1 --stations s1,s2 --cobot arm1 --out deploy/zenoh/router.json5
    """
    from edge import acl
    from edge.config import load

    spec = load(acl.RouterCell, None, {"cell": cell, "stations": _csv(stations), "cobots": _csv(cobot)})
    text = acl.render(spec)
    if out is None:
        typer.echo(text, nl=False)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    typer.echo(f"{out}: router for {spec.cell} with users {', '.join(acl.users(spec))}")


@deploy_app.command("certs")
def deploy_certs(
    cell: str = typer.Option(..., "--cell", help="cell id"),
    stations: str = typer.Option(..., "--stations", help="the cell's station ids, comma-separated"),
    cobot: str = typer.Option("arm1", "--cobot", help="the cell's cobot ids, comma-separated"),
    router_name: list[str] = typer.Option(..., "--router-name", help="DNS name or IP clients connect to the router "
                                          "by (repeatable; each goes into its certificate's subjectAltName)"),
    out: Path = typer.Option(..., "--out", help="folder for tls/ and zenoh-users.txt (on a plant: /etc/gesturelink)"),
    force: bool = typer.Option(False, "--force", help="replace a CA already in OUT/tls"),
) -> None:
    """Make the cell's CA, the router's certificate, one client certificate per Zenoh user and the router's
    password file (random passwords, mode 0600), with openssl.

    Example: gesturelink deploy certs --cell cell1 --stations s1,s2 --router-name cell1-router.plant.example --out /etc/gesturelink
    """
    from edge import acl, certs
    from edge.config import load

    spec = load(acl.RouterCell, None, {"cell": cell, "stations": _csv(stations), "cobots": _csv(cobot)})
    files = certs.make_cell(spec, out, router_name, force=force)
    for name, path in files.items():
        typer.echo(f"{name:<12} {path}")


drill_app = typer.Typer(no_args_is_help=True, help="Safety drills on the real processes (router, controller, runtime).")
app.add_typer(drill_app, name="drill")


@drill_app.command("freeze")
def drill_freeze(
    trials: int = typer.Option(10, "--trials", min=1, max=100, help="freezes, each while the arm moves"),
    out: Path = typer.Option(Path("runs/drill-freeze"), "--out", help="folder for the processes' logs"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the figures here"),
    seed: int = typer.Option(0, "--seed", help="fixes when in the motion each freeze comes"),
) -> None:
    """SIGSTOP the station's runtime while the arm moves for it: time to the deadman hold, distance moved after.

    Example: gesturelink drill freeze --trials 10 --json runs/drill-freeze.json
    """
    from edge.rig import drill
    from edge.cell import sim  # noqa: F401  the cell extra (its controller's), checked before any process starts

    _interrupt_on_stop()
    result = drill.freeze(trials, out, seed, echo=typer.echo)
    typer.echo(f"hold after freeze: {drill._fmt(result['hold_ms'])}; moved after freeze (mm): "
               f"{', '.join(f'{k} {v:g}' for k, v in result['moved_mm'].items())}")
    drill.write(result, json_out)


@drill_app.command("flood")
def drill_flood(
    holds: int = typer.Option(12, "--holds", min=1, max=1000, help="genuine CROSS events from station s1"),
    flood: int = typer.Option(10_000, "--flood", min=0, max=1_000_000, help="messages another session floods"),
    flooded: str = typer.Option("s2", "--flooded", help="whose gesture key the flood is on (s1: the same station's)"),
    out: Path = typer.Option(Path("runs/drill-flood"), "--out", help="folder for the processes' logs"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the figures here"),
) -> None:
    """Flood a gesture key from another session while station s1 sends holds: how many are applied, how fast.

    Example: gesturelink drill flood --holds 12 --flood 10000 --json runs/drill-flood.json
    """
    from edge.rig import drill
    from edge.cell import sim  # noqa: F401  the cell extra (its controller's), checked before any process starts

    _interrupt_on_stop()
    result = drill.flood(holds, flood, out, flooded, echo=typer.echo)
    drill.write(result, json_out)
    if result["applied"] != holds:
        raise drill.DrillError(f"only {result['applied']} of {holds} holds were applied")


@drill_app.command("status")
def drill_status(
    minutes: float = typer.Option(10.0, "--minutes", min=0.1, max=1440, help="minutes of timer history first"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the figures here"),
) -> None:
    """What the controller's status reply costs once a long history exists (it must never stall the loop).

    Example: gesturelink drill status --minutes 10
    """
    from edge.rig import drill

    drill.write(drill.status_cost(minutes, echo=typer.echo), json_out)


@app.command()
def router(
    listen: Optional[list[str]] = typer.Option(None, "--listen", "-l", help="endpoint(s) to listen on, added to a "
                                               "config file's (default without a file: tcp/127.0.0.1:7447)"),
    zenoh_config: Optional[Path] = _ZENOH_CONFIG,
    zenoh_cfg: Optional[list[str]] = _ZENOH_CFG,
    duration: Optional[float] = typer.Option(None, "--duration", help="s to serve (default: until Ctrl-C)"),
    log_access: bool = typer.Option(False, "--log-access", help="log every access-control decision (each key, "
                                    "role and message kind once), refusals as 'is unauthorized to ...'"),
) -> None:
    """Run a Zenoh router in this process (for demos and tests; on a plant, zenohd with deploy/zenoh/router.json5).
    A config file is served as written: --listen adds endpoints to the file's, never replaces them.

    Example: gesturelink router --listen tcp/127.0.0.1:7447
    """
    import zenoh

    from edge import bus

    endpoints = _router_endpoints(zenoh_config, listen or [])
    if log_access:  # zenoh's own log, on stderr; RUST_LOG, when set, takes precedence
        zenoh.init_log_from_env_or("zenoh::net::routing::interceptor::access_control=trace")
    _interrupt_on_stop()
    bus.serve_router(bus.ZenohConfig(mode="router", listen=endpoints, config_file=zenoh_config, cfg=zenoh_cfg or []),
                     duration_s=duration)


DEFAULT_ROUTER_LISTEN = "tcp/127.0.0.1:7447"
SECURE = ("tls/", "quic/")  # the link schemes that carry the config's certificates


def _router_endpoints(config_file: Optional[Path], flags: list[str]) -> list[str]:
    """Where the router listens: the file's endpoints plus the flags' (the default only with neither). A TLS config
    with a plain endpoint added is refused: its certificates would not protect that link. Plain endpoints on a
    network address are said loudly: anyone on that network can join the bus."""
    import logging

    from edge import bus
    from edge.errors import GesturelinkError

    listed, tls = [], False
    if config_file is not None:
        conf = bus.zenoh_config(bus.ZenohConfig(mode="router", config_file=config_file))
        listed = json.loads(conf.get_json("listen/endpoints") or "[]")
        listed = listed if isinstance(listed, list) else listed.get("router", [])  # the per-mode form
        tls = bool(json.loads(conf.get_json("transport/link/tls/listen_certificate") or "null")) or \
            any(e.startswith(SECURE) for e in listed)
    plain = [e for e in flags if not e.startswith(SECURE)]
    if tls and plain:
        raise GesturelinkError(f"{config_file}: configures TLS, but --listen {plain[0]} is plain TCP: its links would "
                               f"skip the certificates (listen on tls/... instead)")
    endpoints = list(dict.fromkeys(listed + flags)) or [DEFAULT_ROUTER_LISTEN]
    exposed = [e for e in endpoints if not _loopback(e)]
    if exposed and not any(e.startswith(SECURE) for e in endpoints):
        logging.getLogger(__name__).warning(
            "router: NO TLS endpoint, and %s is on the network: any host there can join the bus unencrypted and "
            "unauthenticated (deploy/zenoh/router.json5 is mutual TLS)", ", ".join(exposed))
    return endpoints


def _loopback(endpoint: str) -> bool:
    import ipaddress

    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]").split("#")[0]
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name: it may resolve to anything
