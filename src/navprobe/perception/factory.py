"""Choosing the landmark detector: `sensor` (the built-in simulator's segmentation) or
`yolo-world` (the paper's open-vocabulary detector, for real cameras and Habitat).

The agent makes its detector at step 0, once it has chosen the landmark categories, so
what is chosen here is a factory `categories -> Detector`.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from navprobe.core.observation import View
from navprobe.perception.detector import Detector, SensorDetector

DETECTORS = ("sensor", "yolo-world")
NO_SEGMENTATION = (
    "the world sends no segmentation, which --detector sensor reads: use --detector "
    "yolo-world --yolo-weights FILE (on Habitat, --detector sensor works on scenes with "
    "semantic annotations, served without --no-semantic)"
)


@dataclass(frozen=True)
class DetectorFactory:
    """Makes detector `name` for the landmark categories the agent chose at step 0;
    `needs_segmentation` when the detector reads the world's segmentation, not images."""

    name: str
    make: Callable[[Sequence[str]], Detector]
    needs_segmentation: bool = False

    def __call__(self, categories: Sequence[str]) -> Detector:
        return self.make(categories)

    def refusal(self, view: View) -> str | None:
        """Why this detector cannot work in the world that sent `view` (one line), or None."""
        if self.needs_segmentation and (view.segmentation is None or view.segment_names is None):
            return NO_SEGMENTATION
        return None


def check_detector(name: str, weights: Path | None) -> None:
    """ValueError (one line) unless detector `name` can be made here."""
    if name not in DETECTORS:
        raise ValueError(f"--detector must be one of {', '.join(DETECTORS)}, got {name!r}")
    if name == "sensor":
        return
    from navprobe.perception.yolo_world import INSTALL

    if weights is None:
        raise ValueError("--detector yolo-world needs --yolo-weights FILE (a YOLO-World .pt file)")
    if not Path(weights).is_file():
        raise ValueError(f"--yolo-weights {weights}: no such file (download a YOLO-World .pt)")
    if importlib.util.find_spec("ultralytics") is None:
        raise ValueError(f"--detector yolo-world needs ultralytics: {INSTALL}")


def detector_factory(name: str, threshold: float, seed: int,
                     weights: Path | None = None) -> DetectorFactory:  # fmt: skip
    """The factory of detector `name` (see `check_detector`); `threshold` is the minimum
    score kept and `seed` drives the sensor detector's noise."""
    check_detector(name, weights)
    if name == "sensor":
        return DetectorFactory(name, lambda c: SensorDetector(c, threshold, seed=seed), True)
    from navprobe.perception.yolo_world import YoloWorldDetector

    return DetectorFactory(name, lambda c: YoloWorldDetector(c, weights, threshold))
