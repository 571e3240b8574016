"""`make benchmark`: the shipped models side by side with what a user would pick instead, one run.

    gesturelink benchmark                 # full: under 5 minutes on the 2-core box
    gesturelink benchmark --quick         # under a minute

Per call (window models per window, stream models per step): torch eager fp32 where torch imports, ONNX Runtime
fp32 and int8 on 1 and 2 threads, each in a process of its own (latency, load time, peak memory, file size); the
whole recognizer per frame; the context (the published method's figure, the arithmetic limit of this box); the live
loop; end to end through real processes over a loopback router; and the validation figures the models carry.
edge.rig.bench.run writes runs/benchmark.json, runs/benchmark.md and the pictures.
"""

from edge.rig.bench.latency import recognizer_step, window_latency

__all__ = ["recognizer_step", "window_latency"]
