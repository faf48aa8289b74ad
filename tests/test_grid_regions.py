"""``fleet.grid``'s connected regions and distance transform (numba kernels, so that no process imports
scipy.ndimage to start) give exactly what ``scipy.ndimage`` gives, on every shipped and shared map and on
random masks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.ndimage

from fleet.grid import distance_transform_m, label_regions
from fleet.maps import load_map

ROOT = Path(__file__).resolve().parents[1]
MAPS = sorted((ROOT / "configs" / "maps").glob("*.yaml")) + sorted(
    (ROOT.parent / "shared" / "maps").glob("*.yaml")
)
FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
EIGHT = np.ones((3, 3), dtype=bool)


def masks() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = [rng.random((40, 57)) < p for p in (0.1, 0.4, 0.6, 0.9)]
    out += [np.zeros((5, 6), bool), np.ones((5, 6), bool), np.eye(9, dtype=bool), np.ones((1, 7), bool)]
    return out


def scipy_edt_m(blocked: np.ndarray, cell_m: float) -> np.ndarray:
    padded = np.pad(~blocked, 1, mode="constant", constant_values=False)
    return scipy.ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * cell_m


def assert_regions_equal_scipys(mask: np.ndarray) -> None:
    for eight, structure in ((False, FOUR), (True, EIGHT)):
        mine, n = label_regions(mask, eight=eight)
        theirs, m = scipy.ndimage.label(mask, structure=structure)
        assert n == m
        np.testing.assert_array_equal(mine, theirs)


def test_there_are_maps_to_check():
    assert len(MAPS) >= 6, MAPS


@pytest.mark.parametrize("path", MAPS, ids=lambda p: p.stem)
def test_regions_and_distances_equal_scipys_on_a_real_map(path):
    blocked = load_map(path).grid.blocked
    for mask in (~blocked, blocked):
        assert_regions_equal_scipys(mask)
    np.testing.assert_array_equal(distance_transform_m(blocked, 0.05), scipy_edt_m(blocked, 0.05))


@pytest.mark.parametrize("k", range(8))
def test_regions_and_distances_equal_scipys_on_random_masks(k):
    mask = masks()[k]
    assert_regions_equal_scipys(mask)
    np.testing.assert_array_equal(distance_transform_m(mask, 0.15), scipy_edt_m(mask, 0.15))


def test_a_worked_example():
    # two 4-regions that touch at a corner are one 8-region; numbered in row-major order
    mask = np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 0, 0]], dtype=bool)
    labels, n = label_regions(mask)
    assert n == 3 and labels.tolist() == [[1, 0, 0, 2], [0, 3, 0, 2], [0, 0, 0, 0]]
    labels, n = label_regions(mask, eight=True)
    assert n == 2 and labels.tolist() == [[1, 0, 0, 2], [0, 1, 0, 2], [0, 0, 0, 0]]
    # one blocked cell in a 3 x 3 free grid, 1 m cells: the outside counts as blocked too
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 0] = True
    d = distance_transform_m(blocked, 1.0)
    assert d[0, 0] == 0.0 and d[1, 1] == pytest.approx(2**0.5) and d[2, 2] == 1.0 and d[0, 1] == 1.0


def test_label_regions_rejects_a_3d_mask():
    with pytest.raises(ValueError, match="2-D"):
        label_regions(np.zeros((2, 2, 2), bool))
