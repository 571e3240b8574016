"""The soak's configuration: how long, who does what, and the bounds a run must stay within to pass."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from edge import wire
from edge.config import Config
from edge.runtime.config import DEFAULT_MODEL


class OperatorConfig(Config):
    """The synthetic operator at the keyboard station: fetch a tool, hold it a while, give it back, again."""

    station: wire.Id = Field("s2", description="the station it commands from (the edge runtime is at the other)")
    dwell_s: float = Field(3.0, gt=0, le=60, description="s a delivered tool stays at the station before its return")
    answer_timeout_s: float = Field(
        10.0, gt=0, le=120, description="s for the controller's accepted/rejected to a command; none by then is a "
                                        "lost command")
    task_timeout_s: float = Field(
        240.0, gt=0, le=900, description="s for an accepted fetch or return to be done (it may queue behind the "
                                         "runtime's tasks and a hold); none by then is a lost command")
    resume_after_s: float = Field(
        1.0, gt=0, le=60, description="s after the runtime's station held the cobot (a CROSS it recognised) before "
                                      "the operator there confirms with a keyboard resume from that station")


class SoakConfig(Config):
    minutes: float = Field(10.0, gt=0, le=24 * 60, description="length of the run, min (after everything is up)")
    out: Path = Field(Path("runs/soak"), description="summary.json, soak.png, the logs and the action log go here")
    model: Path = Field(DEFAULT_MODEL, description="the ONNX model the edge runtime loads")
    cell: wire.Id = "cell1"
    station: wire.Id = Field("s1", description="the edge runtime's station (a synthetic hand at real time)")
    cobot: wire.Id = "arm1"
    seed: int = Field(11, ge=0, description="the synthetic hand's seed: it performs all 17 gestures, at random")
    operator: OperatorConfig = OperatorConfig()
    sample_every_s: float = Field(10.0, gt=0, le=600, description="s between RSS/CPU samples and status queries")
    warmup_s: float = Field(
        120.0, ge=0, description="s after start that RSS growth is not judged: imports, the first windows, ORT's "
                                 "arena and pybullet's caches settle in the first minute")
    rss_growth_limit_mb: float = Field(
        8.0, gt=0, description="MB a process's RSS may grow from the end of warm-up to the end of the run. The leak "
                               "this soak was made for (per-stage timers keeping 100 k samples) grew ~2 MB/min, "
                               "16 MB in 8 minutes; allocator noise is a few MB")
    startup_timeout_s: float = Field(60.0, gt=0, le=600, description="s each process may take to come up")
    stop_timeout_s: float = Field(20.0, gt=0, le=120, description="s a process may take to exit after SIGINT")
