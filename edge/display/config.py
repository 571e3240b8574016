"""The operator display's configuration: where it serves, which cell it shows, how it reaches the bus, and the
optional keyboard fallback. One pydantic model, from the [display] table of a TOML file and flags.

    [display]
    cell_spec = "cell.toml"        # the cell, its stations, grammar, zones and deadman, where the page is served
    # without a spec: cell = "cell1", host = "127.0.0.1", port = 8050, controller_config = "controller.toml"
    [display.zenoh]
    mode = "client"
    config_file = "zenoh/monitor.json5"   # the read-only monitor role on the secured router (deploy cell)
    [display.keyboard]
    enabled = false
    # token = "..."                # the keyboard's login; unset: a fresh one each start, printed in the page's URL
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field, SecretStr

from edge import wire
from edge.bus import ZenohConfig
from edge.cellspec import CellSpec, FromCellSpec, read
from edge.config import Config, load
from edge.controller.config import ControllerConfig
from edge.runtime.config import DEFAULT_MODEL


class KeyboardFallbackConfig(Config):
    """The published keyboard baseline, from the page. Its commands go on gesturelink/<cell>/<station>/keys (a hold
    on the hold lane, .../hold), the keyboard role's keys, through the controller's usual checks; never on the
    cobot's command key. Safety: the page can move the arm, so only a same-origin JSON POST with the token is taken
    (no other web page, no DNS rebinding), and only for the stations the keyboard's credentials are bound to."""

    enabled: bool = Field(False, description="off by default: a display only shows; turn on where a station has no "
                                             "keyboard of its own")
    token: SecretStr | None = Field(None, min_length=16, description="the login every key needs (sent as "
                                    "'Authorization: Bearer ...'); None: a random one at each start, printed with the "
                                    "page's URL (#token=...)")
    hosts: list[str] = Field(default_factory=list, description="HOST:PORT names the page may be reached by, besides "
                             "the address it serves on (and loopback's names when that is loopback): a request for "
                             "any other Host is refused (DNS rebinding)")
    zenoh: ZenohConfig | None = Field(None, description="its own session, with the keyboard role's credentials on a "
                                                        "secured router (None: the display's own connection flags)")


class DisplayConfig(FromCellSpec):
    """With a cell spec, the cell, its stations, grammar and zones, the deadman and where the page is served are the
    spec's."""

    cell: wire.Id = "cell1"
    host: str = Field("127.0.0.1", description="address to serve the page on; loopback unless asked")
    port: int = Field(8050, ge=0, le=65535, description="TCP port (0: any free one, printed at start)")
    stations: list[wire.Id] = Field(default_factory=list, description="stations to show (empty: the cell's, from "
                                                                      "the controller config, and any seen on the bus)")
    controller_config: Path | None = Field(None, description="the controller's TOML file: its grammar is the legend "
                                                             "and its stations the page (None: the defaults)")
    model: Path = Field(DEFAULT_MODEL, description="the model whose per-class thresholds the probability bars show")
    zenoh: ZenohConfig = ZenohConfig()
    keyboard: KeyboardFallbackConfig = KeyboardFallbackConfig()
    push_hz: float = Field(20.0, gt=0, le=60, description="page updates per second (the hand stream is 25 Hz)")
    no_sensor_s: float = Field(1.0, gt=0, description="no hand frame for this long: 'no sensor', s")
    heartbeat_silent_s: float | None = Field(None, gt=0, description="a station heartbeat older than this is shown "
                                             "as silent, s (None: the controller's deadman limit)")
    events_kept: int = Field(40, ge=1, le=1000, description="recent controller events listed on the page")
    max_streams: int = Field(16, ge=1, le=1000, description="pages streaming at once (each costs a snapshot "
                             "push_hz times a second); one more is refused with 503 and says this limit")

    @classmethod
    def spec_facts(cls, spec: CellSpec, data: dict[str, Any]) -> dict[str, Any]:
        return {"cell": spec.cell, "stations": list(spec.stations), "controller_config": None,
                "host": spec.display.host, "port": spec.display.port, "heartbeat_silent_s": spec.grammar.deadman_ms / 1000}

    def controller(self) -> ControllerConfig:
        """The controller's view of the cell (its grammar is the legend, its zones the page): from the cell spec,
        else the controller's TOML, else the defaults."""
        if self.cell_spec is not None:
            return ControllerConfig(cell_spec=self.cell_spec, cobot=read(self.cell_spec).cobots[0])
        return load(ControllerConfig, self.controller_config, section="controller") if self.controller_config \
            else ControllerConfig(cell=self.cell)

    def silent_after_s(self) -> float:
        """When a station's heartbeat shows as silent, s: the controller's deadman unless said."""
        return self.heartbeat_silent_s or self.controller().grammar.deadman_ms / 1000
