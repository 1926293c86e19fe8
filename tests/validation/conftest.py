"""The validation suite: real frames in ../shared/data; every test skips where that folder is absent."""

from pathlib import Path

import pytest

SHARED_REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "real"


@pytest.fixture
def real_data():
    if not SHARED_REAL.is_dir():
        pytest.skip(f"no real frames at {SHARED_REAL} (a fresh clone without ../shared)")
    return SHARED_REAL


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/validation" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.validation)
