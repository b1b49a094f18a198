"""The boxes furniture models are made of, and the parts several models share: slabs,
legs, rings of bars, door and drawer fronts with handles, casework.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import Color
from navprobe.sim.scene import PATTERN_PLAIN

Vec3 = tuple[float, float, float]


class Part(NamedTuple):
    """One box of a model in its local frame (metres), with its colour and pattern."""

    lo: Vec3
    hi: Vec3
    color: Color
    pattern: int = PATTERN_PLAIN


PANEL = 0.02  # thickness of door/drawer fronts and of their handles, metres
_GAP = 0.004  # half the gap between neighbouring fronts, metres

# A band of a casework front: (y0, y1) metres, columns, rows, True for drawers.
Band = tuple[float, float, int, int, bool]
# A category's builder: the boxes of a model (local frame), colours drawn with the generator.
Builder = Callable[[FurnitureModel, np.random.Generator], list[Part]]


def box(
    x0: float,
    x1: float,
    y0: float,
    y1: float,
    z0: float,
    z1: float,
    color: Color,
    pattern: int = PATTERN_PLAIN,
) -> Part:
    """The box [x0, x1] x [y0, y1] x [z0, z1] of the local frame (metres)."""
    return Part((x0, y0, z0), (x1, y1, z1), color, pattern)


def cbox(
    cx: float,
    cz: float,
    sx: float,
    sz: float,
    y0: float,
    y1: float,
    color: Color,
    pattern: int = PATTERN_PLAIN,
) -> Part:
    """A box of footprint sx by sz centred on (cx, cz), spanning heights y0..y1 (metres)."""
    return box(cx - sx / 2, cx + sx / 2, y0, y1, cz - sz / 2, cz + sz / 2, color, pattern)


def slab(
    u: float, v: float, ru: float, rv: float, t0: float, t1: float, color: Color, axis: str = "y"
) -> list[Part]:
    """A rounded-looking slab of radii (ru, rv) around (u, v): two crossed boxes.

    axis "y": an upright prism, (u, v) = (x, z), t0..t1 heights. axis "z": a disc facing
    +z, (u, v) = (x, y), t0..t1 its z extent.
    """
    halves = ((ru, 0.7 * rv), (0.7 * ru, rv))
    if axis == "y":
        return [box(u - a, u + a, t0, t1, v - b, v + b, color) for a, b in halves]
    return [box(u - a, u + a, v - b, v + b, t0, t1, color) for a, b in halves]


def legs(hx: float, hz: float, y1: float, size: float, color: Color, cz: float = 0.0) -> list[Part]:
    """Four square legs of side `size` from the floor to y1 in the corners of
    [-hx, hx] x [cz - hz, cz + hz] (local metres)."""
    return [
        cbox(sx * (hx - size / 2), cz + sz * (hz - size / 2), size, size, 0.0, y1, color)
        for sx in (-1, 1)
        for sz in (-1, 1)
    ]


def ring_bars(
    hx: float, hz: float, y0: float, y1: float, t: float, color: Color, cz: float = 0.0
) -> list[Part]:
    """Four bars of thickness t framing [-hx, hx] x [cz - hz, cz + hz] (outer edge), y0..y1."""
    z0, z1 = cz - hz, cz + hz
    return [
        box(-hx, hx, y0, y1, z0, z0 + t, color),
        box(-hx, hx, y0, y1, z1 - t, z1, color),
        box(-hx, -hx + t, y0, y1, z0 + t, z1 - t, color),
        box(hx - t, hx, y0, y1, z0 + t, z1 - t, color),
    ]


def _front(
    x0: float, x1: float, y0: float, y1: float, zf: float, color: Color, knob: Color, handle: str
) -> list[Part]:
    """A door or drawer front on x0..x1, y0..y1, z in [zf, zf + PANEL], and its handle.

    `handle`: "h" a horizontal bar high on the front (drawers, oven doors), "l" / "r" a
    vertical bar by the left / right edge (doors). The handle stands in front of the panel.
    """
    zh = zf + PANEL
    if handle == "h":
        cx, y, half = (x0 + x1) / 2, y0 + 0.7 * (y1 - y0), min(0.12, 0.25 * (x1 - x0))
        bar = box(cx - half, cx + half, y - 0.01, y + 0.01, zh, zh + PANEL, knob)
    else:
        x = x1 - 0.04 if handle == "r" else x0 + 0.04
        y, half = (y0 + y1) / 2, min(0.25, 0.25 * (y1 - y0))
        bar = box(x - 0.01, x + 0.01, y - half, y + half, zh, zh + PANEL, knob)
    return [box(x0, x1, y0, y1, zf, zh, color), bar]


def casework(
    x0: float, x1: float, z0: float, z1: float, bands: Sequence[Band], color: Color, knob: Color
) -> list[Part]:
    """A carcass over x0..x1 from its back z0 to its handles at z1 (local metres).

    Its front is split into `bands` (bottom to top) of drawers or of doors whose handles
    meet in the middle.
    """
    zf = z1 - 2 * PANEL
    parts = [box(x0, x1, bands[0][0], bands[-1][1], z0, zf, color)]
    for b0, b1, cols, rows, drawers in bands:
        cw, rh = (x1 - x0 - 0.02) / cols, (b1 - b0) / rows
        for c in range(cols):
            fx0 = x0 + 0.01 + c * cw
            for r in range(rows):
                fy0 = b0 + r * rh
                handle = "h" if drawers else "rl"[c % 2]
                cell = (fx0 + _GAP, fx0 + cw - _GAP, fy0 + _GAP, fy0 + rh - _GAP)
                parts += _front(*cell, zf, color, knob, handle)
    return parts
