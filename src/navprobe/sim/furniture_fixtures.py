"""Builders of the kitchen and bathroom fixtures and appliances: toilet, bathtub,
shower, sink, refrigerator, stove, kitchen counter, washing machine.

Local model frame (metres, y up): origin at the footprint centre on the floor, front
(the side a person uses) towards +z, back (against a wall if any) at -z.
"""

from __future__ import annotations

import numpy as np

from navprobe.sim.furniture_models import FurnitureModel
from navprobe.sim.furniture_palettes import (
    APPLIANCE,
    CASE,
    CERAMIC,
    DARK,
    GLASS,
    METAL,
    SCREEN,
    STONE,
    WATER,
    WHITE,
    Color,
    pick,
    scaled,
)
from navprobe.sim.furniture_parts import PANEL, Builder, Part, box, casework, cbox, ring_bars, slab
from navprobe.sim.scene import PATTERN_TILES


def _tap(x: float, z: float, y0: float, rise: float, reach: float, color: Color) -> list[Part]:
    """A faucet standing on height y0: a column over z..z + 0.03 and a spout reaching +z."""
    top = y0 + rise
    return [
        box(x - 0.015, x + 0.015, y0, top, z, z + 0.03, color),
        box(x - 0.012, x + 0.012, top - 0.025, top, z + 0.03, z + 0.03 + reach, color),
    ]


def _toilet(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Pedestal and bowl, seat ring around the water, raised lid, tank with a button."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    ceramic = pick(rng, CERAMIC)
    seat = pick(rng, (ceramic, ceramic, (0.12, 0.12, 0.13), (0.60, 0.44, 0.28)))
    tank = -hz + 0.18  # front of the tank
    bowl = hz - 0.26  # centre of the bowl
    return [
        box(-hx + 0.02, hx - 0.02, 0.42, h - 0.035, -hz + 0.01, tank, ceramic),
        box(-hx, hx, h - 0.035, h - 0.01, -hz, tank + 0.01, ceramic),
        cbox(0.0, -hz + 0.09, 0.06, 0.04, h - 0.01, h, METAL[0]),
        box(-0.11, 0.11, 0.0, 0.36, tank, bowl + 0.12, ceramic),
        *slab(0.0, bowl, hx - 0.02, 0.24, 0.24, 0.36, ceramic),
        *ring_bars(hx - 0.02, 0.24, 0.36, 0.40, 0.06, seat, cz=bowl),
        cbox(0.0, bowl, 0.24, 0.36, 0.36, 0.362, WATER),
        box(-hx + 0.03, hx - 0.03, 0.40, 0.75, tank + 0.005, tank + 0.025, seat),
    ]


def _bathtub(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Ceramic tub with a rim around water and a tap on the back rim."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    ceramic, metal, rim, top = pick(rng, CERAMIC), pick(rng, METAL), 0.08, h - 0.07
    return [
        box(-hx, hx, 0.0, top - 0.13, -hz, hz, ceramic),
        *ring_bars(hx, hz, top - 0.13, top, rim, ceramic),
        box(-hx + rim, hx - rim, top - 0.13, top - 0.07, -hz + rim, hz - rim, WATER),
        *_tap(-hx + 0.22, -hz + 0.02, top, h - top, 0.12, metal),
    ]


def _shower(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Tiled tray, tiled back and left walls, glass on the right and front, shower set."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    tile = pick(rng, (*CERAMIC, (0.78, 0.84, 0.86), (0.72, 0.68, 0.62)))
    metal, wall, tray = pick(rng, METAL[:2]), -hz + 0.02, 0.06
    door = hx - 0.40  # the front glass spans door..hx; the entrance is on its left
    return [
        box(-hx, hx, 0.0, tray, -hz, hz, WHITE, PATTERN_TILES),
        cbox(0.0, 0.0, 0.08, 0.08, tray, tray + 0.002, DARK),
        box(-hx, hx, tray, h, -hz, wall, tile, PATTERN_TILES),
        box(-hx, -hx + 0.02, tray, h, wall, hz, tile, PATTERN_TILES),
        box(hx - 0.01, hx, tray, h - 0.05, wall, hz - 0.01, GLASS),
        box(door, hx, tray, h - 0.05, hz - 0.01, hz, GLASS),
        box(hx - 0.02, hx, h - 0.05, h - 0.02, wall, hz - 0.02, metal),
        box(door, hx, h - 0.05, h - 0.02, hz - 0.02, hz, metal),
        box(door, door + 0.02, tray, h - 0.05, hz - 0.03, hz - 0.01, metal),
        box(-0.06, 0.06, 1.0, 1.1, wall, wall + 0.04, metal),
        box(-0.015, 0.015, 1.1, h - 0.08, wall, wall + 0.03, metal),
        box(-0.015, 0.015, h - 0.11, h - 0.08, wall + 0.03, wall + 0.22, metal),
        *slab(0.0, wall + 0.24, 0.09, 0.09, h - 0.15, h - 0.11, metal),
    ]


def _sink(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Vanity with two doors, a ceramic rim around the basin and a tap."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, ceramic, metal = pick(rng, CASE), pick(rng, CERAMIC), pick(rng, METAL)
    rim, counter, top = 0.08, 0.76, 0.85
    return [
        box(-hx + 0.02, hx - 0.02, 0.0, 0.08, -hz, hz - 0.1, scaled(wood, 0.6)),
        *casework(
            -hx + 0.01, hx - 0.01, -hz, hz - 0.02, [(0.08, counter, 2, 1, False)], wood, metal
        ),
        *ring_bars(hx, hz, counter, top, rim, ceramic),
        box(
            -hx + rim, hx - rim, counter, counter + 0.01, -hz + rim, hz - rim, scaled(ceramic, 0.9)
        ),
        cbox(0.0, 0.02, 0.05, 0.05, counter + 0.01, counter + 0.012, DARK),
        *_tap(0.0, -hz + 0.02, top, h - top, 0.10, metal),
    ]


def _refrigerator(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Tall appliance with freezer and fridge doors, a dark split line and handles."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    body, knob = pick(rng, APPLIANCE), pick(rng, METAL[:2])
    split, zf = 1.22, hz - 2 * PANEL
    bands = [(0.09, split - 0.012, 1, 1, False), (split + 0.012, h, 1, 1, False)]
    return [
        box(-hx + 0.02, hx - 0.02, 0.0, 0.09, -hz, zf, DARK),
        *casework(-hx, hx, -hz, hz, bands, body, knob),
        box(-hx, hx, split - 0.012, split + 0.012, zf, zf + 0.01, DARK),
    ]


def _stove(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Oven with a window, a drawer, knobs and a cooktop with four burners."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    body, knob = pick(rng, APPLIANCE), pick(rng, METAL[:2])
    cooktop = pick(rng, APPLIANCE[:2])
    zf, top = hz - 2 * PANEL, 0.90
    parts = [
        *casework(
            -hx, hx, -hz, hz, [(0.0, 0.15, 1, 1, True), (0.15, 0.72, 1, 1, True)], body, knob
        ),
        box(-hx + 0.06, hx - 0.06, 0.25, 0.52, zf + PANEL, zf + PANEL + 0.005, SCREEN),
        box(-hx, hx, 0.72, top - 0.02, -hz, zf, body),
        box(-hx, hx, top - 0.02, top, -hz, hz - 0.02, cooktop),
        box(-hx, hx, top, h, -hz, -hz + 0.04, body),
    ]
    for x in (-0.2, -0.07, 0.07, 0.2):
        parts.append(box(x - 0.02, x + 0.02, 0.78, 0.82, zf, zf + 0.03, DARK))
    for x in (-0.14, 0.14):
        for z in (-0.10, 0.14):
            parts.append(cbox(x, z, 0.19, 0.19, top, top + 0.008, DARK))
            parts.append(cbox(x, z, 0.06, 0.06, top + 0.008, top + 0.014, (0.30, 0.30, 0.32)))
    return parts


def _kitchen_counter(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Run of base units (a drawer over a door each) under a stone worktop."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    wood, knob, stone = pick(rng, CASE), pick(rng, METAL), pick(rng, STONE)
    cols = max(1, round(m.width / 0.6))
    bands = [(0.10, 0.70, cols, 1, False), (0.70, h - 0.04, cols, 1, True)]
    return [
        box(-hx, hx, 0.0, 0.10, -hz, hz - 0.10, scaled(wood, 0.5)),
        *casework(-hx, hx, -hz, hz - 0.03, bands, wood, knob),
        box(-hx, hx, h - 0.04, h, -hz, hz, stone),
    ]


def _washing_machine(m: FurnitureModel, rng: np.random.Generator) -> list[Part]:
    """Front loader: control strip, round-ish grey door ring and dark glass."""
    hx, hz, h = m.width / 2, m.depth / 2, m.height
    body, ring = pick(rng, APPLIANCE[:2]), pick(rng, ((0.62, 0.64, 0.66), (0.30, 0.30, 0.32)))
    zf = hz - 0.03
    return [
        box(-hx, hx, 0.0, h, -hz, zf, body),
        box(-hx + 0.02, hx - 0.02, h - 0.13, h - 0.02, zf, zf + 0.01, scaled(body, 0.9)),
        box(-hx + 0.04, -hx + 0.20, h - 0.11, h - 0.04, zf + 0.01, zf + 0.02, body),
        box(0.0, 0.12, h - 0.095, h - 0.055, zf + 0.01, zf + 0.015, SCREEN),
        *slab(0.2, h - 0.075, 0.03, 0.03, zf + 0.01, zf + 0.03, ring, "z"),
        *slab(0.0, 0.40, 0.21, 0.21, zf, zf + 0.02, ring, "z"),
        *slab(0.0, 0.40, 0.15, 0.15, zf + 0.02, hz, SCREEN, "z"),
    ]


FIXTURE_BUILDERS: dict[str, Builder] = {
    "toilet": _toilet,
    "bathtub": _bathtub,
    "sink": _sink,
    "refrigerator": _refrigerator,
    "stove": _stove,
    "kitchen_counter": _kitchen_counter,
    "shower": _shower,
    "washing_machine": _washing_machine,
}
