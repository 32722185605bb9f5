"""Paint fixtures for the colour-table tests: the built-in catalog files and synthetic paints."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.paint.synthetic import synthetic_paints

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
CATALOG_FILES = sorted((REPO / "paints").glob("*.json"))


@pytest.fixture(scope="session")
def synthetic():
    """The synthetic paints of tests/paint/synthetic.py, by id."""
    return synthetic_paints()


@pytest.fixture
def data_dir() -> Path:
    return DATA
