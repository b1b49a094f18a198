"""What an episode's `records/` keeps after the episode: everything, or a compact copy.

During the episode the record store keeps every image at full size (the agent may
retrieve any of them). Once the episode is over, `keep_records(folder, "compact")` (the
default of `run_one`) keeps every record, each smaller:

- panorama views `o<k>.jpg` at `VIEW_WIDTH` px wide (JPEG quality `JPEG_QUALITY`); the
  view's camera in `records.jsonl` is unchanged, so `RecordStore.view` scales the image
  back to the camera's size and every overlay still lands where it did;
- move frames `f<k>.jpg` at `FRAME_WIDTH` px wide, or narrower when the records would
  otherwise take more than `RECORDS_KB_PER_DECISION` (the call log aside) per decision
  of the episode: long walks store many frames per decision, and their frames are then
  scaled down together (not below `MIN_FRAME_WIDTH`) until the records fit;
- depth `o<k>.depth.png` at the same stride, rounded to `DEPTH_STEP_MM` (written at
  zlib level `PNG_LEVEL`);
- the call log (`calls.jsonl`, `calls/`) as it is: its images are the exact bytes a
  model was sent.

`"all"` keeps the files as written. Either way `records/kept.json` says what was done
(`KEPT_FILE`: mode, the sizes, bytes before and after). Every file is replaced
atomically and a file already at or under its width is left alone, so an interrupted
compaction is finished by running it again. At most 150 kB per decision with the
defaults on the built-in scenes at 960x540, the trace included (docs/benchmarks.md,
"Issue 24, records a benchmark can afford").
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

KeepRecords = Literal["compact", "all"]
KEEP_CHOICES: tuple[str, ...] = ("compact", "all")
KEPT_FILE = "kept.json"
VIEW_WIDTH = 480  # px, panorama views
FRAME_WIDTH = 320  # px, move frames
JPEG_QUALITY = 80
DEPTH_STEP_MM = 10
# per decision, what views, depth, frames and the index may take once compact: with the
# trace and the rest of an episode folder (under 20 kB per decision) at most 150 kB
RECORDS_KB_PER_DECISION = 130
MIN_FRAME_WIDTH = 160  # px: move frames are not scaled below this to fit the budget
# files compacted at once (cv2 decodes and encodes without the GIL): the episode is over,
# so the cores it used are free
COMPACT_THREADS = max(1, min(4, os.cpu_count() or 1))
PNG_LEVEL = 6  # zlib level of the rewritten depth (9 is 10 % smaller and 9x slower)


@dataclass(frozen=True)
class KeptSummary:
    """What `keep_records` left: the mode, the files it rewrote, bytes before and after."""

    mode: str
    rewritten: int
    bytes_before: int
    bytes_after: int


def keep_records(records: Path, mode: KeepRecords = "compact",
                 decisions: int | None = None) -> KeptSummary:  # fmt: skip
    """Compact (or keep) the record folder `records` of a finished episode of `decisions`
    decisions (None: no budget, frames at `FRAME_WIDTH`); the summary, also written to
    `records/kept.json`."""
    if mode not in KEEP_CHOICES:
        raise ValueError(f"keep_records: {mode!r} is not one of {', '.join(KEEP_CHOICES)}")
    records = Path(records)
    files = sorted(p for p in records.rglob("*") if p.is_file() and p.name != KEPT_FILE)
    before = sum(p.stat().st_size for p in files)
    rewritten, frame_width = 0, FRAME_WIDTH
    if mode == "compact":
        with ThreadPoolExecutor(COMPACT_THREADS, thread_name_prefix="records-kept") as pool:
            rewritten = sum(pool.map(lambda p: _compact(p, records), files))
            if decisions:
                frame_width, fitted = _fit_frames(records, files, decisions, pool)
                rewritten += fitted
    after = sum(p.stat().st_size for p in files)
    summary = KeptSummary(mode, rewritten, before, after)
    settings = {"view_width": VIEW_WIDTH, "frame_width": frame_width,
                "jpeg_quality": JPEG_QUALITY,
                "depth_step_mm": DEPTH_STEP_MM} if mode == "compact" else {}  # fmt: skip
    if records.is_dir():
        _replace(records / KEPT_FILE, json.dumps({**asdict(summary), **settings}).encode())
    return summary


def read_kept(records: Path) -> dict | None:
    """`records/kept.json` as written by `keep_records`; None when there is none."""
    path = Path(records) / KEPT_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def _compact(path: Path, records: Path) -> bool:
    """Rewrite one record file smaller; False when it is left as it is."""
    name = path.name
    if name.endswith(".depth.png"):
        return _rewrite_depth(path)
    if not name.endswith(".jpg"):
        return False
    if path.parent != records:
        return False  # the call log's images: the bytes the model was sent, kept exactly
    width = VIEW_WIDTH if name.startswith("o") else FRAME_WIDTH
    return _rewrite_jpeg(path, width)


def _fit_frames(records: Path, files: list[Path], decisions: int,
                pool: ThreadPoolExecutor) -> tuple[int, int]:  # fmt: skip
    """Scale the compact move frames down together while the records (the call log aside)
    take more than `RECORDS_KB_PER_DECISION` per decision: JPEG bytes go roughly with
    the area, so each pass narrows them by the square root of the share they may keep.
    The frames' width after, and how many rewrites were made."""
    own = [p for p in files if p.parent == records]
    frames = [p for p in own if p.name.startswith("f") and p.name.endswith(".jpg")]
    width, rewrites = (_jpeg_width(frames[0]) if frames else FRAME_WIDTH), 0
    budget = RECORDS_KB_PER_DECISION * 1000 * decisions
    while frames and width > MIN_FRAME_WIDTH:
        total, frame_bytes = (sum(p.stat().st_size for p in ps) for ps in (own, frames))
        if total <= budget:
            break
        share = max(frame_bytes - (total - budget), 0) / frame_bytes
        width = max(MIN_FRAME_WIDTH, min(width - 1, int(width * math.sqrt(share))))
        rewrites += sum(pool.map(_rewrite_jpeg, frames, [width] * len(frames)))
    return width, rewrites


def _jpeg_width(path: Path) -> int:
    """The width (px) of a JPEG file."""
    image = cv2.imdecode(np.fromfile(path, np.uint8), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ValueError(f"{path}: not a JPEG image")
    return int(image.shape[1])


def _rewrite_jpeg(path: Path, width: int) -> bool:
    data = np.fromfile(path, np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_REDUCED_COLOR_2)  # half size, decoded faster
    if image is None:
        raise ValueError(f"{path}: not a JPEG image")
    if image.shape[1] < width:  # not twice the width: decode at full size
        image = cv2.imdecode(data, cv2.IMREAD_COLOR)
        if image.shape[1] <= width:
            return False  # already at or under its width
    h, w = image.shape[:2]
    if w > width:
        image = cv2.resize(image, (width, max(1, round(h * width / w))),
                           interpolation=cv2.INTER_AREA)  # fmt: skip
    _replace(path, _encode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]))
    return True


def _rewrite_depth(path: Path) -> bool:
    depth_mm = cv2.imdecode(np.fromfile(path, np.uint8), cv2.IMREAD_UNCHANGED)
    if depth_mm is None or depth_mm.dtype != np.uint16:
        raise ValueError(f"{path}: not a 16-bit depth PNG")
    step = DEPTH_STEP_MM
    rounded = np.clip((depth_mm.astype(np.int64) + step // 2) // step * step, 0, 65535)
    rounded = rounded.astype(np.uint16)
    if np.array_equal(rounded, depth_mm):
        return False  # rounded already
    _replace(path, _encode(".png", rounded, [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL]))
    return True


def _encode(ext: str, image: np.ndarray, params: list[int]) -> bytes:
    ok, buf = cv2.imencode(ext, image, params)
    if not ok:
        raise ValueError(f"could not encode {ext}")
    return buf.tobytes()


def _replace(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically (a reader sees the old file or the new one)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
