"""Landmark detectors. The sensor detector reads the camera's segmentation channel.

`SensorDetector` stands in for an open-vocabulary detector on the built-in
simulator: it sees only pixels of the current view (never anything off-screen), and
adds realistic imperfections: small or distant objects are missed, some detections
are dropped at random, scores vary, and occasional false positives appear. Every
detection's world position comes from its depth pixels and the camera pose.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from navprobe.core.observation import Detection, View
from navprobe.perception.projection import box_mask, near_pixels, pixels_position, region_position


class Detector(Protocol):
    def detect(self, view: View, view_index: int = 0) -> list[Detection]: ...


def category_names(categories: Sequence[str]) -> tuple[str, ...]:
    """Distinct, stripped, lower-case category names, in their first order."""
    return tuple(dict.fromkeys(c.strip().lower() for c in categories if c.strip()))


class SensorDetector:
    """Detections of `categories` from a view's segmentation, with noise.

    `min_area` is the smallest object, as a share of the image's pixels; `threshold`
    the minimum score kept (the paper's YOLO-World threshold is 0.6).
    """

    def __init__(self, categories: Sequence[str], threshold: float = 0.6,
                 min_area: float = 0.002, miss_rate: float = 0.1,
                 false_positive_rate: float = 0.03, seed: int = 0):  # fmt: skip
        self.categories = category_names(categories)
        self.threshold, self.min_area = threshold, min_area
        self.miss_rate, self.fp_rate, self.seed = miss_rate, false_positive_rate, seed
        self._calls = 0

    def detect(self, view: View, view_index: int = 0) -> list[Detection]:
        if not self.categories:
            return []
        if view.segmentation is None or view.segment_names is None:
            raise ValueError("the sensor detector needs views with a segmentation channel")
        self._calls += 1
        rng = np.random.default_rng(
            [self.seed, self._calls, zlib.crc32(view.rgb[::64, ::64].tobytes())]
        )
        out = []
        wanted = [(i, n) for i, n in sorted(view.segment_names.items()) if n in self.categories]
        pixels = instance_pixels(view.segmentation, [i for i, _ in wanted])
        for iid, name in wanted:
            det = self._detect_one(view, view_index, pixels[iid], name, rng)
            if det is not None:
                out.append(det)
        if rng.uniform() < self.fp_rate:
            out.extend(self._false_positive(view, view_index, rng))
        return [d for d in out if d.score >= self.threshold]

    def _detect_one(self, view: View, k: int, pixels: tuple[np.ndarray, np.ndarray], name: str,
                    rng) -> Detection | None:  # fmt: skip
        """The detection of an instance whose `pixels` are (rows, columns) in row-major
        order."""
        vs, us = pixels
        area = len(vs) / view.segmentation.size
        if area < self.min_area or rng.uniform() < self.miss_rate:
            return None
        seen = near_pixels(view, (vs, us))
        position = pixels_position(view, vs[seen], us[seen])
        if position is None:
            return None
        box = (int(us.min()), int(vs.min()), int(us.max()) + 1, int(vs.max()) + 1)
        size = min(1.0, area / 0.03)
        score = float(np.clip(0.55 + 0.4 * size + rng.normal(0.0, 0.06), 0.0, 0.99))
        return Detection(name, round(score, 3), box, position, k)

    def _false_positive(self, view: View, k: int, rng) -> list[Detection]:
        """A wrong label on a random patch of the view, at a plausible score."""
        w, h = view.size
        u0, v0 = int(rng.integers(0, w * 3 // 4)), int(rng.integers(h // 4, h * 3 // 4))
        box = (u0, v0, u0 + w // 8, v0 + h // 6)
        position = region_position(view, box_mask(view, box))
        if position is None:
            return []
        name = str(rng.choice(self.categories))
        return [Detection(name, round(float(rng.uniform(0.5, 0.75)), 3), box, position, k)]


def instance_pixels(segmentation: np.ndarray,
                    ids: Sequence[int]) -> dict[int, tuple[np.ndarray, np.ndarray]]:  # fmt: skip
    """Each id's pixels in an instance image: `np.nonzero(segmentation == id)` (rows,
    columns, row-major) for every id at once, in one pass over the image."""
    if not ids:
        return {}
    ids = np.asarray(ids)
    lo, hi = int(ids.min()), int(ids.max())
    inside = (segmentation >= lo) & (segmentation <= hi)
    lut = np.zeros(hi - lo + 1, bool)
    lut[ids - lo] = True
    flat = np.flatnonzero(inside)
    flat = flat[lut[segmentation.ravel()[flat] - lo]]
    found = segmentation.ravel()[flat]
    order = np.argsort(found, kind="stable")  # each id's pixels keep their row-major order
    flat, found = flat[order], found[order]
    bounds = np.searchsorted(found, np.stack([ids, ids + 1]))
    w = segmentation.shape[1]
    return {int(i): np.divmod(flat[a:b], w) for i, a, b in zip(ids, *bounds, strict=True)}
