"""Where a placed model's boxes go: its facing rotation, front direction and footprint.

`facing` k in {0, 1, 2, 3} rotates a model by a = k * 90 deg about world +y (counter-
clockwise seen from above), mapping local (x, z) to world (x cos a + z sin a,
-x sin a + z cos a): the front (local +z, `furniture_models`) then faces world +z, +x,
-z, -x (`front_direction`). Positions and sizes in metres.
"""

from __future__ import annotations

from navprobe.sim.furniture_models import model_of
from navprobe.sim.furniture_parts import Part, Vec3

_ROTATIONS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # (cos a, sin a) for a = k * 90 deg


def rotation(facing: int) -> tuple[int, int]:
    """(cos a, sin a) of the rotation by a = facing * 90 deg about +y."""
    if facing not in range(4):
        raise ValueError(f"facing must be 0, 1, 2 or 3, got {facing!r}")
    return _ROTATIONS[facing]


def front_direction(facing: int) -> tuple[float, float]:
    """World unit (dx, dz) the front of a model placed with `facing` looks towards.

    Local +z rotated by facing * 90 deg about +y: +z, +x, -z, -x for facing 0, 1, 2, 3.
    """
    c, s = rotation(facing)
    return (float(s), float(c))


def footprint(category: str, facing: int) -> tuple[float, float]:
    """(size along world x, size along world z), metres, of a model rotated by `facing`."""
    m = model_of(category)
    return (m.depth, m.width) if rotation(facing)[1] else (m.width, m.depth)


def to_world(
    part: Part, center_xz: tuple[float, float], floor_y: float, facing: int
) -> tuple[Vec3, Vec3]:
    """World corners (lo, hi) of a local box rotated by `facing` and moved onto the floor."""
    c, s = rotation(facing)
    xs, zs = [], []
    for x, z in ((part.lo[0], part.lo[2]), (part.hi[0], part.hi[2])):
        xs.append(center_xz[0] + c * x + s * z)
        zs.append(center_xz[1] - s * x + c * z)
    lo = (min(xs), floor_y + part.lo[1], min(zs))
    hi = (max(xs), floor_y + part.hi[1], max(zs))
    return lo, hi
