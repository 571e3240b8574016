"""`make soak` (`gesturelink soak --minutes N`): the whole pipeline for N minutes at real time, every message on the
bus counted by an independent subscriber, RSS and CPU of every process sampled; edge.soak.run says how."""

from edge.soak.config import OperatorConfig, SoakConfig
from edge.soak.run import run

__all__ = ["OperatorConfig", "SoakConfig", "run"]
