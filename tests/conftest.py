"""Shared fixtures. Real files, real parts; the SHREC'21 training set is used where `make data` has unpacked it."""

from __future__ import annotations

import pytest

from edge import shrec


@pytest.fixture(scope="session")
def training_set():
    """The unpacked SHREC'21 training folder (`make data`); tests that need it skip, saying why, without it."""
    try:
        return shrec.training_set()
    except Exception as e:  # noqa: BLE001 - the reason is shown in the skip
        pytest.skip(f"SHREC'21 training set not unpacked ({e})")
