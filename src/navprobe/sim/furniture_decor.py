"""Builders of the decor and living-room pieces: plant, lamp, rug, piano, fireplace.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import (
    DARK,
    LEAF,
    LINEN,
    MASONRY,
    METAL,
    PIANO,
    POT,
    RUG,
    STONE,
    WHITE,
    WOOD,
    pick,
    scaled,
)
from navprobe.sim.furniture_parts import Builder, Part, box, cbox, ring_bars, slab
from navprobe.sim.scene import PATTERN_CARPET, PATTERN_TILES


def _plant(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Pot with a rim and soil, a stem and blocky foliage at several heights."""
    pot = pick(rng, POT)
    parts = [
        *slab(0.0, 0.0, 0.15, 0.15, 0.0, 0.30, pot),
        *ring_bars(0.17, 0.17, 0.28, 0.34, 0.035, scaled(pot, 0.9)),
        cbox(0.0, 0.0, 0.27, 0.27, 0.28, 0.32, (0.22, 0.15, 0.10)),
        cbox(0.0, 0.0, 0.04, 0.04, 0.32, 0.60, (0.36, 0.26, 0.16)),
    ]
    # Foliage blobs (x, z, size, y0, y1), metres, topping out at the model height.
    blobs = (
        (0.0, 0.0, 0.36, 0.55, 0.85),
        (-0.13, 0.06, 0.22, 0.45, 0.70),
        (0.14, -0.05, 0.22, 0.50, 0.78),
        (0.06, 0.13, 0.20, 0.62, 0.92),
        (-0.06, -0.12, 0.22, 0.70, 1.00),
        (0.0, 0.0, 0.20, 0.90, m.height),
    )
    for x, z, s, y0, y1 in blobs:
        parts.append(cbox(x, z, s, s, y0, y1, pick(rng, LEAF)))
    return parts


def _lamp(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Floor lamp: round base, pole and a two-tier shade."""
    h, r = m.height, m.width / 2
    metal, shade = pick(rng, METAL), pick(rng, (*LINEN, (0.86, 0.74, 0.52)))
    return [
        *slab(0.0, 0.0, 0.14, 0.14, 0.0, 0.03, metal),
        cbox(0.0, 0.0, 0.03, 0.03, 0.03, h - 0.30, metal),
        *slab(0.0, 0.0, r, r, h - 0.36, h - 0.08, shade),
        *slab(0.0, 0.0, r - 0.04, r - 0.04, h - 0.08, h, shade),
    ]


def _rug(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Flat carpet field inside a lower border."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    field, border = pick(rng, RUG), pick(rng, RUG + LINEN[:2])
    return [
        box(-hx, hx, 0.0, 0.8 * h, -hz, hz, scaled(border, 0.8)),
        box(-hx + 0.08, hx - 0.08, 0.0, h, -hz + 0.08, hz - 0.08, field, PATTERN_CARPET),
    ]


def _piano(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Upright piano: case, keybed with white keys and black keys, legs, pedals."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    case, brass = pick(rng, PIANO), METAL[2]
    kx, keys = hx - 0.07, 52  # keyboard half-width (metres) and white-key count (88 keys)
    kw, z0 = 2 * kx / keys, hz - 0.16  # white-key width, back of the keys
    parts = [
        box(-hx, hx, 0.0, h, -hz, 0.0, case),
        box(-kx, kx, 0.62, 0.72, 0.0, hz, case),
        box(-kx, kx, 0.72, 0.80, 0.0, z0, case),
        box(-kx, kx, 0.72, 0.745, z0, hz - 0.01, WHITE),
    ]
    for sx in (-1, 1):
        x0, x1 = sorted((sx * hx, sx * kx))
        parts.append(box(x0, x1, 0.62, 0.85, 0.0, hz, case))
        parts.append(box(x0 + 0.01, x1 - 0.01, 0.05, 0.62, hz - 0.06, hz, case))
        parts.append(box(x0, x1, 0.0, 0.05, 0.0, hz, case))
    for x in (-0.06, 0.0, 0.06):
        parts.append(box(x - 0.015, x + 0.015, 0.05, 0.07, 0.0, 0.08, brass))
    for i in range(keys - 1):
        if i % 7 in (0, 2, 3, 5, 6):  # keys start at A: sharps after A, C, D, F, G
            x = -kx + (i + 1) * kw
            parts.append(box(x - 0.3 * kw, x + 0.3 * kw, 0.745, 0.76, z0, hz - 0.08, DARK))
    return parts


def _fireplace(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Hearth, brick surround with a dark opening, logs and embers, mantel shelf."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    brick, stone, mantel = pick(rng, MASONRY), pick(rng, STONE), pick(rng, WOOD + STONE)
    ox, oy, zf = 0.38, 0.78, hz - 0.10  # opening half-width and top, surround front (metres)
    return [
        box(-hx, hx, 0.0, 0.05, -hz, hz, stone),
        box(-hx + 0.05, -ox, 0.05, h - 0.07, -hz, zf, brick, PATTERN_TILES),
        box(ox, hx - 0.05, 0.05, h - 0.07, -hz, zf, brick, PATTERN_TILES),
        box(-ox, ox, oy, h - 0.07, -hz, zf, brick, PATTERN_TILES),
        box(-ox, ox, 0.05, oy, -hz, -hz + 0.03, brick, PATTERN_TILES),
        box(-ox, ox, 0.05, oy, -hz + 0.03, -hz + 0.15, DARK),
        box(-0.22, 0.22, 0.05, 0.07, -0.07, 0.05, (0.95, 0.45, 0.10)),
        box(-0.25, 0.25, 0.07, 0.13, -0.06, 0.0, (0.36, 0.22, 0.12)),
        box(-0.20, 0.22, 0.07, 0.12, 0.01, 0.06, (0.42, 0.27, 0.15)),
        box(-hx, hx, h - 0.07, h, -hz, hz - 0.05, mantel),
    ]


DECOR_BUILDERS: dict[str, Builder] = {
    "plant": _plant,
    "lamp": _lamp,
    "rug": _rug,
    "piano": _piano,
    "fireplace": _fireplace,
}
