"""The map's medial axis is scikit-image's, with its tables built once."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from skimage.morphology import medial_axis as skimage_medial_axis

from navprobe.mapping.skeleton import medial_axis


@pytest.mark.parametrize("seed", range(12))
def test_medial_axis_is_skimages(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(3, 120, 2))
    image = rng.random((h, w)) < rng.uniform(0.3, 0.9)
    image = ndimage.binary_opening(image, iterations=int(rng.integers(0, 3)))
    want, want_dist = skimage_medial_axis(image, return_distance=True, rng=0)
    got, got_dist = medial_axis(image, 0)
    assert got.dtype == want.dtype and np.array_equal(got, want)
    assert np.array_equal(got_dist, want_dist)


def test_medial_axis_of_a_corridor_is_its_centre_line() -> None:
    image = np.zeros((9, 30), bool)
    image[2:7, 1:29] = True
    skel, dist = medial_axis(image, 0)
    assert skel[4, 3:27].all() and not skel[[2, 3, 5, 6], 4:26].any()
    assert dist[4, 10] == 3.0
