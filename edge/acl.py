"""The router's access control, generated from one description of the cell: which stations and cobots it has.

    gesturelink deploy cell deploy/cell.toml --out deploy --prefix /etc/gesturelink   # with everything else
    gesturelink deploy acl --cell cell1 --stations s1,s2 --cobot arm1 --out router.json5   # the router's file alone

Roles, and the Zenoh user name each client proves (transport/auth/usrpwd):

    edge-<station>       publishes only gesturelink/<cell>/<station>/{gesture,scores,heartbeat,...}, its liveliness
                         token .../alive, and answers .../status; sees the controller's readiness token
    keyboard-<station>   publishes only gesturelink/<cell>/<station>/{keys,hold,keyboard_heartbeat} and the
                         station's token .../alive; sees the controller's readiness token
    controller           reads every station of its cell; alone writes gesturelink/<cell>/cobot/<id>/... and
                         declares its readiness token gesturelink/<cell>/cobot/<id>/ready
    monitor              reads everything in the cell (samples, tokens, queries); writes nothing

Why the rules look the way they do (each found on a real router, and tested in both start orders):

- Access control filters declarations as well as data, in both directions. A client publisher learns that anyone
  subscribes only from the subscriber's declaration, which reaches it as an *egress* `declare_subscriber`; without
  it the publisher never matches and puts nothing (the bug this module replaced: 0 of 5 gestures delivered when the
  controller subscribed first). Every writer therefore receives the declarations of its cell's readers.
- A declaration passes a rule only if the rule's key expression includes the declared one: the controller's
  `gesturelink/cell1/*/gesture` subscription needs a rule written with `*`, not one line per station. Data keys are
  concrete, so what a writer may *put* is bound to its own station exactly.
- Liveliness tokens are their own message kind (`liveliness_token`), both when declared and when undeclared: the
  controller's "hold when a station is lost" rule needs them to reach it.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import Field, field_validator

from edge import wire
from edge.cellspec import CellId, CellSpec, CobotId, StationId
from edge.config import Config

ETC = "/etc/gesturelink"
# What each station key is: the keyboard's commands, the runtime's token and queryable, the hold lane both inputs
# write, and everything else the edge runtime publishes (a topic added to wire.StationTopic is the edge box's unless
# wire.KEYBOARD_TOPICS names it).
TOKEN, QUERYABLE, HOLD = "alive", "status", "hold"
KEYBOARD_PUTS = wire.KEYBOARD_TOPICS
EDGE_PUTS = tuple(t for t in wire.RUNTIME_TOPICS if t not in (TOKEN, QUERYABLE))
# what the controller subscribes to, besides the tokens
CONTROLLER_READS = ("gesture", HOLD, "keys", "heartbeat", "keyboard_heartbeat")
READS = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]  # ingress: asking
DELIVERED = ["put", "reply", "liveliness_token", "declare_queryable"]  # egress: what askers are sent
# No message of the cell comes near this; a larger one is dropped by the router as it arrives, before it is
# reassembled in memory or forwarded (Zenoh's transport/link/rx/max_message_size; unfragmented batches, up to
# 64 KiB, always pass).
MAX_MESSAGE_BYTES = 65_536
LEARNS = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]  # egress: to writers
WATCHES = ["declare_liveliness_subscriber", "liveliness_query"]  # ingress: a station asking for the readiness token


class RouterCell(Config):
    """The router's view of a cell: its id, its stations and cobots, and where the router listens and finds its
    secrets. `of` derives it from the cell spec (edge.cellspec); `deploy acl` builds it from flags."""

    cell: CellId = Field(description="cell id: the second chunk of every key")
    stations: list[StationId] = Field(min_length=1, description="station ids; each gets an edge-<id> and "
                                                                "keyboard-<id> user")
    cobots: list[CobotId] = Field(default_factory=lambda: ["arm1"], min_length=1, description="cobot ids")
    listen: str = Field("tls/0.0.0.0:7447", description="the router's endpoint: mutual TLS on every link")
    tls_dir: str = Field(f"{ETC}/tls", description="router.key, router.crt and the cell's ca.crt")
    users_file: str = Field(f"{ETC}/zenoh-users.txt", description="'user:password' lines, readable by zenohd only")

    @field_validator("stations")
    @classmethod
    def _stations(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a station is named twice")
        return v

    @classmethod
    def of(cls, spec: CellSpec, etc: str = ETC) -> RouterCell:
        """The router of `spec`, its secrets under `etc` (on a plant /etc/gesturelink)."""
        return cls(cell=spec.cell, stations=list(spec.stations), cobots=spec.cobots,
                   listen=f"tls/{spec.router.bind}:{spec.router.port}", tls_dir=f"{etc}/tls",
                   users_file=f"{etc}/zenoh-users.txt")


def _rule(rid: str, flow: str, messages: list[str], keys: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": [flow], "permission": "allow", "key_exprs": keys}


def access_control(spec: RouterCell) -> dict[str, Any]:
    """The `access_control` section: deny by default, each role allowed exactly what it needs."""
    root = f"{wire.ROOT}/{spec.cell}"
    cell_tree = [f"{root}/**"]
    rules, subjects, policies = [], [], []

    def role(name: str, users: list[str], role_rules: list[dict[str, Any]]) -> None:
        rules.extend(role_rules)
        subjects.append({"id": name, "usernames": users})
        policies.append({"id": name, "subjects": [name], "rules": [r["id"] for r in role_rules]})

    ready = [f"{root}/cobot/*/{wire.READY}"]  # written with `*`: a declaration passes only a rule that includes it

    def sees_ready(who: str) -> list[dict[str, Any]]:
        """A station's runtime and keyboard wait for the controller's readiness token before they send."""
        return [_rule(f"{who}-asks-ready", "ingress", WATCHES, ready),
                _rule(f"{who}-sees-ready", "egress", ["liveliness_token"], ready)]

    for s in spec.stations:
        mine = f"{root}/{s}"
        role(f"edge-{s}", [f"edge-{s}"], [
            _rule(f"edge-{s}-writes", "ingress", ["put"], [f"{mine}/{t}" for t in EDGE_PUTS]),
            _rule(f"edge-{s}-token", "ingress", ["liveliness_token"], [f"{mine}/{TOKEN}"]),
            _rule(f"edge-{s}-status", "ingress", ["declare_queryable", "reply"], [f"{mine}/{QUERYABLE}"]),
            _rule(f"edge-{s}-learns", "egress", LEARNS, cell_tree),
            *sees_ready(f"edge-{s}"),
        ])
        role(f"keyboard-{s}", [f"keyboard-{s}"], [
            _rule(f"keyboard-{s}-writes", "ingress", ["put"], [f"{mine}/{t}" for t in KEYBOARD_PUTS]),
            _rule(f"keyboard-{s}-token", "ingress", ["liveliness_token"], [f"{mine}/{TOKEN}"]),
            _rule(f"keyboard-{s}-learns", "egress", LEARNS, cell_tree),
            *sees_ready(f"keyboard-{s}"),
        ])
    stations = [f"{root}/*/{t}" for t in (*CONTROLLER_READS, TOKEN, QUERYABLE)]
    cobots = [f"{root}/cobot/{c}/{t}" for c in spec.cobots for t in wire.COBOT_TOPICS if t != QUERYABLE]
    cobot_status = [f"{root}/cobot/{c}/{QUERYABLE}" for c in spec.cobots]
    role("controller", ["controller"], [
        _rule("controller-asks-stations", "ingress", READS, stations),
        _rule("controller-reads-stations", "egress", DELIVERED, stations),
        _rule("controller-writes-cobot", "ingress", ["put"], cobots),
        _rule("controller-status", "ingress", ["declare_queryable", "reply"], cobot_status),
        _rule("controller-ready", "ingress", ["liveliness_token"],
              [f"{root}/cobot/{c}/{wire.READY}" for c in spec.cobots]),
        _rule("controller-learns", "egress", LEARNS, cell_tree),
    ])
    role("monitor", ["monitor"], [
        _rule("monitor-asks", "ingress", READS, cell_tree),
        _rule("monitor-reads", "egress", DELIVERED, cell_tree),
    ])
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def users(spec: RouterCell) -> list[str]:
    """Every user name the access control knows, in the order it names them."""
    return [u for s in spec.stations for u in (f"edge-{s}", f"keyboard-{s}")] + ["controller", "monitor"]


def router_config(spec: RouterCell) -> dict[str, Any]:
    """The whole zenohd config for the cell's router."""
    return {
        "mode": "router",
        "listen": {"endpoints": [spec.listen]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {"rx": {"max_message_size": MAX_MESSAGE_BYTES}, "tls": {
                "listen_private_key": f"{spec.tls_dir}/router.key",
                "listen_certificate": f"{spec.tls_dir}/router.crt",
                "root_ca_certificate": f"{spec.tls_dir}/ca.crt",
                "enable_mtls": True,
                "verify_name_on_connect": True,
            }},
            "auth": {"usrpwd": {"dictionary_file": spec.users_file}},
        },
        "access_control": access_control(spec),
    }


def render(spec: RouterCell, made_by: str | None = None, etc: str = ETC) -> str:
    """router.json5: a header saying how it was made (`made_by`: the command), then the config (JSON is JSON5)."""
    made_by = made_by or (f"gesturelink deploy acl --cell {spec.cell} --stations {','.join(spec.stations)} "
                          f"--cobot {','.join(spec.cobots)} --out router.json5")
    head = [
        f"// zenohd 1.10.2 (pinned to the eclipse-zenoh Python binding) for cell {spec.cell}:",
        f"//   zenohd -c {etc}/zenoh/router.json5",
        "// GENERATED: do not edit by hand. Regenerate from the cell's description with",
        f"//   {made_by}",
        "// Every link is mutual TLS; every client also proves a user name and password (one 'user:password' line per",
        f"// client in {spec.users_file}, readable by the zenohd user only); access control denies by default and",
        f"// allows each role only its own keys. Users: {', '.join(users(spec))}.",
        "// Multicast scouting is off: on a plant network, peers are named, never discovered.",
        f"// A message over {MAX_MESSAGE_BYTES} bytes is dropped on arrival (transport/link/rx/max_message_size).",
    ]
    return "\n".join(head) + "\n" + json.dumps(router_config(spec), indent=2) + "\n"
