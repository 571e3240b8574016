"""The shipped Zenoh configs parse with the pinned zenoh, and the router's authentication refuses a wrong password.

The access control itself is tested with the real processes in test_cell_access.py.
"""

from pathlib import Path

import pytest
import zenoh

from edge import bus
from tests.edge.netutil import endpoint

from .cell import write_client, write_router

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"


@pytest.mark.parametrize("name", sorted(p.name for p in DEPLOY.glob("*.json5")))
def test_configs_parse_with_the_pinned_zenoh(name):
    zenoh.Config.from_file(str(DEPLOY / name))


def test_wrong_password_is_refused(tmp_path):
    ep = endpoint()
    with bus.open_session(bus.ZenohConfig(mode="router", config_file=write_router(tmp_path, ep))):
        with pytest.raises(Exception, match="cannot open Zenoh session"):
            bus.open_session(bus.ZenohConfig(config_file=write_client(tmp_path, ep, "edge-s1", "guess")))
