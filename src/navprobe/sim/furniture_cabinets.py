"""Builders of the storage casework: TV cabinet, nightstand, dresser, cabinet,
wardrobe and bookshelf.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import BOOK, CASE, METAL, SCREEN, Color, pick, scaled
from navprobe.sim.furniture_parts import Band, Builder, Part, box, casework, cbox, legs


def _case_on_legs(
    hx: float, hz: float, bands: Sequence[Band], top: float, color: Color, knob: Color
) -> list[Part]:
    """Casework on four short legs, under a top board from the last band up to `top`."""
    return [
        *legs(hx - 0.03, hz - 0.06, bands[0][0], 0.04, scaled(color, 0.8)),
        *casework(-hx + 0.01, hx - 0.01, -hz, hz - 0.01, bands, color, knob),
        box(-hx, hx, bands[-1][1], top, -hz, hz, color),
    ]


def _books(
    x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, rng: np.random.Generator
) -> list[Part]:
    """Upright books standing on y0 from x0 along +x, spines flush at z1, a gap left at x1."""
    parts: list[Part] = []
    x, end = x0, x0 + (x1 - x0) * float(rng.uniform(0.6, 0.95))
    while x + (w := float(rng.uniform(0.02, 0.05))) <= end:
        top = y0 + (y1 - y0) * float(rng.uniform(0.6, 0.9))
        back = z1 - (z1 - z0) * float(rng.uniform(0.7, 1.0))
        parts.append(box(x, x + w, y0, top, back, z1, pick(rng, BOOK)))
        x += w
    return parts


def _tv_monitor(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Low TV cabinet with drawers, a stand, a bezel and a dark screen facing +z."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    bezel = pick(rng, ((0.10, 0.10, 0.11), (0.24, 0.24, 0.26), (0.70, 0.71, 0.73)))
    top = 0.45  # cabinet top
    return [
        *_case_on_legs(hx, hz, [(0.06, top - 0.02, 2, 1, True)], top, wood, knob),
        cbox(0.0, -0.05, 0.36, 0.20, top, top + 0.02, bezel),
        cbox(0.0, -0.08, 0.08, 0.03, top + 0.02, top + 0.09, bezel),
        box(-hx + 0.04, hx - 0.04, top + 0.07, h, -0.11, -0.06, bezel),
        box(-hx + 0.065, hx - 0.065, top + 0.095, h - 0.025, -0.06, -0.05, SCREEN),
    ]


def _nightstand(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Two drawers on short legs."""
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    bands = [(0.10, m.height - 0.03, 1, 2, True)]
    return _case_on_legs(m.width / 2, m.depth / 2, bands, m.height, wood, knob)


def _dresser(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Two wide drawers under two half-width ones, on short legs."""
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    bands = [(0.10, 0.60, 1, 2, True), (0.60, m.height - 0.03, 2, 1, True)]
    return _case_on_legs(m.width / 2, m.depth / 2, bands, m.height, wood, knob)


def _cabinet(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Two doors on short legs."""
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    bands = [(0.12, m.height - 0.03, 2, 1, False)]
    return _case_on_legs(m.width / 2, m.depth / 2, bands, m.height, wood, knob)


def _wardrobe(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Tall two-door carcass on a plinth under a crown board."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, knob = pick(rng, CASE), pick(rng, METAL)
    return [
        box(-hx + 0.02, hx - 0.02, 0.0, 0.08, -hz, hz - 0.08, scaled(wood, 0.6)),
        *casework(-hx, hx, -hz, hz, [(0.08, h - 0.04, 2, 1, False)], wood, knob),
        box(-hx, hx, h - 0.04, h, -hz, hz, wood),
    ]


def _bookshelf(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Open frame with four shelves filled with coloured books."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, t = pick(rng, CASE), 0.02
    parts = [
        box(-hx, -hx + t, 0.0, h, -hz, hz, wood),
        box(hx - t, hx, 0.0, h, -hz, hz, wood),
        box(-hx + t, hx - t, 0.0, 0.08, -hz, hz - 0.01, wood),
        box(-hx + t, hx - t, h - t, h, -hz, hz, wood),
        box(-hx + t, hx - t, 0.08, h - t, -hz, -hz + 0.01, scaled(wood, 0.7)),
    ]
    shelves = [float(y) for y in np.linspace(0.08, h - t, 6)[1:-1]]
    parts += [box(-hx + t, hx - t, y, y + t, -hz + 0.01, hz, wood) for y in shelves]
    for y0, y1 in zip([0.08] + [y + t for y in shelves], [*shelves, h - t], strict=True):
        parts += _books(-hx + t, hx - t, y0, y1, -hz + 0.01, hz - 0.02, rng)
    return parts


CABINET_BUILDERS: dict[str, Builder] = {
    "tv_monitor": _tv_monitor,
    "nightstand": _nightstand,
    "wardrobe": _wardrobe,
    "bookshelf": _bookshelf,
    "cabinet": _cabinet,
    "dresser": _dresser,
}
