"""The record store: an episode's images, written once and loaded on demand by id.

Panorama views get ids `o<k>`, intermediate move frames `f<k>`. Each RGB image is
encoded once as JPEG (cv2), as `<id>.jpg`; a view also keeps its metric depth,
subsampled by `depth_stride`, as a 16-bit PNG in millimetres (`<id>.depth.png`, used
for occlusion tests when drawing on the view). Metadata (camera or pose) is one JSON
line of `records.jsonl`. With `folder=None` (tests, benchmarks) the encoded files stay
in memory instead. Either way the store keeps exactly one encoded copy of each image
and never the caller's array beyond the moment it is written: the caller's RGB is
copied (as BGR) into one of at most `SPARE_BUFFERS` kept buffers, and encoding and
writing run on one background thread (the caller does not wait for it; a read of a
record still being written waits for that record). Decoded images exist only in an
LRU cache of `cache_size` entries, so memory stays bounded over long episodes; a
view's depth enters it as it is written (the PNG is lossless: the same numbers as
decoded). `flush()` waits for every pending write.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import MoveFrame, View

INDEX_FILE = "records.jsonl"
RECORDS = "records"  # the store's folder in an episode folder (the call log is there too)
SPARE_BUFFERS = 16  # BGR copies kept for reuse (fresh arrays of this size fault in anew)


@dataclass(frozen=True, eq=False)
class ViewMeta:
    """Camera of a stored observation.

    `intrinsics` 3x3 pinhole matrix (pixels); `cam_to_world` 4x4 from the OpenGL camera
    frame (x right, y up, looking along -z) to the world (Habitat, y up, metres);
    `heading` radians relative to the panorama front (0 front, pi/2 left); `size`
    (width, height) pixels; `max_depth` metres (stored depth at this value means no
    hit); `depth_stride` the pixel step of the stored depth.
    """

    intrinsics: np.ndarray
    cam_to_world: np.ndarray
    heading: float
    size: tuple[int, int]
    max_depth: float
    depth_stride: int


class RecordStore:
    """Write-once image records of one episode, referenced by id."""

    def __init__(
        self,
        folder: str | Path | None = None,
        cache_size: int = 16,
        jpeg_quality: int = 90,
        depth_stride: int = 4,
    ):
        if cache_size < 1 or depth_stride < 1:
            raise ValueError("cache_size and depth_stride must be >= 1")
        self.folder = Path(folder) if folder is not None else None
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        self.cache_size, self.jpeg_quality, self.depth_stride = (
            cache_size,
            jpeg_quality,
            depth_stride,
        )
        self._views: dict[str, ViewMeta] = {}
        self._frames: dict[str, Pose] = {}
        self._blobs: dict[str, bytes] = {}  # encoded files, in-memory mode only
        self._cache: OrderedDict[str, np.ndarray] = OrderedDict()
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="records")
        self._pending: dict[str, Future] = {}
        self._spare: list[np.ndarray] = []  # BGR buffers the writer has finished with

    @classmethod
    def open(cls, folder: str | Path, cache_size: int = 16) -> RecordStore:
        """A store over an existing episode folder (for reports and replay)."""
        store = cls(folder, cache_size)
        for line in (store.folder / INDEX_FILE).read_text().splitlines():
            store._index(json.loads(line))
        return store

    def add_view(self, view: View) -> str:
        """Store a panorama view's RGB, depth and camera; its id `o<k>`."""
        s = self.depth_stride
        record = {
            "id": f"o{len(self._views)}",
            "intrinsics": np.asarray(view.intrinsics).tolist(),
            "cam_to_world": np.asarray(view.cam_to_world).tolist(),
            "heading": float(view.heading),
            "size": list(view.size),
            "max_depth": float(view.max_depth),
            "depth_stride": s,
        }
        depth_mm = np.round(view.depth[s // 2 :: s, s // 2 :: s] * 1000.0)
        depth_mm = np.clip(depth_mm, 0, 65535).astype(np.uint16)
        self._put(f"{record['id']}.depth.png", ".png", depth_mm)
        self._keep(f"{record['id']}.depth.png", _metres(depth_mm))
        self._save(record, view.rgb)
        return record["id"]

    def add_frame(self, frame: MoveFrame) -> str:
        """Store a move frame's RGB and the agent pose it was taken at; its id `f<k>`."""
        record = {
            "id": f"f{len(self._frames)}",
            "position": list(frame.pose.position),
            "yaw": frame.pose.yaw,
        }
        self._save(record, frame.rgb)
        return record["id"]

    def rgb(self, record_id: str) -> np.ndarray:
        """The decoded RGB (H, W, 3) uint8 of a record; read-only (copy before drawing).
        After the episode it may be smaller than the camera (`records_kept`)."""
        self._check(record_id)
        return self._load(f"{record_id}.jpg", lambda bgr: cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))

    def depth(self, obs_id: str) -> np.ndarray:
        """Metric z-depth float32 metres of an observation, subsampled: element (i, j) is
        pixel row i * stride + stride // 2, column j * stride + stride // 2."""
        self.view_meta(obs_id)
        return self._load(f"{obs_id}.depth.png", _metres)

    def view(self, obs_id: str) -> View:
        """A stored observation as a `View` again: the decoded RGB at the camera's size
        (scaled back when the records were compacted after the episode, `records_kept`),
        the stored depth brought back to full size (nearest neighbour), and its camera."""
        meta = self.view_meta(obs_id)
        s, (w, h) = meta.depth_stride, meta.size
        rgb = self.rgb(obs_id)
        if rgb.shape[:2] != (h, w):
            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_LINEAR)
        small = self.depth(obs_id)
        depth = np.repeat(np.repeat(small, s, axis=0), s, axis=1)[:h, :w]
        if depth.shape != (h, w):  # sizes that are not multiples of the stride
            depth = np.pad(depth, ((0, h - depth.shape[0]), (0, w - depth.shape[1])), mode="edge")
        return View(
            rgb=np.array(rgb), depth=depth.astype(np.float32),
            intrinsics=meta.intrinsics, cam_to_world=meta.cam_to_world, heading=meta.heading,
            max_depth=meta.max_depth,
        )  # fmt: skip

    def view_meta(self, obs_id: str) -> ViewMeta:
        """Camera metadata of observation `obs_id`."""
        self._check(obs_id)
        return self._views[obs_id]

    def frame_pose(self, frame_id: str) -> Pose:
        """Agent pose (world, metres and radians) at move frame `frame_id`."""
        self._check(frame_id)
        return self._frames[frame_id]

    def __contains__(self, record_id: object) -> bool:
        return record_id in self._views or record_id in self._frames

    def __len__(self) -> int:
        return len(self._views) + len(self._frames)

    def _check(self, record_id: str) -> None:
        if record_id not in self:
            raise KeyError(f"unknown record id {record_id!r}")

    def _save(self, record: dict[str, Any], rgb: np.ndarray) -> None:
        """Encode the RGB, write metadata, index the record."""
        bgr = self._bgr(np.ascontiguousarray(rgb))
        self._put(f"{record['id']}.jpg", ".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if self.folder is not None:
            with (self.folder / INDEX_FILE).open("a") as f:
                f.write(json.dumps(record) + "\n")
        self._index(record)

    def _bgr(self, rgb: np.ndarray) -> np.ndarray:
        """A BGR copy of an RGB (H, W, 3) uint8 image, in a spare buffer when one fits."""
        fits = [i for i, b in enumerate(self._spare) if b.shape == rgb.shape]
        if not fits:
            return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR, dst=self._spare.pop(fits[-1]))

    def _index(self, record: dict[str, Any]) -> None:
        rid = record["id"]
        if rid.startswith("o"):
            self._views[rid] = ViewMeta(
                np.array(record["intrinsics"], float),
                np.array(record["cam_to_world"], float),
                record["heading"],
                tuple(record["size"]),
                record["max_depth"],
                record["depth_stride"],
            )
        else:
            self._frames[rid] = Pose(tuple(record["position"]), record["yaw"])

    def flush(self) -> None:
        """Wait until every record is written (errors of a failed write surface here)."""
        for name in list(self._pending):
            self._wait(name)

    def close(self) -> None:
        self.flush()
        self._writer.shutdown(wait=True)

    def _put(self, name: str, ext: str, image: np.ndarray, params: list[int] | None = None) -> None:
        self._pending[name] = self._writer.submit(self._write, name, ext, image, params)

    def _wait(self, name: str) -> None:
        future = self._pending.pop(name, None)
        if future is not None:
            future.result()

    def _write(self, name: str, ext: str, image: np.ndarray, params: list[int] | None) -> None:
        ok, buf = cv2.imencode(ext, image, params or [])
        if ext == ".jpg" and len(self._spare) < SPARE_BUFFERS:
            self._spare.append(image)  # the BGR copy made for this write, free again
        if not ok:
            raise ValueError(f"could not encode {name}")
        if self.folder is None:
            self._blobs[name] = buf.tobytes()
        else:
            (self.folder / name).write_bytes(buf.tobytes())

    def _load(self, name: str, convert) -> np.ndarray:
        """A decoded file through the LRU cache; `convert` maps cv2's array to ours."""
        if name in self._cache:
            self._cache.move_to_end(name)
            return self._cache[name]
        self._wait(name)
        data = self._blobs[name] if self.folder is None else (self.folder / name).read_bytes()
        image = convert(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED))
        self._keep(name, image)
        return image

    def _keep(self, name: str, image: np.ndarray) -> None:
        """Put a decoded `image` (made read-only) in the LRU cache as the newest entry."""
        image.flags.writeable = False
        self._cache[name] = image
        self._cache.move_to_end(name)
        if len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)


def _metres(depth_mm: np.ndarray) -> np.ndarray:
    """Metric float32 depth of stored uint16 millimetres."""
    return depth_mm.astype(np.float32) / 1000.0
