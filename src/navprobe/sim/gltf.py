"""A small glTF 2.0 binary (`.glb`) writer for triangle meshes, with no dependency.

Enough for habitat-sim to load a house: one mesh of indexed triangle primitives, each
with float32 POSITION, NORMAL, optional COLOR_0 (linear RGB) and TEXCOORD_0, uint32
indices and one material. Materials are unlit (`KHR_materials_unlit`): the colour shown
is base colour factor x base colour texture x vertex colour, with no lighting added, as
the built-in renderer's colours already carry theirs. Textures are PNG images embedded in
the binary chunk, sampled with linear filtering and repeat wrapping. Units are those of
the positions given (metres here); the file's frame is the caller's (glTF is y up).
"""

from __future__ import annotations

import io
import json
import struct
from dataclasses import dataclass, field

import numpy as np
from PIL import Image

GLB_MAGIC, GLB_VERSION = 0x46546C67, 2
CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
FLOAT, UINT32, UINT8 = 5126, 5125, 5121
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT = 9729, 9987, 10497
TRIANGLES = 4
UNLIT = "KHR_materials_unlit"
OBJECT_ID = "_OBJECT_ID"  # per-vertex object ids, the custom attribute Magnum imports as such


@dataclass(frozen=True)
class Material:
    """Base colour factor (linear RGB) and an optional texture (RGB uint8, rows top first)."""

    name: str
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    texture: np.ndarray | None = None


@dataclass
class Primitive:
    """Indexed triangles: positions and normals (N, 3) float32, optional colours (N, 3)
    float32 in [0, 1] (or uint8, written as exact bytes) and texture coordinates (N, 2)
    float32, indices (M,) uint32."""

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    material: Material
    colors: np.ndarray | None = None
    uvs: np.ndarray | None = None
    object_ids: np.ndarray | None = None


@dataclass
class _Buffer:
    """The binary chunk under construction, with its buffer views and accessors."""

    data: bytearray = field(default_factory=bytearray)
    views: list[dict] = field(default_factory=list)
    accessors: list[dict] = field(default_factory=list)

    def view(self, raw: bytes, target: int | None = None) -> int:
        self.data.extend(b"\0" * (-len(self.data) % 4))
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data.extend(raw)
        self.views.append(view)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int) -> int:
        component = {np.dtype(np.uint32): UINT32, np.dtype(np.uint8): UINT8}.get(array.dtype, FLOAT)
        entry = {
            "bufferView": self.view(np.ascontiguousarray(array).tobytes(), target),
            "componentType": component,
            "count": int(array.shape[0]),
            "type": kind,
        }
        if component == UINT8:  # colours as bytes, read as [0, 1]
            entry["normalized"] = True
        if kind == "VEC3" and component == FLOAT:  # POSITION needs its bounds
            entry["min"] = [float(v) for v in array.min(axis=0)]
            entry["max"] = [float(v) for v in array.max(axis=0)]
        self.accessors.append(entry)
        return len(self.accessors) - 1


def _png(image: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8), "RGB").save(out, "PNG")
    return out.getvalue()


def glb_bytes(primitives: list[Primitive], name: str = "scene") -> bytes:
    """The `.glb` file of one node holding one mesh made of `primitives`."""
    buf = _Buffer()
    materials: list[dict] = []
    textures: list[dict] = []
    images: list[dict] = []
    index_of: dict[int, int] = {}
    gltf_prims = []
    for prim in primitives:
        mat = prim.material
        if id(mat) not in index_of:
            index_of[id(mat)] = len(materials)
            pbr: dict = {"baseColorFactor": [*map(float, mat.color), 1.0],
                         "metallicFactor": 0.0, "roughnessFactor": 1.0}  # fmt: skip
            if mat.texture is not None:
                images.append({"bufferView": buf.view(_png(mat.texture)), "mimeType": "image/png"})
                textures.append({"sampler": 0, "source": len(images) - 1})
                pbr["baseColorTexture"] = {"index": len(textures) - 1}
            materials.append({"name": mat.name, "pbrMetallicRoughness": pbr,
                              "extensions": {UNLIT: {}}})  # fmt: skip
        attributes = {
            "POSITION": buf.accessor(prim.positions.astype(np.float32), "VEC3", ARRAY_BUFFER),
            "NORMAL": buf.accessor(prim.normals.astype(np.float32), "VEC3", ARRAY_BUFFER),
        }
        if prim.colors is not None and prim.colors.dtype == np.uint8:
            rgba = np.concatenate([prim.colors, np.full((len(prim.colors), 1), 255, np.uint8)], 1)
            attributes["COLOR_0"] = buf.accessor(rgba, "VEC4", ARRAY_BUFFER)
        elif prim.colors is not None:
            attributes["COLOR_0"] = buf.accessor(
                prim.colors.astype(np.float32), "VEC3", ARRAY_BUFFER
            )
        if prim.object_ids is not None:
            attributes[OBJECT_ID] = buf.accessor(
                prim.object_ids.astype(np.uint32), "SCALAR", ARRAY_BUFFER
            )
        if prim.uvs is not None:
            attributes["TEXCOORD_0"] = buf.accessor(
                prim.uvs.astype(np.float32), "VEC2", ARRAY_BUFFER
            )
        indices = buf.accessor(prim.indices.astype(np.uint32), "SCALAR", ELEMENT_ARRAY_BUFFER)
        gltf_prims.append({"attributes": attributes, "indices": indices,
                           "material": index_of[id(mat)], "mode": TRIANGLES})  # fmt: skip
    doc: dict = {
        "asset": {"version": "2.0", "generator": "navprobe"},
        "extensionsUsed": [UNLIT],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
        "meshes": [{"name": name, "primitives": gltf_prims}],
        "materials": materials,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.data)}],
    }
    if textures:
        doc["textures"], doc["images"] = textures, images
        doc["samplers"] = [{"magFilter": LINEAR, "minFilter": LINEAR_MIPMAP_LINEAR,
                            "wrapS": REPEAT, "wrapT": REPEAT}]  # fmt: skip
    return _container(json.dumps(doc, separators=(",", ":")).encode("utf-8"), bytes(buf.data))


def _container(json_chunk: bytes, bin_chunk: bytes) -> bytes:
    json_chunk += b" " * (-len(json_chunk) % 4)
    bin_chunk += b"\0" * (-len(bin_chunk) % 4)
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return b"".join([
        struct.pack("<III", GLB_MAGIC, GLB_VERSION, total),
        struct.pack("<II", len(json_chunk), CHUNK_JSON), json_chunk,
        struct.pack("<II", len(bin_chunk), CHUNK_BIN), bin_chunk,
    ])  # fmt: skip


def read_glb(data: bytes) -> tuple[dict, bytes]:
    """The JSON document and binary chunk of a `.glb` file (ValueError if it is not one)."""
    if len(data) < 20:
        raise ValueError("not a glb file: too short")
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != GLB_VERSION or total != len(data):
        raise ValueError("not a glTF 2.0 binary file")
    length, kind = struct.unpack_from("<II", data, 12)
    if kind != CHUNK_JSON:
        raise ValueError("glb file without a JSON chunk first")
    doc = json.loads(data[20 : 20 + length])
    rest = 20 + length
    binary = b""
    if rest < len(data):
        blen, bkind = struct.unpack_from("<II", data, rest)
        if bkind != CHUNK_BIN:
            raise ValueError("glb file whose second chunk is not binary")
        binary = data[rest + 8 : rest + 8 + blen]
    return doc, binary


def accessor_array(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """The data of accessor `index` of a document read by `read_glb`, as (count, n)."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    dtype = {UINT32: np.uint32, UINT8: np.uint8}.get(acc["componentType"], np.float32)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    flat = np.frombuffer(binary, dtype, acc["count"] * width, start)
    return flat.reshape(acc["count"], width)
