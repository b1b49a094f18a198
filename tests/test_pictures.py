"""The pictures the commands write, as a user gets them: route pictures with a legend and
the success zone, panoramas with view labels, a depth sheet with its colour bar."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from navprobe.cli.oracle import EXECUTED, ZONE
from navprobe.drawing.frames import depth_to_rgb
from navprobe.episodes import load_episode
from navprobe.sim.house import HouseSpec, generate_house
from navprobe.sim.plan_image import PlanPainter

NAVPROBE = Path(sys.executable).with_name("navprobe")
W, H = 160, 90


def navprobe(*args: str) -> subprocess.CompletedProcess:
    res = subprocess.run([str(NAVPROBE), *args], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return res


def _png(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


@pytest.fixture(scope="module")
def objectnav_route(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle")
    navprobe("sim", "episodes", "--kind", "objectnav", "--count", "1", "--out", str(out / "eps"))
    ref = f"{out / 'eps' / 'val' / 'val.json.gz'}#0"
    navprobe("sim", "oracle", "--episode", ref, "--out", str(out / "o"))
    return load_episode(ref), out / "o" / "route.png"


def test_the_route_picture_has_a_legend_below_the_plan(objectnav_route):
    episode, route = objectnav_route
    spec = HouseSpec.parse(episode.scene_id)
    plain = PlanPainter(generate_house(spec.seed, spec.floors)).paint_layout().image
    picture = _png(route)
    assert picture.shape[1] == plain.width and picture.shape[0] > plain.height  # the band
    band = picture[plain.height :].reshape(-1, 3)
    for colour in (ZONE, EXECUTED):  # the zone's swatch edge and the path's line
        assert (band == colour).all(axis=1).any(), colour


def test_the_objectnav_success_zone_covers_the_goal_view_points(objectnav_route):
    episode, route = objectnav_route
    spec = HouseSpec.parse(episode.scene_id)
    painter = PlanPainter(generate_house(spec.seed, spec.floors)).paint_layout()
    plain, picture = np.asarray(painter.image), _png(route)[: painter.image.height]
    tinted = 0
    for goal in episode.object_goals:
        for vp in goal.view_points:
            u, v = (round(c) for c in painter.to_px(vp[0], vp[2]))
            tinted += not np.array_equal(picture[v, u], plain[v, u])
    views = sum(len(g.view_points) for g in episode.object_goals)
    assert tinted >= 0.9 * views  # paths and marks may cover a few
    assert (picture == ZONE).all(axis=2).sum() > 50  # the zone's opaque outline


def test_panoramas_name_their_views_and_the_depth_sheet_has_a_colour_bar(tmp_path):
    navprobe("sim", "render", "--seed", "2", "--width", str(W), "--height", str(H),
             "--out", str(tmp_path))  # fmt: skip
    rgb, depth = _png(tmp_path / "panorama_rgb.png"), _png(tmp_path / "panorama_depth.png")
    assert rgb.shape == (2 * H + 4, 2 * W + 4, 3)
    for top, left in ((0, 0), (0, W + 4), (H + 4, 0), (H + 4, W + 4)):  # a label per view
        corner = rgb[top + 1 : top + 6, left + 1 : left + 6]
        assert (corner.max(axis=2) < 60).mean() > 0.5
    assert depth.shape[0] > 2 * H + 4 + 20 and depth.shape[1] == 2 * W + 4
    bar = depth[2 * H + 4 + 2]
    near, far = depth_to_rgb(np.array([[0.0, 5.0]]), 5.0)[0]
    assert np.abs(bar[0].astype(int) - near).max() <= 3
    assert np.abs(bar[-1].astype(int) - far).max() <= 3
