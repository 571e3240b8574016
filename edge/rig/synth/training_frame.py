"""The training frame's facts that edge.frames states, measured on the SHREC'21 training set: the heading of the
operator's right (from the LEFT and RIGHT swipes) and the hands' chirality.

    python -m edge.rig.synth.training_frame --data data/training_set
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from edge import frames, shrec


def _swipe_heading_deg(folder) -> tuple[float, float, int]:
    """Heading (deg) of the operator's right in the training x-z plane from the LEFT and RIGHT swipes, its spread,
    and how many swipes it comes from."""
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    dirs = []
    for sid, path in shrec.sequence_files(folder).items():
        palm = shrec.read_sequence(path)[:, 0, :3].astype(np.float64)
        for iv in truth.sequences.get(sid, ()):
            if iv.label in ("LEFT", "RIGHT"):
                d = (palm[iv.end - 1] - palm[iv.start - 1])[[0, 2]]
                dirs.append((d if iv.label == "RIGHT" else -d) / np.linalg.norm(d))
    headings = np.degrees([math.atan2(d[1], d[0]) for d in dirs])
    mean = np.mean(dirs, axis=0)
    return math.degrees(math.atan2(mean[1], mean[0])), float(np.std(headings)), len(dirs)


def main() -> None:
    ap = argparse.ArgumentParser(description="Measure the training frame's facts on the SHREC'21 training set.")
    ap.add_argument("--data", default=None, help="the training folder (default: data/training_set)")
    folder = shrec.training_set(ap.parse_args().data)
    heading, sd, n = _swipe_heading_deg(folder)
    signs = np.concatenate([frames.chirality(shrec.read_sequence(p)) for p in shrec.sequence_files(folder).values()])
    print(f"operator right: heading {heading:.1f} deg from +x toward +z (sd {sd:.1f}, {n} swipes); "
          f"using {frames.TRAINING_RIGHT_HEADING_DEG}")
    print(f"chirality: -1 in {np.mean(signs < 0):.1%} of {len(signs)} frames, +1 in {np.mean(signs > 0):.1%}")


if __name__ == "__main__":
    main()
