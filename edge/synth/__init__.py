"""Synthetic Leap hands: a kinematic hand in the SHREC'21 layout performing the 17 gestures, built from statistics
measured on the real training set (edge/synth/stats.json, made by `python -m edge.rig.synth.calibrate`).

    from edge.synth.sequence import SynthConfig, scripted, sequence, stream
    s = sequence(SynthConfig(), seed=7)                      # s.frames (T, 20, 7) float32, s.intervals
    demo = scripted(["TWO", "GRAB", "EXPAND"], gaps_s=[2, 1.5, 4, 2], seed=1)
    for frame, t_us in stream(SynthConfig(), seed=3): ...

This file imports nothing: the core reads the training statistics (stats) and the rotations from here without
loading the generator, which itself reads SHREC'21's conventions from the core (edge.shrec).
"""
