"""What `gesturelink deploy cell SPEC --out DIR` writes: everything a plant installs, from the cell spec alone.

    DIR/cell.toml                   the spec itself: every process below reads its part of it (cell_spec)
    DIR/controller.toml             gesturelink controller --config ... (controller-<cobot>.toml with several cobots)
    DIR/edge-<station>.toml         gesturelink run --config ...        (the Leap source; flags may replace it)
    DIR/keyboard-<station>.toml     gesturelink keyboard --config ...
    DIR/display.toml                gesturelink display --config ...    (the read-only monitor role)
    DIR/zenoh/router.json5          zenohd -c ... (or gesturelink router -c ...): mTLS, passwords, access control
    DIR/zenoh/<user>.json5          each client's Zenoh config: the router's name, its certificate, key, password
    DIR/tls/, DIR/zenoh-users.txt   the CA, the router's and every user's certificate, the router's password file

The TOMLs name their files relative to themselves; the Zenoh configs name theirs absolutely, under the prefix the
files will be installed at (on a plant /etc/gesturelink; by default DIR itself). `secrets=False` writes the configs
alone, each client's password a placeholder: what the repository ships in deploy/.
"""

from __future__ import annotations

import json
import logging
import os
import secrets as random
from dataclasses import dataclass
from pathlib import Path

from edge import acl, certs
from edge.cellspec import CellSpec, read
from edge.errors import read_text

log = logging.getLogger(__name__)
PLACEHOLDER = "change-me-at-install"
SPEC_NAME = "cell.toml"


@dataclass(frozen=True)
class Written:
    files: list[Path]  # every file written, in the order above
    users: list[str]  # the router's users, each with its certificate and client config


def write(spec: CellSpec, spec_text: str, out: Path, prefix: str | None = None, secrets: bool = True,
          force: bool = False, made_by: str | None = None) -> Written:
    """Write the cell's files into `out` (see the module's docstring); `made_by`: the command, for the headers."""
    etc = (prefix or str(out.resolve())).rstrip("/") or "/"
    made_by = made_by or f"gesturelink deploy cell {SPEC_NAME} --out DIR --prefix {etc}"
    router = acl.RouterCell.of(spec, etc)
    users = acl.users(router)
    out.mkdir(parents=True, exist_ok=True)
    (out / "zenoh").mkdir(exist_ok=True)
    passwords = {u: PLACEHOLDER for u in users}
    files: list[Path] = []
    if secrets:
        passwords = {u: random.token_urlsafe(18) for u in users}
        made = certs.make_cell(router, out, spec.router.names, passwords=passwords, force=force)
        files += list(made.values())

    def put(name: str, text: str, private: bool = False) -> None:
        path = out / name
        if private:  # a password inside: its owner only (README, Install, for who may read it on each host)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(text)
            path.chmod(0o600)
        else:
            path.write_text(text)
        files.append(path)

    spec_copy = out / SPEC_NAME
    if not (spec_copy.exists() and spec_copy.read_text() == spec_text):
        put(SPEC_NAME, spec_text)
    put("zenoh/router.json5", acl.render(router, made_by, etc))
    head = _head(spec, made_by)
    controllers = {c: "controller.toml" if len(spec.cobots) == 1 else f"controller-{c}.toml" for c in spec.cobots}
    for cobot, name in controllers.items():
        put(name, head + _controller(spec, cobot, etc))
    for s in spec.stations:
        put(f"edge-{s}.toml", head + _edge(spec, s, etc))
        put(f"keyboard-{s}.toml", head + _keyboard(s, etc))
    put("display.toml", head + _display(etc))
    for user in users:
        put(f"zenoh/{user}.json5", _client(spec, user, passwords[user], etc, made_by), private=secrets)
    return Written(files, users)


def read_spec(path: Path) -> tuple[CellSpec, str]:
    """The spec at `path` and its text (copied as written, comments and all, into the output)."""
    return read(path), read_text(path, "cell spec")


def _head(spec: CellSpec, made_by: str) -> str:
    return (f"# GENERATED from the cell spec ({SPEC_NAME}, cell {spec.cell}) by: {made_by}\n"
            f"# Edit the spec and regenerate, not this file. What the spec holds (the cell, stations and zones, the "
            f"grammar,\n# the deadman and heartbeat period) is read from {SPEC_NAME} through cell_spec; flags "
            f"override the rest.\n")


def _q(value: str) -> str:
    return json.dumps(value)  # a TOML basic string (the same escapes as JSON for what ids and paths hold)


def _controller(spec: CellSpec, cobot: str, etc: str) -> str:
    return f"""# The cell controller of cobot {cobot} (as {etc}/controller.toml for gesturelink-controller.service):
#   gesturelink controller --config {etc}/controller.toml

[controller]
cell_spec = "{SPEC_NAME}"       # the cell, the grammar (hold gesture, deadman) and the stations' zones
cobot = {_q(cobot)}
state_period_s = 0.1        # CobotState on gesturelink/{spec.cell}/cobot/{cobot}/state at 10 Hz
inbox_size = 256            # samples queued per station and topic (and per station's hold lane); more dropped, counted
lane_budget = 8             # inputs taken from each station's queue per loop iteration, after every hold
input_poll_s = 0.001        # the loop looks at its inbox at least this often between physics steps (1/240 s)

[controller.robot]
type = "sim"                # the pybullet cell; a real arm's driver would add its own type
joint_speed_limit_rad_s = 1.0
tool_speed_limit_m_s = 0.25 # ISO 10218-1 reduced speed: operators stand within reach of the hand-over zones
travel_height_m = 0.30

[controller.zenoh]
mode = "client"             # must be said here too: these fields override the JSON5 file's
config_file = "zenoh/controller.json5"   # relative to this file: {etc}/zenoh/ when installed
"""


def _edge(spec: CellSpec, station: str, etc: str) -> str:
    return f"""# The edge runtime of station {station} (as {etc}/edge-{station}.toml, for gesturelink-edge@{station}):
#   gesturelink run --config {etc}/edge-{station}.toml
# Flags override any value here (e.g. --source replay --input FILE to rehearse without the sensor).
# The model's window, stride, frame rate, classes and thresholds come from the model file, never from here.

[runtime]
cell_spec = "{SPEC_NAME}"       # the cell, the hold gesture (sent on the hold lane) and the heartbeat period
station = {_q(station)}
# model: the shipped models/gesture.int8.onnx from the installed package, unless `model = "PATH"` names another

inference_cpu = 1           # the loop thread (inference) alone on CPU 1; Zenoh's threads keep both cores

[runtime.source]
type = "leap"               # leap | replay | synthetic
hand = "right"              # right | left (mirrored into the training hand) | any
tracking_mode = "desktop"   # desktop | head_mounted | screentop (docs/leap.md)
rotation_deg = [0.0, 0.0, 0.0]  # yaw, pitch, roll of a rig not square to the operator; `gesturelink sensor check`
queue_frames = 8            # ~70 ms at 120 fps; older frames are dropped (and counted) when the loop falls behind

[runtime.resample]
max_gap_ms = 150.0          # a longer silence from the sensor resets the window and any open gesture

[runtime.inference]
intra_op_threads = 1        # one core for the model; the other for Zenoh, the Leap service and the OS
allow_spinning = false

[runtime.publish]
scores = false              # per-window probabilities on .../scores (for dashboards and debugging)
status_every_s = 1.0
stall_s = 1.0               # stuck this long on one frame: heartbeats stop (a hung loop is a frozen box)

[runtime.zenoh]
mode = "client"             # must be said here too: these fields override the JSON5 file's
config_file = "zenoh/edge-{station}.json5"   # relative to this file: {etc}/zenoh/ when installed
"""


def _keyboard(station: str, etc: str) -> str:
    return f"""# The keyboard of station {station} (the baseline input; it can hold the arm, so it heartbeats):
#   gesturelink keyboard --config {etc}/keyboard-{station}.toml

[keyboard]
cell_spec = "{SPEC_NAME}"       # the cell, the cobot, the selection timeout and the heartbeat period
station = {_q(station)}

[keyboard.zenoh]
mode = "client"
config_file = "zenoh/keyboard-{station}.json5"
"""


def _display(etc: str) -> str:
    return f"""# The operator display, read-only (the monitor role: it can subscribe and query, never publish):
#   gesturelink display --config {etc}/display.toml

[display]
cell_spec = "{SPEC_NAME}"       # the cell, its stations, grammar and zones, the deadman, where the page is served

[display.zenoh]
mode = "client"
config_file = "zenoh/monitor.json5"
"""


ROLES = {"edge": "The edge runtime of station {}", "keyboard": "The keyboard of station {}",
         "controller": "The cell controller", "monitor": "The operator display (or any monitor), read-only,"}


def _client(spec: CellSpec, user: str, password: str, etc: str, made_by: str) -> str:
    role, _, station = user.partition("-")
    conf = {
        "mode": "client",
        "connect": {"endpoints": [f"tls/{spec.router.name}:{spec.router.port}"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {"tls": {
                "root_ca_certificate": f"{etc}/tls/ca.crt",
                "connect_private_key": f"{etc}/tls/{user}.key",
                "connect_certificate": f"{etc}/tls/{user}.crt",
                "enable_mtls": True,
                # the router's certificate must name the host in connect/endpoints (spec: router.name)
                "verify_name_on_connect": True,
            }},
            "auth": {"usrpwd": {"user": user, "password": password}},
        },
    }
    head = [f"// {ROLES[role].format(station)} as user {user}, a client of cell {spec.cell}'s router.",
            f"// GENERATED from the cell spec by: {made_by}"]
    if password == PLACEHOLDER:
        head.append(f"// The password is a placeholder: `deploy cell` without --no-secrets writes {user}'s own (its "
                    "line in zenoh-users.txt).")
    return "\n".join(head) + "\n" + json.dumps(conf, indent=2) + "\n"
