"""Where the test assets are: ``../shared`` beside the checkout (CLEARCOAT_SHARED_DIR overrides).

The product never reads these; tests and benchmarks do, and skip with a clear message where the
folder is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("CLEARCOAT_SHARED_DIR", REPO.parent / "shared"))


def shared_path(*parts: str) -> Path:
    """Path under the shared folder; skips the calling test if it is missing."""
    path = SHARED_DIR.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared asset {path} is absent (set CLEARCOAT_SHARED_DIR to the shared folder)")
    return path
