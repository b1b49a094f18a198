"""Built-in episodes and houses as a Habitat data root, for the Habitat server.

The data root holds `data/` as habitat-lab's benchmark configs expect it (the paths of
`navprobe_envkit.habitat.config.BENCHMARKS`):

- `data/scene_datasets/builtin/<house>/<house>.glb` and `<house>.stage_config.json`: each
  house's scene (`habitat_scene`), named in episodes as `builtin/<house>/<house>.glb`
  under the scenes folder, as Matterport3D's `mp3d/<id>/<id>.glb` are;
- VLN: `data/datasets/R2R_VLNCE_v1-3_preprocessed/<split>/<split>.json.gz` and
  `<split>_gt.json.gz` (VLN-CE R2R);
- RxR: the same VLN episodes as RxR-CE guide files,
  `data/datasets/RxR_VLNCE_v0/<split>/<split>_guide.json.gz` and `..._guide_gt.json.gz`,
  every instruction `en-US` (the built-in instructions are English);
- ObjectNav: `data/datasets/objectnav/hm3d/v2/<split>/<split>.json.gz` and its
  `content/<house>.json.gz` files (HM3D ObjectNav v2).

No navmesh is written: habitat-lab (0.2.5 and later) builds one for the configured agent
when it loads a scene (`default_agent_navmesh`), from the agent's radius and height and
its 0.2 m climb and 45 degree slope. The same episode files run on the built-in
simulator too (`--env builtin` reads the scene file names as its houses).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from navprobe.episodes.formats import EpisodeSpec
from navprobe.episodes.writers import (
    write_objectnav_dataset,
    write_rxr_dataset,
    write_vln_dataset,
)
from navprobe.sim.habitat_scene import write_scene
from navprobe.sim.house import HouseSpec, generate_house

SCENES_DIR = Path("data/scene_datasets")
EPISODE_DIRS = {
    "vln": Path("data/datasets/R2R_VLNCE_v1-3_preprocessed"),
    "rxr": Path("data/datasets/RxR_VLNCE_v0"),
    "objectnav": Path("data/datasets/objectnav/hm3d/v2"),
}
KINDS = tuple(EPISODE_DIRS)
SERVER_CONFIG = {"vln": "r2r", "rxr": "rxr", "objectnav": "objectnav"}
EPISODE_FILES = {"vln": "{split}.json.gz", "rxr": "{split}_guide.json.gz",
                 "objectnav": "{split}.json.gz"}  # fmt: skip
RXR_LANGUAGE = "en-US"


def episode_kind(kind: str) -> str:
    """The episodes `kind` is made of: RxR's are VLN episodes."""
    return "vln" if kind == "rxr" else kind


def episode_file(root: Path, kind: str, split: str) -> Path:
    """The episode file of `kind` on `split` under the data root `root`."""
    return episode_folder(root, kind, split) / EPISODE_FILES[kind].format(split=split)


def as_exported(episode: EpisodeSpec) -> EpisodeSpec:
    """`episode` naming its house by the exported scene file."""
    return dataclasses.replace(episode, scene_id=HouseSpec.parse(episode.scene_id).scene_file)


def numbered_in_scene(episodes: list[EpisodeSpec]) -> list[EpisodeSpec]:
    """ObjectNav episodes with each id its index among its scene's episodes, in order:
    the index in the scene's content file, which is how habitat-lab numbers them (and
    how the server finds them)."""
    seen: dict[str, int] = {}
    out = []
    for e in episodes:
        index = seen.get(e.scene_id, 0)
        seen[e.scene_id] = index + 1
        out.append(dataclasses.replace(e, episode_id=str(index)))
    return out


def episode_folder(root: Path, kind: str, split: str) -> Path:
    """Where the episodes of `kind` on `split` go under the data root `root`."""
    return root / EPISODE_DIRS[kind] / split


def export(
    kind: str,
    episodes: Iterable[EpisodeSpec],
    root: Path,
    split: str,
    on_house: Callable[[str], None] = lambda name: None,
) -> list[Path]:
    """Write `episodes` of `kind` ("vln" | "rxr" | "objectnav"; RxR takes VLN episodes)
    and their houses' scenes under the data root `root`; `on_house` is called with each
    house's name once written. Returns the files written."""
    eps = [as_exported(e) for e in episodes]
    if kind == "objectnav":
        eps = numbered_in_scene(eps)
    if kind == "rxr":
        eps = [dataclasses.replace(e, language=RXR_LANGUAGE) for e in eps]
    written: list[Path] = []
    for spec in _houses(eps):
        house = generate_house(spec.seed, spec.floors)
        written += write_scene(house, root / SCENES_DIR / spec.scene_id, spec.name)
        on_house(spec.name)
    folder = root / EPISODE_DIRS[kind]
    if kind == "rxr":
        return written + write_rxr_dataset(eps, folder, split, "guide")
    write = write_vln_dataset if kind == "vln" else write_objectnav_dataset
    return written + write(eps, folder, split)


def scene_folders(episodes: Iterable[EpisodeSpec], root: Path) -> list[Path]:
    """The folder under the data root `root` that `export` writes each house of
    `episodes` to, once per house, in the order written."""
    return [root / SCENES_DIR / spec.scene_id for spec in _houses([as_exported(e)
                                                                   for e in episodes])]  # fmt: skip


def _houses(eps: list[EpisodeSpec]) -> Iterator[HouseSpec]:
    seen: set[HouseSpec] = set()
    for e in eps:
        spec = HouseSpec.parse(e.scene_id)
        if spec not in seen:
            seen.add(spec)
            yield spec
