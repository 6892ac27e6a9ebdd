"""Shared fixtures. Third-party data lives in ../shared/data beside the repository
(never copied in); tests that need it skip cleanly when it is absent."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# the shared helpers (tests/helpers) import as ``helpers`` whatever pytest's import mode
if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent")
    return SHARED_DATA


def shared_file(*parts: str) -> Path:
    """Path of a file under ../shared/data, or skip the test when it is missing."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return path
