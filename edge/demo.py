"""`make demo`: the most complete pipeline that exists, on the embedded defaults."""

from __future__ import annotations

import logging
from pathlib import Path

from edge import scoring, shrec

log = logging.getLogger(__name__)


def run(out: Path) -> int:
    """Score the training annotations as a submission through the official scorer (the foundation pipeline)."""
    try:
        folder = shrec.training_set()
    except Exception as e:  # noqa: BLE001 - the demo explains and carries on
        log.info("no SHREC'21 training set (%s); nothing to score", e)
        return 0
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    sub = out / "ground-truth-submission.txt"
    shrec.write_submission(sub, truth.sequences)
    report = scoring.score(shrec.read_submission(sub), truth)
    print(scoring.format_report(report))
    return 0
