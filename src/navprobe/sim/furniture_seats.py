"""Builders of the models people sit or lie on: chairs, sofa, armchair, bed.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import CASE, DARK, FABRIC, LINEN, METAL, WOOD, pick, scaled
from navprobe.sim.furniture_parts import Builder, Part, box, cbox, legs
from navprobe.sim.scene import PATTERN_CARPET, PATTERN_STRIPES


def _upholstered(m: FurnitureModel, rng: np.random.Generator, seats: int) -> list[Part]:
    """Sofa-like seat: legs, base, back, two arms and `seats` seat and back cushions."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    fabric, leg = pick(rng, FABRIC), pick(rng, WOOD)
    cushion = scaled(fabric, 1.12)
    back, inner = 0.20, hx - 0.17  # back depth, inner edge of the arms (metres)
    zb = -hz + back  # front face of the back
    parts = [
        *legs(hx - 0.04, hz - 0.04, 0.10, 0.05, leg),
        box(-inner, inner, 0.10, 0.40, zb, hz, fabric),
        box(-hx, hx, 0.10, h, -hz, zb, fabric),
        box(-hx, -inner, 0.10, 0.64, zb, hz, fabric),
        box(inner, hx, 0.10, 0.64, zb, hz, fabric),
    ]
    cw = 2 * inner / seats
    for i in range(seats):
        x0, x1 = -inner + i * cw + 0.01, -inner + (i + 1) * cw - 0.01
        parts.append(box(x0, x1, 0.40, 0.52, zb + 0.14, hz, cushion))
        parts.append(box(x0, x1, 0.40, h - 0.07, zb, zb + 0.14, cushion))
    return parts


def _chair(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Four legs, a seat board with a cushion, two back posts and a backrest panel."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, pad = pick(rng, CASE), pick(rng, FABRIC)
    leg, seat = 0.04, 0.44
    return [
        *legs(hx, hz, seat - 0.03, leg, wood),
        box(-hx, hx, seat - 0.03, seat, -hz, hz, wood),
        box(-hx + 0.02, hx - 0.02, seat, seat + 0.03, -hz + leg, hz - 0.01, pad),
        box(-hx, -hx + leg, seat, h, -hz, -hz + leg, wood),
        box(hx - leg, hx, seat, h, -hz, -hz + leg, wood),
        box(-hx + leg, hx - leg, h - 0.30, h - 0.04, -hz + 0.008, -hz + 0.032, wood),
    ]


def _sofa(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Three-seat sofa."""
    return _upholstered(m, rng, seats=3)


def _armchair(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """One-seat upholstered armchair."""
    return _upholstered(m, rng, seats=1)


def _office_chair(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Crossed base bars on wheels, column, seat, backrest and armrests."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    frame, fabric = pick(rng, METAL[:2]), pick(rng, FABRIC)
    parts = [
        box(-hx + 0.03, hx - 0.03, 0.05, 0.08, -0.025, 0.025, frame),
        box(-0.025, 0.025, 0.05, 0.08, -hz + 0.03, hz - 0.03, frame),
        cbox(0.0, 0.0, 0.05, 0.05, 0.08, 0.44, frame),
        cbox(0.0, 0.02, 0.50, 0.48, 0.44, 0.52, fabric),
        box(-0.025, 0.025, 0.40, 0.44, -hz + 0.03, 0.0, frame),
        box(-0.025, 0.025, 0.40, 0.62, -hz + 0.03, -hz + 0.06, frame),
        box(-0.23, 0.23, 0.58, h, -hz, -hz + 0.06, fabric),
    ]
    for sx in (-1, 1):
        parts.append(cbox(sx * (hx - 0.025), 0.0, 0.05, 0.05, 0.0, 0.05, DARK))
        parts.append(cbox(0.0, sx * (hz - 0.025), 0.05, 0.05, 0.0, 0.05, DARK))
        parts.append(cbox(sx * 0.26, -0.02, 0.02, 0.03, 0.52, 0.66, frame))
        parts.append(cbox(sx * 0.26, 0.0, 0.06, 0.26, 0.66, 0.69, DARK))
    return parts


def _bed(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Headboard, frame on legs, mattress, one or two pillows and a striped blanket."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, sheet, pillow = pick(rng, WOOD), pick(rng, LINEN), pick(rng, LINEN)
    blanket = pick(rng, FABRIC)
    z0 = -hz + 0.06  # front of the headboard
    zb = z0 + 0.55  # head end of the blanket
    parts = [
        box(-hx, hx, 0.0, h, -hz, z0, wood),
        *legs(hx, (hz - z0) / 2, 0.12, 0.06, wood, cz=(hz + z0) / 2),
        box(-hx, hx, 0.12, 0.32, z0, hz, wood),
        box(-hx + 0.04, hx - 0.04, 0.32, 0.54, z0 + 0.02, hz - 0.03, sheet, PATTERN_CARPET),
        box(-hx + 0.02, hx - 0.02, 0.36, 0.57, zb, hz - 0.01, blanket, PATTERN_STRIPES),
        box(-hx + 0.02, hx - 0.02, 0.57, 0.58, zb, zb + 0.14, sheet),
    ]
    n = 2 if m.width >= 1.2 else 1
    pw = (2 * hx - 0.16 - (n - 1) * 0.06) / n
    for i in range(n):
        x0 = -hx + 0.08 + i * (pw + 0.06)
        parts.append(box(x0, x0 + pw, 0.54, 0.66, z0 + 0.05, z0 + 0.45, pillow))
    return parts


SEAT_BUILDERS: dict[str, Builder] = {
    "chair": _chair,
    "bed": _bed,
    "sofa": _sofa,
    "armchair": _armchair,
    "office_chair": _office_chair,
}
