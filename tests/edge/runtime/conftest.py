"""Fixtures for the runtime tests: the tiny real ONNX model, and a short real sequence to replay."""

from __future__ import annotations

import numpy as np
import pytest

from edge import shrec


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory):
    from tests.edge.runtime.tinymodel import make_tiny_model

    return make_tiny_model(tmp_path_factory.mktemp("model") / "tiny.onnx")


@pytest.fixture(scope="session")
def sequence(tmp_path_factory):
    """A SHREC'21-format folder with one sequence: real sequence 1 when unpacked, else a smooth synthetic motion."""
    folder = tmp_path_factory.mktemp("shrec")
    try:
        frames = shrec.read_sequence(shrec.sequence_files(shrec.training_set())[1])[:600]
    except Exception:  # noqa: BLE001 - no data: the runtime does not care where the motion came from
        t = np.arange(600)[:, None, None] / 50.0
        rng = np.random.default_rng(1)
        frames = (rng.normal(size=(1, 20, 7)) * 0.05 + 0.02 * np.sin(2 * np.pi * 0.7 * t + np.arange(7))).astype(
            np.float32)
    shrec.write_sequence(folder / "sequences" / "1.txt", frames)
    return folder
