"""Shared fixtures: paths to the real recordings in ../shared and a scratch folder."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "real-recordings"


@pytest.fixture(scope="session")
def real_dir() -> Path:
    """Folder of real public mocap files (see ../shared/real-recordings/SOURCES.md)."""
    if not REAL.is_dir():
        pytest.skip(f"real recordings not found at {REAL}")
    return REAL
