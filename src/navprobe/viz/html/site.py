"""Writing an episode's site: its page and pictures. Pages open from disk (file://) with
no server and no network. The run site of an evaluation is `navprobe.eval.report_site`."""

from __future__ import annotations

import os
from pathlib import Path

from navprobe.viz.html.episode_data import load_episode
from navprobe.viz.html.episode_page import episode_page
from navprobe.viz.html.episode_pictures import draw_pictures

SITE_DIR = Path("report") / "site"
PAGE = "index.html"


def write_episode_site(episode_folder: Path, out: Path | None = None, video: bool = False,
                       back: Path | None = None) -> Path:  # fmt: skip
    """Write the page of an episode folder into `out` (default `<folder>/report/site`)
    with its images (and its video on request); the path of its index.html. `back` is
    the run page the episode page links to."""
    folder = Path(episode_folder)
    out = Path(out) if out is not None else folder / SITE_DIR
    out.mkdir(parents=True, exist_ok=True)
    episode = load_episode(folder)
    pics = draw_pictures(episode, out, video)
    link = Path(os.path.relpath(back, out)).as_posix() if back is not None else None
    page = out / PAGE
    page.write_text(episode_page(episode, pics, link, out), encoding="utf-8")
    return page
