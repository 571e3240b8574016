"""`gesturelink record`: write any source to our recording format (edge.runtime.recording), e.g. a Leap session to
replay later, or a synthetic stream to share.

    gesturelink record --source leap --hand right --out runs/s1-morning.jsonl --duration 60
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from edge.runtime import recording
from edge.runtime.leap import LeapConfig
from edge.runtime.replay import ReplayConfig
from edge.runtime.source import open_source
from edge.runtime.synthetic import SyntheticConfig

log = logging.getLogger(__name__)


def record(source_cfg: LeapConfig | ReplayConfig | SyntheticConfig, out: str | Path,
           duration_s: float | None = None, max_frames: int | None = None) -> dict:
    """Record until the source ends, `duration_s` of sensor time, `max_frames` frames, or Ctrl-C. Returns counts."""
    out = Path(out)
    counts = {"frames": 0, "no_hand": 0, "skipped": 0}
    first_t: int | None = None
    started = time.monotonic()
    with open_source(source_cfg) as source:
        header = recording.make_header(source.describe(), source.nominal_rate_hz)
        with recording.RecordingWriter(out, header) as writer:
            try:
                for s in source.samples():
                    first_t = s.time_us if first_t is None else first_t
                    if duration_s is not None and s.time_us - first_t > duration_s * 1e6:
                        break
                    if not writer.write(s):
                        counts["skipped"] += 1  # a timestamp that did not increase
                        continue
                    counts["frames"] += 1
                    counts["no_hand"] += not s.has_hand
                    if max_frames is not None and counts["frames"] >= max_frames:
                        break
            except KeyboardInterrupt:
                log.info("Interrupted: closing %s", out)
    counts["wall_s"] = round(time.monotonic() - started, 3)
    counts["drops"] = source.drops
    return counts
