"""Shared fixtures.

The real motion-capture clips live outside the project, in ``../shared/mocap``
(they may not be redistributed with it).  Tests that need them skip with a clear
message when the folder is absent, except under CI (``CI=true``), where a
missing folder is a failure: CI is where we promise they were exercised.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SHARED_MOCAP = PROJECT_ROOT.parent / "shared" / "mocap"


def _under_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


@pytest.fixture(scope="session")
def shared_mocap_dir() -> Path:
    """The folder of CMU clips, ``../shared/mocap``; skip (or fail under CI) when absent."""
    needed = ["cmu_94_05_indian_dance_30fps.bvh", "cmu_05.asf", "cmu_05_02.amc"]
    missing = [name for name in needed if not (SHARED_MOCAP / name).is_file()]
    if missing:
        message = f"shared motion capture not found: {SHARED_MOCAP} lacks {', '.join(missing)}"
        if _under_ci():
            pytest.fail(message + " (CI=true, so this is a failure, not a skip)")
        pytest.skip(message)
    return SHARED_MOCAP
