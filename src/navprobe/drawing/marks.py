"""Drawing primitives shared by every overlay: labels, markers, boxes and paths.

All functions draw in place on an RGB uint8 image (H, W, 3) at pixel coordinates
(u right, v down) and return the image.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

Color = tuple[int, int, int]
Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 pixels
FONT = cv2.FONT_HERSHEY_SIMPLEX
HALO = 2  # pixels the white halo of a label reaches beyond its text
# where a square's label goes, by preference
SIDES = (
    "right",
    "left",
    "below",
    "above",
    "below right",
    "above right",
    "below left",
    "above left",
)


@dataclass(frozen=True)
class SquareMark:
    """A square marker at pixel `uv` with its text label, in colour `fill`."""

    uv: Sequence[float]
    label: str
    fill: Color


def _pt(uv: Sequence[float]) -> tuple[int, int]:
    return round(float(uv[0])), round(float(uv[1]))


def _text_centered(img: np.ndarray, text: str, uv, scale: float, color: Color) -> None:
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, 2)
    u, v = _pt(uv)
    cv2.putText(img, text, (u - tw // 2, v + th // 2), FONT, scale, color, 2, cv2.LINE_AA)


def numbered_circle(
    img: np.ndarray, uv, label: str | int, radius: int = 14,
    fill: Color = (255, 255, 255), ink: Color = (0, 0, 0),
) -> np.ndarray:  # fmt: skip
    """A filled circle with a black outline and its label centred inside."""
    cv2.circle(img, _pt(uv), radius, fill, -1, cv2.LINE_AA)
    cv2.circle(img, _pt(uv), radius, ink, 2, cv2.LINE_AA)
    _text_centered(img, str(label), uv, radius / 26.0, ink)
    return img


def circle_rect(uv: Sequence[float], radius: int) -> Rect:
    """The pixel rectangle a circle of `radius` at `uv` covers."""
    u, v = _pt(uv)
    return u - radius, v - radius, u + radius, v + radius


def labelled_square(img: np.ndarray, uv, label: str, half: int = 7,
                    fill: Color = (230, 120, 20), scale: float = 0.4) -> np.ndarray:  # fmt: skip
    """A filled square marker with a text label (font `scale`) to its right, in the
    fill colour on a white halo."""
    _square(img, _pt(uv), half, fill)
    if label:
        _label(img, label, _label_at(_pt(uv), label, half, scale, "right")[0], scale, fill)
    return img


def labelled_squares(img: np.ndarray, marks: Sequence[SquareMark], half: int = 7,
                     scale: float = 0.4, avoid: Sequence[Rect] = ()) -> list[Rect]:  # fmt: skip
    """Square markers drawn in order (a later one on top), then their labels, the top
    one's first: each on the first side of its square (`SIDES`) where it covers no
    square, no label placed before it, nothing in `avoid` and stays in the image; where
    every side covers something, the side that covers least. The label rectangles."""
    squares = [(u - half, v - half, u + half, v + half) for u, v in (_pt(m.uv) for m in marks)]
    for m in marks:
        _square(img, _pt(m.uv), half, m.fill)
    taken, placed = [*squares, *avoid], []
    h, w = img.shape[:2]
    for k in reversed(range(len(marks))):
        m = marks[k]
        if not m.label:
            continue
        options = [_label_at(_pt(m.uv), m.label, half, scale, side) for side in SIDES]
        others = [r for j, r in enumerate(taken) if j != k]
        at, rect = min(options, key=lambda o: _covered(o[1], others) + _outside(o[1], w, h))
        _label(img, m.label, at, scale, m.fill)
        taken.append(rect)
        placed.append(rect)
    return placed


def _square(img: np.ndarray, uv: tuple[int, int], half: int, fill: Color) -> None:
    u, v = uv
    cv2.rectangle(img, (u - half, v - half), (u + half, v + half), fill, -1)
    cv2.rectangle(img, (u - half, v - half), (u + half, v + half), (0, 0, 0), 1)


def _label_at(uv: tuple[int, int], label: str, half: int, scale: float,
              side: str) -> tuple[tuple[int, int], Rect]:  # fmt: skip
    """Where a square's label starts (its text origin) on `side`, and its rectangle."""
    (tw, th), base = cv2.getTextSize(label, FONT, scale, 1)
    u, v = uv
    x = {"right": u + half + 3, "left": u - half - 3 - tw}.get(side.split()[-1], u - tw // 2)
    y = {"below": v + half + 3 + th, "above": v - half - 3 - base}.get(side.split()[0], v + th // 2)
    at = (x, y)
    return at, (x - HALO, y - th - HALO, x + tw + HALO, y + base + HALO)


def _label(img: np.ndarray, label: str, at: tuple[int, int], scale: float, fill: Color) -> None:
    cv2.putText(img, label, at, FONT, scale, (255, 255, 255), 4, cv2.LINE_AA)
    cv2.putText(img, label, at, FONT, scale, fill, 2 if scale >= 0.6 else 1, cv2.LINE_AA)


def _covered(rect: Rect, others: Sequence[Rect]) -> int:
    """Pixels of `rect` that `others` cover (counted once per other)."""
    x0, y0, x1, y1 = rect
    return sum(max(0, min(x1, b[2]) - max(x0, b[0])) * max(0, min(y1, b[3]) - max(y0, b[1]))
               for b in others)  # fmt: skip


def _outside(rect: Rect, w: int, h: int) -> int:
    """Pixels of `rect` outside a w x h image."""
    x0, y0, x1, y1 = rect
    inside = max(0, min(x1, w) - max(x0, 0)) * max(0, min(y1, h) - max(y0, 0))
    return (x1 - x0) * (y1 - y0) - inside


def labelled_box(img: np.ndarray, box: Sequence[int], label: str,
                 color: Color = (255, 200, 0), scale: float = 0.5) -> np.ndarray:  # fmt: skip
    """A rectangle (x0, y0, x1, y1) with a label (font `scale`) on a filled tab above it."""
    x0, y0, x1, y1 = (int(v) for v in box)
    cv2.rectangle(img, (x0, y0), (x1, y1), color, 2)
    weight = _weight(scale)
    (tw, th), _ = cv2.getTextSize(label, FONT, scale, weight)
    top = max(y0 - th - 6, 0)
    cv2.rectangle(img, (x0, top), (x0 + tw + 6, top + th + 6), color, -1)
    cv2.putText(img, label, (x0 + 3, top + th + 2), FONT, scale, (0, 0, 0), weight, cv2.LINE_AA)
    return img


def polyline(img: np.ndarray, points: Sequence[Sequence[float]], color: Color,
             thickness: int = 3, arrow: bool = False) -> np.ndarray:  # fmt: skip
    """A polyline through pixel points; with `arrow`, an arrow head on the last segment."""
    pts = np.asarray([_pt(p) for p in points], np.int32)
    if len(pts) >= 2:
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, color, thickness, cv2.LINE_AA)
        if arrow:
            cv2.arrowedLine(img, tuple(pts[-2]), tuple(pts[-1]), color, thickness, cv2.LINE_AA,
                            tipLength=0.5)  # fmt: skip
    return img


def caption(img: np.ndarray, text: str, color: Color = (255, 255, 255),
            scale: float = 0.6) -> np.ndarray:  # fmt: skip
    """A caption (font `scale`) on a dark band at the image's top-left corner."""
    weight = _weight(scale)
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, weight)
    cv2.rectangle(img, (0, 0), (tw + 10, th + 10), (0, 0, 0), -1)
    cv2.putText(img, text, (5, th + 5), FONT, scale, color, weight, cv2.LINE_AA)
    return img


def caption_height(scale: float) -> int:
    """The rows `caption` covers at font `scale`."""
    return cv2.getTextSize("Ag", FONT, scale, _weight(scale))[0][1] + 10


def _weight(scale: float) -> int:
    """Stroke thickness of text at font `scale`: 1 up to the small default sizes, 2 from
    the legible label size (0.7, about 15 px tall) up."""
    return 1 if scale < 0.65 else 2
