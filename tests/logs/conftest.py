"""Fixtures of the log-layer tests."""

from __future__ import annotations

from pathlib import Path

import pytest

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """``../shared/real``; tests using it are skipped with a reason when it is absent."""
    if not REAL.is_dir():
        pytest.skip(f"real recordings not found at {REAL} (shared/real is not beside the repo)")
    return REAL
