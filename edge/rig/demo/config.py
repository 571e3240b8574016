"""The demo's configuration: who performs what, where the outputs go, and how long each stage may take.

The defaults are the demo; the CLI sets only the output folder, the model, the seed and the GIF copy.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator

from edge import vocabulary, wire
from edge.config import Config
from edge.runtime.config import DEFAULT_MODEL


class ScriptConfig(Config):
    """The synthetic operator's performance (edge.synth.sequence.scripted): one seed fixes every frame."""

    labels: list[str] = Field(
        default_factory=lambda: ["TWO", "GRAB", "EXPAND"],
        description="select a tool, fetch it to the station, give it back (the controller's default grammar)")
    gaps_s: list[float] = Field(
        default_factory=lambda: [2.0, 1.5, 13.0, 24.0],
        description="s of non-gesture motion before each gesture and after the last. 1.5 s keeps GRAB well inside "
                    "the 6 s selection timeout; 13 s before EXPAND: the fetch is issued ~0.5 s after GRAB ends and "
                    "delivers ~10.6 s of sim time later, so the tool is at the station when EXPAND comes; the 24 s "
                    "tail keeps the station alive (a lost station holds the cobot) until the return is done, ~14 s "
                    "of sim time after it starts")
    linger_s: float = Field(
        40.0, ge=0, le=300,
        description="s the operator's hand then rests over the sensor: the last gap's motion played backwards and "
                    "forwards, so every frame the script made (and so what a model recognises in it) is unchanged. "
                    "It keeps the station alive (a lost station holds the cobot) while the cell finishes the "
                    "return, which on a busy box runs slower than the clock; the demo stops every process once the "
                    "tool is back, so this costs a passing run nothing")
    seed: int = Field(5, ge=0, description="fixes the operator, their motion and the sensor noise; with seed 5 the "
                      "models trained so far recognise TWO, GRAB and EXPAND (`gesturelink demo --rehearse` checks "
                      "a model in a second)")

    @field_validator("labels")
    @classmethod
    def _three_known(cls, v: list[str]) -> list[str]:
        if len(v) != 3 or not all(vocabulary.is_gesture(label) for label in v):
            raise ValueError(f"three known gestures (select, fetch, give back), got {v}")
        return v


class DemoConfig(Config):
    out: Path = Field(Path("runs/demo"), description="folder for the recording, timeline, action log, GIF and logs")
    model: Path = Field(DEFAULT_MODEL, description="the ONNX model the edge runtime loads")
    cell: wire.Id = "cell1"
    station: wire.Id = "s1"
    cobot: wire.Id = "arm1"
    script: ScriptConfig = ScriptConfig()
    gif_every_n_steps: int = Field(
        48, ge=1, description="physics steps (240 Hz) per GIF frame: 48 is a frame every 0.2 s of sim time, ~50 ms "
                              "of rendering each on the controller's loop")
    gif_copy: Path | None = Field(None, description="also copy the GIF here (e.g. docs/demo.gif)")
    gif_max_mb: float = Field(3.0, gt=0, description="a GIF larger than this is reported (the README shows it)")
    display: str | None = Field("127.0.0.1:0", description="HOST:PORT of the operator display (port 0: a free one; "
                                                           "None: no display); the runtime then also publishes its "
                                                           "hand stream and window scores for it")

    @field_validator("display")
    @classmethod
    def _host_port(cls, v: str | None) -> str | None:
        if v is None or v.lower() in ("off", "none", ""):
            return None
        host, sep, port = v.rpartition(":")
        if not sep or not host or not port.isdigit() or int(port) > 65535:
            raise ValueError(f"display {v!r}: expected HOST:PORT (port 0: a free one) or 'off'")
        return v

    startup_timeout_s: float = Field(30.0, gt=0, description="s each process may take to come up")
    settle_s: float = Field(5.0, ge=0, description="s to wait, once the tool is back, for the arm to reach home")
    grace_s: float = Field(15.0, ge=0, description="s after the replay's last frame before the demo gives up")
    stop_timeout_s: float = Field(20.0, gt=0, description="s a process may take to exit after SIGINT (the "
                                                          "controller writes the GIF then) before it is killed")
    max_wall_s: float = Field(110.0, gt=0, description="s the whole demo may take; it promises under two minutes")
