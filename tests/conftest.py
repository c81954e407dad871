"""Shared fixtures: the reference data folder, Qt offscreen, temporary outputs; the
helpers of tests/model_fixtures.py importable."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
# The test modules' helpers (model_fixtures.py) are imported by name: pytest's importlib
# mode puts no folder on sys.path, and the repository root must stay off it (its io/
# folder would shadow the standard io).
sys.path.insert(0, str(Path(__file__).resolve().parent))

REPO = Path(__file__).resolve().parent.parent
REFERENCE = Path(os.environ.get("MUSCLEMOTION_REFERENCE", REPO.parent / "shared" / "reference"))


@pytest.fixture(scope="session")
def reference() -> Path:
    """The ``../shared/reference`` folder; skips the test where it is absent."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE} (set MUSCLEMOTION_REFERENCE)")
    return REFERENCE
