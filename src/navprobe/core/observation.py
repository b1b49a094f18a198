"""What the agent perceives: camera views, detections, observations and move results.

Everything here is robot-legal: images, depth, camera intrinsics and pose (from the
agent's own odometry), detector output. World frame: Habitat's (y up, metres).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navprobe.core.geometry import Pose

DIRECTIONS = ("front", "left", "back", "right")  # panorama views at yaw +0/90/180/270 deg


@dataclass(frozen=True, eq=False)
class View:
    """One RGB-D camera view, images top row first.

    `rgb` (H, W, 3) uint8; `depth` (H, W) float32 metric z-depth, metres, clipped to
    [min_depth, max_depth]; `intrinsics` 3x3 pinhole matrix; `cam_to_world` 4x4
    (OpenGL camera frame: x right, y up, looking along -z); `heading` radians of this
    view relative to the panorama's front (0 front, pi/2 left, pi back, -pi/2 right).
    `segmentation` and `segment_names` (instance id per pixel, and the category of
    each id present in the view) exist only for camera-based detectors such as the
    simulator's sensor detector; nothing else may read them.
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    cam_to_world: np.ndarray
    heading: float = 0.0
    min_depth: float = 0.1
    max_depth: float = 5.0
    segmentation: np.ndarray | None = field(default=None, repr=False)
    segment_names: dict[int, str] | None = field(default=None, repr=False)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.rgb.shape[1]), int(self.rgb.shape[0])

    @property
    def position(self) -> np.ndarray:
        """Camera centre in the world, metres."""
        return self.cam_to_world[:3, 3].copy()


@dataclass(frozen=True)
class Detection:
    """A detected object in one view: pixel box (x0, y0, x1, y1), score in [0, 1], and
    its estimated world position (metres) from depth."""

    category: str
    score: float
    box: tuple[int, int, int, int]
    position: tuple[float, float, float]
    view: int = 0  # index of the view in its panorama


@dataclass(frozen=True)
class Observation:
    """The agent's pose (odometry, base on the floor) and the view it currently sees."""

    pose: Pose
    view: View
    actions_used: int = 0


@dataclass(frozen=True)
class MoveFrame:
    """An intermediate frame recorded while moving: the RGB image and the pose."""

    rgb: np.ndarray
    pose: Pose


@dataclass(frozen=True)
class MoveOutcome:
    """Result of `Environment.move_to`.

    `path` holds the agent poses after every action (start excluded); `frames` every
    `frame_every`-th intermediate RGB frame; `reached` whether the controller got
    within its stop radius; `truncated` whether the episode's action budget ran out.
    """

    path: list[Pose]
    frames: list[MoveFrame]
    actions: int
    reached: bool
    truncated: bool = False
