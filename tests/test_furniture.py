"""Furniture catalogue (`navprobe.sim.furniture_*`): coverage, bounds, rotation, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from navprobe.sim.furniture_mesh import build_furniture
from navprobe.sim.furniture_models import MODELS
from navprobe.sim.furniture_placement import footprint, front_direction
from navprobe.sim.scene import FURNITURE_CATEGORIES, BoxScene, SceneBuilder

CENTER = (3.0, -2.0)  # world x, z of the footprint centre, metres
FLOOR_Y = 1.5  # metres
TOL = 1e-5  # box corners are stored as float32, metres
FACINGS = range(4)
# Sizes (width, depth, height), metres, the catalogue should stay close to.
TYPICAL_SIZES = {
    "chair": (0.45, 0.5, 0.9),
    "bed": (1.6, 2.05, 0.9),
    "toilet": (0.4, 0.7, 0.8),
    "sofa": (2.0, 0.9, 0.85),
    "tv_monitor": (1.2, 0.4, 1.2),
    "plant": (0.5, 0.5, 1.1),
    "dining_table": (1.6, 0.9, 0.75),
    "kitchen_counter": (1.8, 0.6, 0.9),
}


def _build(category: str, facing: int, seed: int = 0) -> tuple[BoxScene, int]:
    builder = SceneBuilder()
    builder.new_instance("wall", 0, 0)  # so that the furniture's id is not 1
    iid = builder.new_instance(category, 0, 0)
    build_furniture(builder, category, iid, CENTER, FLOOR_Y, facing, np.random.default_rng(seed))
    return builder.build(), iid


def _centres_xz(scene: BoxScene) -> np.ndarray:
    """Box centres in world x-z relative to CENTER, metres."""
    return (scene.lo + scene.hi)[:, [0, 2]] / 2 - np.array(CENTER)


def test_every_category_has_a_model() -> None:
    assert list(MODELS) == list(FURNITURE_CATEGORIES)
    for name, model in MODELS.items():
        assert model.category == name
        assert min(model.width, model.depth, model.height) > 0


def test_only_the_rug_is_walkable() -> None:
    assert [c for c, m in MODELS.items() if m.walkable_under] == ["rug"]
    assert MODELS["rug"].height <= 0.02


@pytest.mark.parametrize("category", list(TYPICAL_SIZES))
def test_sizes_are_realistic(category: str) -> None:
    model = MODELS[category]
    got = (model.width, model.depth, model.height)
    np.testing.assert_allclose(got, TYPICAL_SIZES[category], atol=0.05)


@pytest.mark.parametrize("facing", FACINGS)
@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_boxes_fill_the_rotated_footprint(category: str, facing: int) -> None:
    scene, iid = _build(category, facing)
    assert len(scene) >= (1 if category == "rug" else 3)
    assert (scene.instance == iid).all()
    assert (scene.hi > scene.lo).all()
    assert ((scene.color >= 0) & (scene.color <= 1)).all()
    fx, fz = footprint(category, facing)
    lo = np.array([CENTER[0] - fx / 2, FLOOR_Y, CENTER[1] - fz / 2])
    hi = np.array([CENTER[0] + fx / 2, FLOOR_Y + MODELS[category].height, CENTER[1] + fz / 2])
    assert (scene.lo >= lo - TOL).all()
    assert (scene.hi <= hi + TOL).all()
    # The declared size is tight: the boxes come within 3 cm of every side of it.
    assert np.abs(scene.lo.min(axis=0) - lo).max() < 0.03
    assert np.abs(scene.hi.max(axis=0) - hi).max() < 0.03


@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_footprint_swaps_for_odd_facings(category: str) -> None:
    model = MODELS[category]
    assert footprint(category, 0) == footprint(category, 2) == (model.width, model.depth)
    assert footprint(category, 1) == footprint(category, 3) == (model.depth, model.width)


def test_front_direction_is_local_z_turned_counter_clockwise() -> None:
    assert [front_direction(k) for k in FACINGS] == [(0, 1), (1, 0), (0, -1), (-1, 0)]


@pytest.mark.parametrize("facing", [1, 2, 3])
@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_facing_rotates_the_unrotated_model(category: str, facing: int) -> None:
    base, _ = _build(category, 0)
    turned, _ = _build(category, facing)
    dx, dz = front_direction(facing)
    # Local +z goes to the front direction, local +x to it turned clockwise: (dz, -dx).
    x, z = _centres_xz(base).T
    expected = np.stack([x * dz + z * dx, -x * dx + z * dz], axis=1)
    np.testing.assert_allclose(_centres_xz(turned), expected, atol=TOL)
    size, turned_size = base.hi - base.lo, turned.hi - turned.lo
    swap = [2, 1, 0] if facing % 2 else [0, 1, 2]
    np.testing.assert_allclose(turned_size, size[:, swap], atol=TOL)


@pytest.mark.parametrize("facing", FACINGS)
def test_tv_screen_is_in_front_of_its_bezel(facing: int) -> None:
    scene, _ = _build("tv_monitor", facing)
    upper = np.flatnonzero(scene.lo[:, 1] > FLOOR_Y + 0.5)  # above the cabinet: bezel, screen
    screen = upper[np.argmin(scene.color[upper].sum(axis=1))]
    ahead = _centres_xz(scene) @ np.array(front_direction(facing))
    assert ahead[screen] > ahead[upper[upper != screen]].max()


@pytest.mark.parametrize("facing", FACINGS)
@pytest.mark.parametrize("category", ["chair", "bed", "toilet", "sofa", "armchair", "office_chair"])
def test_tallest_part_is_at_the_back(category: str, facing: int) -> None:
    scene, _ = _build(category, facing)
    ahead = _centres_xz(scene) @ np.array(front_direction(facing))
    assert ahead[np.argmax(scene.hi[:, 1])] < -MODELS[category].depth / 4


@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_same_seed_gives_identical_boxes(category: str) -> None:
    a, _ = _build(category, 1, seed=7)
    b, _ = _build(category, 1, seed=7)
    for name in ("lo", "hi", "color", "instance", "pattern"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_seeds_vary_the_colours(category: str) -> None:
    colours = {_build(category, 0, seed=s)[0].color.tobytes() for s in range(12)}
    assert len(colours) > 1


def test_bad_arguments_are_rejected_before_adding_boxes() -> None:
    builder, rng = SceneBuilder(), np.random.default_rng(0)
    with pytest.raises(ValueError, match="facing"):
        build_furniture(builder, "chair", 1, CENTER, 0.0, 4, rng)
    with pytest.raises(ValueError, match="category"):
        build_furniture(builder, "wall", 1, CENTER, 0.0, 0, rng)
    with pytest.raises(ValueError, match="facing"):
        front_direction(-1)
    with pytest.raises(ValueError, match="category"):
        footprint("spaceship", 0)
    assert len(builder.build()) == 0
