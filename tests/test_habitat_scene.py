"""A built-in house as Habitat scene files (navprobe.sim.habitat_scene, navprobe.sim.gltf),
checked without habitat-sim: the .glb holds what the built-in renderer draws."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image

from navprobe.sim import gltf
from navprobe.sim.habitat_scene import (
    NAV_BASE,
    PATTERNS,
    face_light,
    habitat_boxes,
    half_steps,
    pattern_factor,
    pattern_texture,
    write_scene,
)
from navprobe.sim.house import generate_house
from navprobe.sim.scene import CATEGORY_INDEX, PATTERN_TILES


@pytest.fixture(scope="module")
def house():
    return generate_house(5, floors=2)


def _primitives(path):
    doc, binary = gltf.read_glb(path.read_bytes())
    return doc, binary, doc["meshes"][0]["primitives"]


def test_glb_round_trip_keeps_positions_colours_and_indices(tmp_path):
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 0, -1]], np.float32)
    normals = np.tile(np.float32([0, 1, 0]), (3, 1))
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    texture = np.zeros((4, 4, 3), np.uint8)
    texture[0, 0] = (10, 20, 30)
    prim = gltf.Primitive(
        positions,
        normals,
        np.array([0, 1, 2], np.uint32),
        gltf.Material("m", texture=texture),
        colors,
        positions[:, [0, 2]],
    )
    data = gltf.glb_bytes([prim], "tri")
    doc, binary = gltf.read_glb(data)
    got = doc["meshes"][0]["primitives"][0]
    np.testing.assert_array_equal(
        gltf.accessor_array(doc, binary, got["attributes"]["POSITION"]), positions
    )
    np.testing.assert_array_equal(
        gltf.accessor_array(doc, binary, got["attributes"]["COLOR_0"]), colors
    )
    np.testing.assert_array_equal(
        gltf.accessor_array(doc, binary, got["indices"]).ravel(), [0, 1, 2]
    )
    assert doc["materials"][0]["extensions"] == {gltf.UNLIT: {}}
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    png = binary[view.get("byteOffset", 0) : view.get("byteOffset", 0) + view["byteLength"]]
    np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(png))), texture)
    acc = doc["accessors"][got["attributes"]["POSITION"]]
    assert acc["min"] == [0, 0, -1] and acc["max"] == [1, 0, 0]


def test_read_glb_refuses_other_files():
    with pytest.raises(ValueError, match=r"glTF 2\.0 binary"):
        gltf.read_glb(b"PK\x03\x04" + b"\0" * 40)


def test_flat_lighting_matches_the_shader_lights():
    up, down = face_light(np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]))
    assert up == pytest.approx(
        0.42
        + 0.48 * 0.85 / np.linalg.norm([0.35, 0.85, 0.4])
        + 0.22 * 0.25 / np.linalg.norm([-0.6, 0.25, -0.75])
    )
    assert down == pytest.approx(0.42)  # faces away from both lights get only the ambient


def test_baked_texture_repeats_the_shader_pattern_seamlessly():
    tiles = PATTERNS[PATTERN_TILES]
    tex = pattern_texture(tiles)
    w = tex.shape[1]
    u = np.linspace(0.05, 0.35, 7)
    v = np.full_like(u, 0.2)
    # One tile further along u and v, the pattern (cell tone, grout) is the same.
    np.testing.assert_allclose(
        pattern_factor(tiles, u, v), pattern_factor(tiles, u + tiles.tile[0], v + tiles.tile[1])
    )
    # Grout lines are darker than the cell next to them.
    row = round(0.2 / 0.004)  # mid-cell
    assert tex[row, 0, 0] < tex[row, w // 16, 0]


def test_stairs_are_exported_as_half_steps_on_the_same_slope(house):
    st = house.plan.stairs
    steps = half_steps(house)
    assert len(steps) == 2 * st.steps
    rises = np.diff(np.concatenate([[0.0], steps[:, 1, 1]]))
    np.testing.assert_allclose(rises, st.rise / (2 * st.steps))
    assert rises.max() <= 0.2  # within habitat's default agent climb
    assert steps[-1, 1, 1] == pytest.approx(st.rise)
    footprint = np.array([steps[:, 0, [0, 2]].min(axis=0), steps[:, 1, [0, 2]].max(axis=0)])
    np.testing.assert_allclose(footprint, [[st.rect.x0, st.rect.z0], [st.rect.x1, st.rect.z1]])


def test_habitat_boxes_only_change_stairs_and_ground_slabs(house):
    scene, boxes = house.scene, habitat_boxes(house)
    stairs = scene.category_lut()[scene.instance] == CATEGORY_INDEX["stairs"]
    assert len(boxes) == len(scene) - stairs.sum() + 2 * house.plan.stairs.steps
    moved = ~np.isclose(boxes.lo[: len(scene) - stairs.sum()], scene.lo[~stairs]).all(axis=1)
    moved_cats = set(boxes.category_lut()[boxes.instance[: len(moved)][moved]].tolist())
    assert moved_cats == {CATEGORY_INDEX["floor"]}
    assert boxes.lo[:, 1].min() == pytest.approx(NAV_BASE)
    np.testing.assert_array_equal(boxes.hi[: len(moved)], scene.hi[~stairs])


def test_written_scene_is_y_up_with_the_house_colours(house, tmp_path):
    written = write_scene(house, tmp_path, "house_s5_f2")
    assert sorted(p.name for p in written) == [
        "house_s5_f2.glb",
        "house_s5_f2.semantic.glb",
        "house_s5_f2.semantic.txt",
        "house_s5_f2.stage_config.json",
    ]
    config = json.loads((tmp_path / "house_s5_f2.stage_config.json").read_text())
    assert config["render_asset"] == "house_s5_f2.glb" and config["up"] == [0.0, 1.0, 0.0]
    assert config["semantic_asset"] == "house_s5_f2.semantic.glb"
    assert config["semantic_descriptor_filename"] == "house_s5_f2.semantic.txt"
    doc, binary, prims = _primitives(tmp_path / "house_s5_f2.glb")
    positions = np.concatenate(
        [gltf.accessor_array(doc, binary, p["attributes"]["POSITION"]) for p in prims]
    )
    lo = np.minimum(house.scene.lo.min(axis=0), [np.inf, NAV_BASE, np.inf])
    np.testing.assert_allclose(positions.min(axis=0), lo, atol=1e-5)
    np.testing.assert_allclose(positions.max(axis=0), house.scene.hi.max(axis=0), atol=1e-5)
    colors = np.concatenate(
        [gltf.accessor_array(doc, binary, p["attributes"]["COLOR_0"]) for p in prims]
    )
    assert colors.min() >= 0.0 and colors.max() <= 1.0
    assert len({tuple(np.round(c, 2)) for c in colors}) > 20  # the house's palette, lit
    textured = [p for p in prims if "TEXCOORD_0" in p["attributes"]]
    assert textured and len(doc["images"]) == len(textured)


def test_semantic_files_carry_every_instance_id_and_its_category(house, tmp_path):
    write_scene(house, tmp_path, "h")
    lines = (tmp_path / "h.semantic.txt").read_text().splitlines()
    assert lines[0] == "HM3D Semantic Annotations"
    records = {int(line.split(",")[0]): line for line in lines[1:]}
    boxes = habitat_boxes(house)
    assert set(records) == set(boxes.instance.tolist())
    for iid in (1, max(records)):
        category = house.scene.instances[iid].category
        assert (
            records[iid]
            == f'{iid},{iid >> 16:02X}{(iid >> 8) & 255:02X}{iid & 255:02X},"{category}",-1'
        )
    doc, binary, prims = _primitives(tmp_path / "h.semantic.glb")
    ids = gltf.accessor_array(doc, binary, prims[0]["attributes"][gltf.OBJECT_ID]).ravel()
    assert sorted(set(ids.tolist())) == sorted(records)
    colors = gltf.accessor_array(doc, binary, prims[0]["attributes"]["COLOR_0"])
    assert (
        colors.dtype == np.uint8
        and doc["accessors"][prims[0]["attributes"]["COLOR_0"]]["normalized"]
    )
    np.testing.assert_array_equal(colors[:, 2], ids & 255)  # the id's low byte, in blue


def test_exported_objectnav_ids_are_habitat_labs_index_in_the_content_file(tmp_path):
    from navprobe.episodes.formats import load_episodes
    from navprobe.sim import habitat_export
    from navprobe.sim.episodes import iter_episodes

    made = list(iter_episodes("objectnav", 7, seed=11))
    assert len({e.scene_id for e in made}) == 2  # two houses: ids restart in the second
    habitat_export.export("objectnav", made, tmp_path, "val")
    read = load_episodes(habitat_export.episode_file(tmp_path, "objectnav", "val"))
    by_scene: dict[str, list[str]] = {}
    for e in read:
        by_scene.setdefault(e.scene_id, []).append(e.episode_id)
    assert all(ids == [str(i) for i in range(len(ids))] for ids in by_scene.values())
    assert [e.object_category for e in read] == [e.object_category for e in made]
