"""Drawing primitives shared by every overlay: labels, markers, boxes and paths.

All functions draw in place on an RGB uint8 image (H, W, 3) at pixel coordinates
(u right, v down) and return the image.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

Color = tuple[int, int, int]
FONT = cv2.FONT_HERSHEY_SIMPLEX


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


def labelled_square(img: np.ndarray, uv, label: str, half: int = 7,
                    fill: Color = (230, 120, 20), scale: float = 0.4) -> np.ndarray:  # fmt: skip
    """A filled square marker with a text label (font `scale`) to its right, in the
    fill colour on a white halo."""
    u, v = _pt(uv)
    cv2.rectangle(img, (u - half, v - half), (u + half, v + half), fill, -1)
    cv2.rectangle(img, (u - half, v - half), (u + half, v + half), (0, 0, 0), 1)
    if label:
        (_, th), _ = cv2.getTextSize(label, FONT, scale, 1)
        at = (u + half + 3, v + th // 2)
        cv2.putText(img, label, at, FONT, scale, (255, 255, 255), 4, cv2.LINE_AA)
        cv2.putText(img, label, at, FONT, scale, fill, 2 if scale >= 0.6 else 1, cv2.LINE_AA)
    return img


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
