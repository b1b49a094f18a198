"""Builders of the tables: plain, dining, coffee table and desk.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import (
    BOOK,
    CASE,
    FABRIC,
    LINEN,
    METAL,
    WHITE,
    WOOD,
    Color,
    pick,
    scaled,
)
from navprobe.sim.furniture_parts import Builder, Part, box, casework, cbox, legs, ring_bars, slab
from navprobe.sim.scene import PATTERN_PLANKS, PATTERN_STRIPES


def _table(hx: float, hz: float, top_y: float, thick: float, leg: float, wood: Color) -> list[Part]:
    """A planked top ending at top_y, an apron below it and four legs 3 cm in from the edges."""
    under = top_y - thick
    return [
        box(-hx, hx, under, top_y, -hz, hz, wood, PATTERN_PLANKS),
        *ring_bars(hx - 0.035, hz - 0.035, under - 0.08, under, 0.02, scaled(wood, 0.85)),
        *legs(hx - 0.03, hz - 0.03, under, leg, wood),
    ]


def _plain_table(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Planked top, apron and four legs."""
    return _table(m.width / 2, m.depth / 2, m.height, 0.03, 0.05, pick(rng, CASE))


def _dining_table(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Large table laid with a striped runner, four place mats and plates."""
    hx, hz, top = m.width / 2, m.depth / 2, m.height - 0.01
    wood, runner, mat = pick(rng, WOOD), pick(rng, FABRIC), pick(rng, LINEN)
    parts = [
        *_table(hx, hz, top, 0.04, 0.07, wood),
        box(-hx + 0.1, hx - 0.1, top, top + 0.003, -0.15, 0.15, runner, PATTERN_STRIPES),
    ]
    for x in (-0.4, 0.4):
        for side in (-1, 1):
            z = side * (hz - 0.17)
            parts.append(cbox(x, z, 0.40, 0.24, top, top + 0.003, scaled(mat, 0.85)))
            parts += slab(x, z, 0.10, 0.10, top + 0.003, m.height, WHITE)
    return parts


def _coffee_table(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Low table with a lower shelf and a magazine on top."""
    hx, hz, top = m.width / 2, m.depth / 2, m.height - 0.01
    wood = pick(rng, WOOD)
    return [
        *_table(hx, hz, top, 0.04, 0.05, wood),
        box(-hx + 0.08, hx - 0.08, 0.10, 0.12, -hz + 0.08, hz - 0.08, wood, PATTERN_PLANKS),
        box(0.12, 0.40, top, m.height, -0.06, 0.15, pick(rng, BOOK)),
    ]


def _desk(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Table with a hanging two-drawer pedestal on the right and a back panel."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    under = h - 0.03
    return [
        *_table(hx, hz, h, 0.03, 0.05, wood),
        *casework(
            hx - 0.48, hx - 0.08, -hz + 0.06, hz - 0.06, [(0.40, under, 1, 2, True)], wood, knob
        ),
        box(-hx + 0.08, hx - 0.48, 0.35, under, -hz + 0.03, -hz + 0.05, scaled(wood, 0.9)),
    ]


TABLE_BUILDERS: dict[str, Builder] = {
    "table": _plain_table,
    "dining_table": _dining_table,
    "desk": _desk,
    "coffee_table": _coffee_table,
}
