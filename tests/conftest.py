"""Shared fixtures: where the real broadcast material lives, if it is here at all."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def real_dir() -> Path | None:
    """`../shared/real` beside the checkout, or $COURTNAV_REAL_DIR; None where absent."""
    env = os.environ.get("COURTNAV_REAL_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[2] / "shared" / "real")
    for path in candidates:
        if path.is_dir():
            return path
    return None


@pytest.fixture
def real() -> Path:
    path = real_dir()
    if path is None:
        pytest.skip("real broadcast material absent (../shared/real or $COURTNAV_REAL_DIR)")
    return path
