"""`make soak` (`gesturelink soak --minutes N`): the whole pipeline for N minutes at real time, every message on the
bus counted by an independent subscriber, RSS and CPU of every process sampled; edge.rig.soak.run says how."""

from edge.rig.soak.config import OperatorConfig, SoakConfig
from edge.rig.soak.run import run

__all__ = ["OperatorConfig", "SoakConfig", "run"]
