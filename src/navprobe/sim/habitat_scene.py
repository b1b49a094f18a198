"""A built-in house as Habitat scene files: render mesh, semantic mesh, stage config.

The render mesh (`{name}.glb`) holds the house's boxes with the colours the built-in
renderer draws: each face's colour times its flat lighting (the fragment shader's key
and fill lights, which depend on the face normal only) as vertex colours, and each
surface pattern (tiles, planks, carpet, stripes) baked from the shader's own formula
into a repeating texture laid out on the face plane in world metres. What cannot be
baked is left out: the shader's distance fog. Materials are unlit, so habitat-sim shows
these colours as they are.

Two departures from the built-in geometry, for habitat-sim's navmesh (`habitat_boxes`):
the stairs have twice as many steps of half the rise on the same slope, and the floor-0
slabs reach 0.2 m further down, out of sight.

The semantic mesh (`{name}.semantic.glb`, the same boxes) carries each box's instance id
per vertex, and `{name}.semantic.txt` (HM3D's semantic annotation format) names each
id's category, so that habitat-sim's semantic camera sees the ids and categories the
built-in renderer's instance buffer does.

The stage config (`{name}.stage_config.json`, beside the render mesh, where habitat-sim
looks for one of a scene file loaded without a scene dataset) says the files are y up,
-z forward (the built-in world frame is Habitat's, so positions carry over unchanged)
and names the semantic files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from navprobe.sim import gltf
from navprobe.sim.house import House, run_interval
from navprobe.sim.render import box_vertices
from navprobe.sim.scene import (
    CATEGORY_INDEX,
    PATTERN_CARPET,
    PATTERN_PLAIN,
    PATTERN_PLANKS,
    PATTERN_STRIPES,
    PATTERN_TILES,
    BoxScene,
)

# The fragment shader's lights (navprobe/sim/shaders/box_frag.glsl).
KEY_DIR = np.array([0.35, 0.85, 0.40]) / np.linalg.norm([0.35, 0.85, 0.40])
FILL_DIR = np.array([-0.60, 0.25, -0.75]) / np.linalg.norm([-0.60, 0.25, -0.75])
AMBIENT, KEY, FILL = 0.42, 0.48, 0.22
GROUT_SHADE = 0.72
TEXEL_M = 0.004  # texture resolution, metres per texel
NAV_BASE = -0.2 + 1e-4  # bottom of the exported floor-0 slabs, m (see habitat_boxes)


@dataclass(frozen=True)
class Pattern:
    """The shader's parameters of one surface pattern (box_vert.glsl CELLS, DETAILS) and
    the face-plane area its baked texture covers before repeating (metres, a whole
    number of cells each way, so that the texture repeats seamlessly)."""

    cell: tuple[float, float, float, float]  # cell width, height, grout width (m), tone
    detail: tuple[float, float, float]  # row stagger, stripe contrast, grain contrast
    tile: tuple[float, float]


PATTERNS = {
    PATTERN_TILES: Pattern((0.4, 0.4, 0.012, 0.06), (0.0, 0.0, 0.0), (3.2, 3.2)),
    PATTERN_PLANKS: Pattern((1.2, 0.15, 0.006, 0.14), (1.0, 0.0, 0.06), (2.4, 3.0)),
    PATTERN_CARPET: Pattern((0.012, 0.012, 0.0, 0.14), (0.0, 0.0, 0.0), (0.384, 0.384)),
    PATTERN_STRIPES: Pattern((0.12, 1000.0, 0.0, 0.0), (0.0, 0.1, 0.0), (0.24, 0.016)),
}
PATTERN_NAMES = {PATTERN_PLAIN: "plain", PATTERN_TILES: "tiles", PATTERN_PLANKS: "planks",
                 PATTERN_CARPET: "carpet", PATTERN_STRIPES: "stripes"}  # fmt: skip


def cell_hash(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """The shader's `cell_hash` of integer cells, in [0, 1] (uint32 arithmetic)."""
    h = (cx.astype(np.int64).astype(np.uint32) * np.uint32(73856093)) ^ (
        cy.astype(np.int64).astype(np.uint32) * np.uint32(19349663)
    )
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    return (h & np.uint32(0xFFFF)).astype(np.float64) / 65535.0


def pattern_factor(p: Pattern, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The shader's `pattern_factor` at face-plane coordinates (u, v) in metres, with cell
    indices wrapped to the tile so that the result repeats with it."""
    (sx, sy, grout_w, tone_amp), (stagger, stripe_c, grain_c) = p.cell, p.detail
    ncx = max(1, round(p.tile[0] / sx))
    ncy = max(1, round(p.tile[1] / sy))
    row = np.floor(v / sy)
    u = u + stagger * sx * np.mod(np.mod(row, ncy) * 0.618, 1.0)
    cx, cy = np.floor(u / sx), row
    fx, fy = u - cx * sx, v - cy * sy
    edge = np.minimum(np.minimum(fx, sx - fx), np.minimum(fy, sy - fy))
    grout = np.where(edge < 0.5 * grout_w, GROUT_SHADE, 1.0)
    tone = 1.0 + tone_amp * (cell_hash(np.mod(cx, ncx), np.mod(cy, ncy)) - 0.5)
    stripe = 1.0 - stripe_c * np.mod(cx, 2.0)
    grain = 1.0 + grain_c * (np.mod(v * 47.0 + 5.0 * tone, 1.0) - 0.5)
    return grout * tone * stripe * grain


@cache
def pattern_texture(p: Pattern) -> np.ndarray:
    """The baked texture of `p` (H, W, 3) uint8, row 0 at v = 0 (glTF's first row); baked
    once per process, as every house shares it (do not modify the array)."""
    w = max(4, round(p.tile[0] / TEXEL_M))
    h = max(4, round(p.tile[1] / TEXEL_M))
    u = (np.arange(w) + 0.5) * (p.tile[0] / w)
    v = (np.arange(h) + 0.5) * (p.tile[1] / h)
    factor = pattern_factor(p, u[None, :], v[:, None])
    grey = np.clip(np.rint(factor * 255.0), 0, 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=2)


def face_light(normals: np.ndarray) -> np.ndarray:
    """The shader's flat lighting factor of faces with unit `normals` (N, 3)."""
    key = np.maximum(normals @ KEY_DIR, 0.0)
    fill = np.maximum(normals @ FILL_DIR, 0.0)
    return AMBIENT + KEY * key + FILL * fill


def face_uv(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """The shader's face-plane coordinates (metres): x-z on horizontal faces, (z, y) on
    faces facing x, (x, y) on faces facing z."""
    n = np.abs(normals)
    horizontal = n[:, 1] > 0.5
    facing_x = n[:, 0] > 0.5
    u = np.where(horizontal, positions[:, 0], np.where(facing_x, positions[:, 2], positions[:, 0]))
    v = np.where(horizontal, positions[:, 2], positions[:, 1])
    return np.stack([u, v], axis=1)


def render_primitives(scene: BoxScene) -> list[gltf.Primitive]:
    """One primitive per surface pattern used by `scene`: its boxes' triangles with lit
    vertex colours and, for patterned surfaces, texture coordinates in tiles."""
    verts = box_vertices(scene)
    per_box = len(verts) // max(1, len(scene))
    prims = []
    for pattern in sorted(set(scene.pattern.tolist())):
        chosen = np.repeat(scene.pattern == pattern, per_box)
        v = verts[chosen]
        colors = np.clip(v["color"] * face_light(v["normal"].astype(np.float64))[:, None], 0, 1)
        spec = PATTERNS.get(pattern)
        uvs = None
        if spec is not None:
            uvs = face_uv(v["position"], v["normal"]) / np.asarray(spec.tile)
        material = gltf.Material(
            PATTERN_NAMES.get(pattern, "plain"),
            texture=None if spec is None else pattern_texture(spec),
        )
        indices = np.arange(len(v), dtype=np.uint32)
        prims.append(gltf.Primitive(v["position"], v["normal"], indices, material, colors, uvs))
    return prims


def habitat_boxes(house: House) -> BoxScene:
    """The house's boxes as Habitat should see them: each stair step split into two steps
    of half the rise and half the tread, and the floor-0 slabs reaching down to
    `NAV_BASE`, every other box unchanged.

    habitat-sim builds its navmesh from the render mesh (the stage's collision mesh is
    read only with Bullet physics) with recast's 0.2 m cells; the built-in 0.25 m steps
    are above its agents' 0.2 m climb and would cut the floors apart, half steps are
    within it, on the same slope. The lowered slab puts the bottom of the navmesh's
    bounds one cell height below floor 0, so that the cells' tops fall on the floors
    (y = 0 and 3.0) rather than 0.15 m above them.
    """
    scene = house.scene
    lut = scene.category_lut()
    stairs = lut[scene.instance] == CATEGORY_INDEX["stairs"]
    ground = (lut[scene.instance] == CATEGORY_INDEX["floor"]) & (scene.hi[:, 1] < 0.01)
    lo, hi = scene.lo[~stairs].copy(), scene.hi[~stairs].copy()
    lo[ground[~stairs], 1] = NAV_BASE
    color, instance, pattern = (a[~stairs] for a in (scene.color, scene.instance, scene.pattern))
    if house.plan.stairs is not None and stairs.any():
        steps = half_steps(house)
        first = np.flatnonzero(stairs)[0]
        n = len(steps)
        lo = np.concatenate([lo, steps[:, 0]]).astype(np.float32)
        hi = np.concatenate([hi, steps[:, 1]]).astype(np.float32)
        color = np.concatenate([color, np.repeat(scene.color[first : first + 1], n, axis=0)])
        instance = np.concatenate([instance, np.full(n, scene.instance[first], np.int32)])
        pattern = np.concatenate([pattern, np.full(n, scene.pattern[first], np.int32)])
    return BoxScene(lo, hi, color, instance, pattern, scene.instances)


def half_steps(house: House) -> np.ndarray:
    """The stairs as twice as many steps of half the rise: (2 x steps, 2, 3) box corners
    (lo, hi), each from floor 0 up to its tread, on the built-in stairs' slope."""
    st = house.plan.stairs
    n = 2 * st.steps
    tread, rise = st.run / n, st.rise / n
    boxes = []
    for i in range(n):
        a, b = run_interval(st, i * tread, (i + 1) * tread)
        boxes.append([(a[0], 0.0, a[1]), (b[0], (i + 1) * rise, b[1])])
    return np.array(boxes, dtype=np.float64)


def semantic_color(instance: np.ndarray) -> np.ndarray:
    """The semantic mesh's colour (N, 3) uint8 of instance ids (N,): the id's 24 bits as
    red, green, blue bytes (the hex colour the `.semantic.txt` lists)."""
    ids = instance.astype(np.int64)
    return np.stack([(ids >> 16) & 255, (ids >> 8) & 255, ids & 255], axis=1).astype(np.uint8)


def semantic_primitives(scene: BoxScene) -> list[gltf.Primitive]:
    """The boxes of `scene` with their instance ids as per-vertex object ids (habitat-sim
    renders these as the semantic camera's ids and names them from the `.semantic.txt`),
    and as vertex colours (`semantic_color`, which habitat-sim requires), untextured."""
    v = box_vertices(scene)
    material = gltf.Material("semantic")
    indices = np.arange(len(v), dtype=np.uint32)
    colors = semantic_color(v["instance"])
    return [gltf.Primitive(v["position"], v["normal"], indices, material, colors,
                           object_ids=v["instance"])]  # fmt: skip


def semantic_text(scene: BoxScene) -> str:
    """HM3D's semantic annotation file of `scene`: a header line, then one line per
    instance `id,HEX,"category",region` (region -1: the house has no region records)."""
    lines = ["HM3D Semantic Annotations"]
    for iid in sorted(set(scene.instance.tolist())):
        r, g, b = (int(c) for c in semantic_color(np.array([iid]))[0])
        category = scene.instances[iid].category
        lines.append(f'{iid},{r:02X}{g:02X}{b:02X},"{category}",-1')
    return "\n".join(lines) + "\n"


def stage_config(name: str) -> dict:
    """habitat-sim's stage attributes of `{name}.glb`: y up, -z front (the built-in
    frame), in metres, shown unlit."""
    return {
        "render_asset": f"{name}.glb",
        "semantic_asset": f"{name}.semantic.glb",
        "semantic_descriptor_filename": f"{name}.semantic.txt",
        "has_semantic_textures": False,
        "up": [0.0, 1.0, 0.0],
        "front": [0.0, 0.0, -1.0],
        "units_to_meters": 1.0,
        "requires_lighting": False,
    }


SCENE_FILES = (".glb", ".semantic.glb", ".semantic.txt", ".stage_config.json")  # `{name}<this>`


def write_scene(house: House, folder: Path, name: str) -> list[Path]:
    """Write the house's scene files (`{name}` + each of `SCENE_FILES`: the render and
    semantic meshes, the semantic table and the stage config) in `folder` (created);
    returns the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    boxes = habitat_boxes(house)
    data = (
        gltf.glb_bytes(render_primitives(boxes), name),
        gltf.glb_bytes(semantic_primitives(boxes), name),
        semantic_text(boxes).encode(),
        (json.dumps(stage_config(name), indent=2) + "\n").encode(),
    )
    files = {name + suffix: d for suffix, d in zip(SCENE_FILES, data, strict=True)}
    written = []
    for file_name, data in files.items():
        path = folder / file_name
        path.write_bytes(data)
        written.append(path)
    return written
