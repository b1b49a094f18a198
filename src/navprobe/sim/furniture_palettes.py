"""Colour palettes of the furniture models (linear RGB in [0, 1]) and how a model
draws its materials from them (`pick`) or darkens and lightens one (`scaled`).
"""

from __future__ import annotations

import numpy as np

Color = tuple[float, float, float]
Palette = tuple[Color, ...]

WOOD: Palette = (
    (0.74, 0.56, 0.36),  # oak
    (0.52, 0.34, 0.20),  # teak
    (0.38, 0.24, 0.14),  # walnut
    (0.60, 0.36, 0.24),  # cherry
    (0.26, 0.17, 0.11),  # wenge
)
PAINT: Palette = ((0.90, 0.89, 0.86), (0.55, 0.57, 0.58), (0.22, 0.28, 0.38), (0.54, 0.61, 0.52))
CASE = WOOD + PAINT  # casework is either wooden or painted
FABRIC: Palette = (
    (0.48, 0.49, 0.51),
    (0.74, 0.67, 0.55),
    (0.20, 0.28, 0.44),
    (0.30, 0.43, 0.34),
    (0.62, 0.32, 0.22),
    (0.26, 0.26, 0.28),
    (0.78, 0.62, 0.26),
)
LINEN: Palette = ((0.94, 0.94, 0.92), (0.92, 0.88, 0.80), (0.80, 0.82, 0.84), (0.74, 0.82, 0.88))
METAL: Palette = (
    (0.80, 0.81, 0.82),
    (0.12, 0.12, 0.13),
    (0.72, 0.58, 0.32),
)  # chrome, black, brass
APPLIANCE: Palette = ((0.93, 0.93, 0.92), (0.72, 0.73, 0.74), (0.16, 0.16, 0.17))
CERAMIC: Palette = ((0.95, 0.95, 0.94), (0.90, 0.89, 0.85))
STONE: Palette = ((0.24, 0.24, 0.25), (0.88, 0.87, 0.84), (0.72, 0.67, 0.58), (0.52, 0.50, 0.47))
LEAF: Palette = ((0.20, 0.45, 0.18), (0.28, 0.55, 0.22), (0.14, 0.36, 0.16), (0.38, 0.58, 0.26))
POT: Palette = ((0.70, 0.38, 0.24), (0.92, 0.91, 0.88), (0.55, 0.55, 0.53), (0.20, 0.20, 0.22))
BOOK: Palette = (
    (0.60, 0.12, 0.12),
    (0.14, 0.26, 0.52),
    (0.16, 0.42, 0.24),
    (0.86, 0.80, 0.66),
    (0.12, 0.12, 0.12),
    (0.86, 0.62, 0.18),
    (0.42, 0.20, 0.40),
    (0.90, 0.90, 0.90),
)
MASONRY: Palette = ((0.62, 0.30, 0.22), (0.60, 0.59, 0.56), (0.78, 0.68, 0.52), (0.90, 0.89, 0.86))
RUG: Palette = ((0.60, 0.18, 0.16), (0.20, 0.30, 0.52), (0.76, 0.68, 0.54), (0.30, 0.44, 0.36))
PIANO: Palette = ((0.05, 0.05, 0.06), (0.30, 0.18, 0.10), (0.20, 0.12, 0.08))
DARK: Color = (0.05, 0.05, 0.06)  # screens, openings, burners, wheels
SCREEN: Color = (0.03, 0.04, 0.07)
GLASS: Color = (0.78, 0.86, 0.89)
WATER: Color = (0.56, 0.74, 0.82)
WHITE: Color = (0.95, 0.95, 0.94)


def pick(rng: np.random.Generator, palette: Palette) -> Color:
    """One colour of `palette`, drawn with `rng`."""
    return palette[int(rng.integers(len(palette)))]


def scaled(color: Color, factor: float) -> Color:
    """`color` scaled by `factor` and clipped to [0, 1]."""
    r, g, b = (min(1.0, c * factor) for c in color)
    return (r, g, b)
