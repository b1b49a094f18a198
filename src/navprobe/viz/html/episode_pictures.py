"""The image files of an episode page, written beside it under `img/`.

Per decision: its 4 labelled views (JPEG, `VIEW_WIDTH` wide) and the BEV at that
decision (PNG); once: the overview BEV, thumbnails of the records the retrieval rounds'
images were drawn from, the evaluator's route picture when the folder has one, and on
request the episode video.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from navprobe.core.observation import DIRECTIONS
from navprobe.mapping.occupancy import UNEXPLORED
from navprobe.viz.html.episode_data import Decision, Episode
from navprobe.viz.html.map_replay import MapReplay
from navprobe.viz.html.video import DECISION_S, MOVE_S, EpisodeVideo, compose

IMG_DIR = "img"
VIEW_WIDTH, THUMB_WIDTH, JPEG_QUALITY = 640, 200, 75
ROUTE_FILE = "route.png"  # the evaluator's picture written by built-in runs
BEV_MARGIN_PX = 16


@dataclass
class EpisodePictures:
    """Paths (relative to the page) of every picture of an episode page."""

    views: dict[int, list[str]] = field(default_factory=dict)
    bevs: dict[int, str] = field(default_factory=dict)
    thumbs: dict[str, str] = field(default_factory=dict)
    overview: str | None = None
    evaluator: str | None = None
    video: str | None = None


def _save(out: Path, name: str, rgb: np.ndarray, width: int | None = None) -> str:
    """Write `rgb` as `img/<name>` (JPEG or PNG by suffix), at most `width` wide."""
    h, w = rgb.shape[:2]
    if width is not None and w > width:
        rgb = cv2.resize(rgb, (width, round(h * width / w)), interpolation=cv2.INTER_AREA)
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if name.endswith(".jpg") else []
    ok, buf = cv2.imencode(Path(name).suffix, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise ValueError(f"could not encode {name}")
    (out / IMG_DIR / name).write_bytes(buf.tobytes())
    return f"{IMG_DIR}/{name}"


def crop_bev(bev: np.ndarray, margin: int = BEV_MARGIN_PX) -> np.ndarray:
    """The BEV cut to what was explored (everything not unexplored grey) plus a margin."""
    rows, cols = np.nonzero(np.any(bev != np.array(UNEXPLORED, np.uint8), axis=-1))
    if not len(rows):
        return bev
    h, w = bev.shape[:2]
    return bev[max(rows.min() - margin, 0) : min(rows.max() + margin + 1, h),
               max(cols.min() - margin, 0) : min(cols.max() + margin + 1, w)]  # fmt: skip


def draw_pictures(episode: Episode, out: Path, video: bool = False) -> EpisodePictures:
    """Write every picture of `episode`'s page into `out/img`."""
    (out / IMG_DIR).mkdir(parents=True, exist_ok=True)
    pics, replay = EpisodePictures(), MapReplay(episode)
    movie = EpisodeVideo(out / "episode") if video else None
    for d in episode.decisions:
        replay.advance(d)
        views, bev = replay.views(d), replay.bev(d)
        bev = crop_bev(bev) if bev is not None else None
        pics.views[d.index] = [_save(out, f"d{d.index}_{DIRECTIONS[k]}.jpg", v, VIEW_WIDTH)
                               for k, v in enumerate(views)]  # fmt: skip
        if bev is not None:
            pics.bevs[d.index] = _save(out, f"d{d.index}_bev.png", bev)
        if movie is not None:
            _film(movie, episode, d, views, bev)
    overview = replay.overview()
    if overview is not None:
        pics.overview = _save(out, "overview_bev.png", crop_bev(overview))
    if (episode.folder / ROUTE_FILE).is_file():
        shutil.copyfile(episode.folder / ROUTE_FILE, out / IMG_DIR / ROUTE_FILE)
        pics.evaluator = f"{IMG_DIR}/{ROUTE_FILE}"
    for rid in sorted(_retrieved_records(episode)):
        pics.thumbs[rid] = _save(out, f"{rid}.jpg", episode.store.rgb(rid), THUMB_WIDTH)
    if movie is not None:
        pics.video = movie.close().name
    return pics


def _retrieved_records(episode: Episode) -> set[str]:
    """Records shown as thumbnails: those retrieved, and the approach frames each
    terminal check saw."""
    retrieved = {rid for d in episode.decisions for r in d.step.get("retrieval_rounds") or []
                 for ids in r.get("image_ids") or [] for rid in ids}  # fmt: skip
    frames = {f for d in episode.decisions
              for f in (d.step.get("terminal_check") or {}).get("frame_ids", [])}  # fmt: skip
    return retrieved | frames


def _film(movie: EpisodeVideo, episode: Episode, d: Decision, views, bev) -> None:
    """The decision's frame, then its move's frames beside the same BEV."""
    kind = d.action.get("type", "?")
    if views:
        movie.add(compose(views, bev, f"decision {d.index}: {kind}"), DECISION_S)
    for i, fid in enumerate(d.frame_ids):
        text = f"decision {d.index}: {kind}, move {i + 1}/{len(d.frame_ids)}"
        movie.add(compose([np.asarray(episode.store.rgb(fid))], bev, text), MOVE_S)
