"""An episode as a video: the decision's 4 views beside its BEV, one frame per decision
(held for a second) and one per stored move frame.

Written as MP4 with OpenCV's MPEG-4 Part 2 encoder (`mp4v`; H.264 is not in the
OpenCV wheels, so browsers do not play it inline, video players do), or as an
animated GIF with Pillow when OpenCV cannot open an MP4 writer.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from navprobe.drawing.frames import tile
from navprobe.drawing.marks import caption

FRAME_W, FRAME_H = 1280, 480
VIEWS_W = 852  # the 2x2 views on the left; the BEV fills the rest
FPS = 4
DECISION_S, MOVE_S = 1.0, 0.25
GIF_SCALE = 0.5


def _fit(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """`image` scaled to fit (width, height), centred on a dark background."""
    h, w = image.shape[:2]
    scale = min(width / w, height / h)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    out = np.full((height, width, 3), 30, np.uint8)
    y, x = (height - size[1]) // 2, (width - size[0]) // 2
    out[y : y + size[1], x : x + size[0]] = small
    return out


def compose(left: list[np.ndarray], bev: np.ndarray | None, text: str) -> np.ndarray:
    """One video frame: the views (2x2) or a single move frame, the BEV and a caption."""
    views = tile(left, cols=2) if len(left) > 1 else left[0]
    frame = np.full((FRAME_H, FRAME_W, 3), 30, np.uint8)
    frame[:, :VIEWS_W] = _fit(views, VIEWS_W, FRAME_H)
    if bev is not None:
        frame[:, VIEWS_W:] = _fit(bev, FRAME_W - VIEWS_W, FRAME_H)
    return caption(frame, text)


class EpisodeVideo:
    """Frames appended in order, written by `close()` (MP4, else GIF)."""

    def __init__(self, stem: Path):
        self.path = stem.with_suffix(".mp4")
        self._mp4 = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), FPS,
                                    (FRAME_W, FRAME_H))  # fmt: skip
        self._gif: list[tuple[Image.Image, int]] = []
        if not self._mp4.isOpened():
            self.path = stem.with_suffix(".gif")

    def add(self, frame: np.ndarray, seconds: float) -> None:
        if self._mp4.isOpened():
            for _ in range(max(1, round(seconds * FPS))):
                self._mp4.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            return
        size = (round(FRAME_W * GIF_SCALE), round(FRAME_H * GIF_SCALE))
        self._gif.append((Image.fromarray(frame).resize(size), round(seconds * 1000)))

    def close(self) -> Path:
        if self._mp4.isOpened():
            self._mp4.release()
        elif self._gif:
            first, *rest = (im for im, _ in self._gif)
            first.save(self.path, save_all=True, append_images=rest, loop=0,
                       duration=[ms for _, ms in self._gif])  # fmt: skip
        return self.path
