"""Building one placed furniture model into a scene: the boxes of its category's builder,
moved from the local model frame to the world (metres, y up) by `facing`.
"""

from __future__ import annotations

import numpy as np

from navprobe.sim.furniture_cabinets import CABINET_BUILDERS
from navprobe.sim.furniture_decor import DECOR_BUILDERS
from navprobe.sim.furniture_fixtures import FIXTURE_BUILDERS
from navprobe.sim.furniture_models import model_of
from navprobe.sim.furniture_parts import Builder
from navprobe.sim.furniture_placement import to_world
from navprobe.sim.furniture_seats import SEAT_BUILDERS
from navprobe.sim.furniture_tables import TABLE_BUILDERS
from navprobe.sim.scene import SceneBuilder

_BUILDERS: dict[str, Builder] = {
    **SEAT_BUILDERS,
    **TABLE_BUILDERS,
    **CABINET_BUILDERS,
    **FIXTURE_BUILDERS,
    **DECOR_BUILDERS,
}


def build_furniture(
    builder: SceneBuilder,
    category: str,
    instance_id: int,
    center_xz: tuple[float, float],
    floor_y: float,
    facing: int,
    rng: np.random.Generator,
) -> None:
    """Add the boxes of one `category` model, tagged `instance_id`, to `builder`.

    The footprint centre goes to world `center_xz` (metres) on the floor at height
    `floor_y`; the front faces `front_direction(facing)`. Colours are drawn from `rng`.
    """
    model = model_of(category)
    for part in _BUILDERS[category](model, rng):
        lo, hi = to_world(part, center_xz, floor_y, facing)
        builder.box(lo, hi, part.color, instance_id, part.pattern)
