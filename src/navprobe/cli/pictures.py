"""Writing the pictures the commands promise: panoramas and floor plans."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from navprobe.core.observation import DIRECTIONS
from navprobe.drawing.frames import (
    depth_colour_bar,
    depth_to_rgb,
    ids_to_rgb,
    labelled,
    save_png,
    tile,
)
from navprobe.sim.plan_image import PlanPainter


def save_panorama(sim, out: Path, stem: str) -> list[Path]:
    """Render the 4 views at 0/90/180/270 deg (left of the front is +90) and save RGB,
    depth and id sheets, each view labelled with its name and heading; the depth sheet
    has a colour bar in metres below it."""
    frames = [sim.render(k * math.pi / 2) for k in range(4)]
    camera = sim.config.camera
    sheets = {
        "rgb": [f.rgb for f in frames],
        "depth": [depth_to_rgb(f.depth, camera.max_depth) for f in frames],
        "ids": [ids_to_rgb(f.instance) for f in frames],
    }
    paths = []
    for kind, images in sheets.items():
        views = [labelled(im, f"{DIRECTIONS[k]} {90 * k} deg") for k, im in enumerate(images)]
        sheet = tile(views, cols=2)
        if kind == "depth":
            sheet = np.vstack([sheet, depth_colour_bar(sheet.shape[1], camera.min_depth,
                                                       camera.max_depth)])  # fmt: skip
        p = out / f"{stem}_{kind}.png"
        save_png(sheet, p)
        paths.append(p)
    return paths


def save_plan(house, path: Path, paths=(), marks=(), zones=(), legend=()) -> Path:
    """Floor plan with shaded zones [(inside per floor, x0, z0, res, colour)] under paths
    [(positions, floors, colour)] and marks [(p, floor, label, colour)], and a legend
    [(kind, colour, text)] below (see `PlanPainter.legend`)."""
    painter = PlanPainter(house).paint_layout()
    for inside, x0, z0, res, color in zones:
        painter.paint_zone(inside, x0, z0, res, color)
    for positions, floors, color in paths:
        painter.paint_path(positions, floors, color)
    for p, floor, label, color in marks:
        painter.mark(p, floor, color, label)
    if legend:
        painter.legend(legend)
    painter.save(path)
    return path
