import pytest
from pydantic import Field

from edge import config
from edge.errors import InputError


class Zen(config.Config):
    mode: str = Field("peer", description="peer | client")
    connect: list[str] = Field(default_factory=list)


class Demo(config.Config):
    rate_hz: float = Field(50.0, gt=0, description="frames per second")
    zenoh: Zen = Zen()


def test_toml_then_flag_overrides(tmp_path):
    (tmp_path / "c.toml").write_text('[run]\nrate_hz = 120\n[run.zenoh]\nmode = "client"\n')
    cfg = config.load(Demo, tmp_path / "c.toml", {"zenoh.connect": ["tcp/127.0.0.1:7447"], "rate_hz": None},
                      section="run")
    assert cfg.rate_hz == 120 and cfg.zenoh.mode == "client" and cfg.zenoh.connect == ["tcp/127.0.0.1:7447"]
    assert config.load(Demo).rate_hz == 50.0


@pytest.mark.parametrize(
    "text, match",
    [
        ("rate_hz = -1\n", r"c\.toml: rate_hz: Input should be greater than 0"),
        ("rat_hz = 1\n", r"c\.toml: unknown key 'rat_hz', did you mean 'rate_hz'\?$"),
        ("[zenoh]\nmod = 'x'\n", r"c\.toml: unknown key 'mod' in \[zenoh\], did you mean 'mode'\?$"),
        ("[zenoh]\nxyzzy = 'x'\n", r"c\.toml: unknown key 'xyzzy' in \[zenoh\]$"),
        ("rate_hz = = 1\n", r"c\.toml: not valid TOML"),
    ],
)
def test_broken_config_names_file_and_field(tmp_path, text, match):
    (tmp_path / "c.toml").write_text(text)
    with pytest.raises(InputError, match=match):
        config.load(Demo, tmp_path / "c.toml")


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(InputError, match="nope.toml: cannot read config"):
        config.load(Demo, tmp_path / "nope.toml")
