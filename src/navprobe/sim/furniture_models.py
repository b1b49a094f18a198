"""Catalogue of furniture models: footprint, height and placement rules per category.

Local model frame (metres, y up): origin at the footprint centre on the floor, the
footprint spans x in [-width/2, width/2] and z in [-depth/2, depth/2], and the FRONT
(the side a person uses) faces local +z; the back, against a wall if any, is at -z.
A model is drawn by its builder (`furniture_mesh`) and placed by `furniture_placement`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FurnitureModel:
    """Bounding footprint and placement rules of one category (local frame, metres)."""

    category: str
    width: float  # footprint along the local x axis, metres
    depth: float  # footprint along the local z axis, metres
    height: float  # metres
    against_wall: bool  # True when the back (local -z side) normally touches a wall
    walkable_under: bool = False  # True only for rug (height <= 0.02 m): it does not block movement


MODELS: dict[str, FurnitureModel] = {
    m.category: m
    for m in (
        FurnitureModel("chair", 0.46, 0.50, 0.90, False),
        FurnitureModel("bed", 1.60, 2.05, 0.90, True),
        FurnitureModel("plant", 0.50, 0.50, 1.10, False),
        FurnitureModel("toilet", 0.40, 0.70, 0.80, True),
        FurnitureModel("tv_monitor", 1.20, 0.40, 1.20, True),
        FurnitureModel("sofa", 2.00, 0.90, 0.85, True),
        FurnitureModel("table", 1.20, 0.75, 0.75, False),
        FurnitureModel("dining_table", 1.60, 0.90, 0.76, False),
        FurnitureModel("desk", 1.20, 0.60, 0.76, True),
        FurnitureModel("nightstand", 0.45, 0.40, 0.55, True),
        FurnitureModel("wardrobe", 1.00, 0.60, 2.00, True),
        FurnitureModel("bookshelf", 0.90, 0.32, 1.80, True),
        FurnitureModel("bathtub", 1.70, 0.75, 0.62, True),
        FurnitureModel("sink", 0.60, 0.48, 0.98, True),
        FurnitureModel("refrigerator", 0.70, 0.70, 1.80, True),
        FurnitureModel("stove", 0.60, 0.60, 0.95, True),
        FurnitureModel("kitchen_counter", 1.80, 0.60, 0.90, True),
        FurnitureModel("cabinet", 0.80, 0.45, 1.10, True),
        FurnitureModel("coffee_table", 1.10, 0.60, 0.45, False),
        FurnitureModel("lamp", 0.40, 0.40, 1.60, False),
        FurnitureModel("armchair", 0.85, 0.85, 0.90, False),
        FurnitureModel("dresser", 1.20, 0.50, 0.85, True),
        FurnitureModel("shower", 0.90, 0.90, 2.00, True),
        FurnitureModel("washing_machine", 0.60, 0.60, 0.85, True),
        FurnitureModel("rug", 1.60, 1.10, 0.01, False, walkable_under=True),
        FurnitureModel("office_chair", 0.62, 0.62, 1.05, False),
        FurnitureModel("piano", 1.50, 0.60, 1.25, True),
        FurnitureModel("fireplace", 1.40, 0.45, 1.15, True),
    )
}


def model_of(category: str) -> FurnitureModel:
    """The model of `category`; ValueError when there is none."""
    if category not in MODELS:
        raise ValueError(f"no furniture model for category {category!r}")
    return MODELS[category]
