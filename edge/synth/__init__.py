"""Synthetic Leap hands: a kinematic hand in the SHREC'21 layout performing the 17 gestures, built from statistics
measured on the real training set (edge/synth/stats.json, made by `python -m edge.rig.synth.calibrate`).

    from edge import synth
    s = synth.sequence(synth.SynthConfig(), seed=7)         # s.frames (T, 20, 7) float32, s.intervals
    demo = synth.scripted(["TWO", "GRAB", "EXPAND"], gaps_s=[2, 1.5, 4, 2], seed=1)
    for frame, t_us in synth.stream(synth.SynthConfig(), seed=3): ...
"""

from edge.synth.sequence import (
    Operator,
    SequenceConfig,
    SynthConfig,
    Synthesized,
    scripted,
    sequence,
    stream,
    stream_labelled,
)
from edge.synth.dataset import write_dataset

__all__ = ["Operator", "SequenceConfig", "SynthConfig", "Synthesized", "scripted", "sequence", "stream",
           "stream_labelled", "write_dataset"]  # fmt: skip
