"""Shared test fixtures: paths to the project and to the real floorplans in ../shared/maps."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_MAPS = ROOT.parent / "shared" / "maps"
CONFIGS = ROOT / "configs"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def shared_maps() -> Path:
    if not SHARED_MAPS.is_dir():
        pytest.fail(
            f"the real floorplans are missing: expected {SHARED_MAPS} (../shared beside the checkout)"
        )
    return SHARED_MAPS
