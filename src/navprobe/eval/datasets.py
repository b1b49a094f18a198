"""Evaluation datasets: episode files or built-in sets, episode lists and stratified subsets.

A dataset is named by a path (an R2R-CE, RxR-CE or HM3D ObjectNav episode file, or a
folder holding exactly one) or by a built-in spec `builtin:<kind>[:<count>[:<seed>]]`
(kind vln | objectnav, count default 100, seed default `navprobe.DEFAULT_SEED`), or
by `builtin:scenario:<name>`: a purpose-written episode of `navprobe.sim.scenarios`
(a scenario name, or the group vln | objectnav).
Episode lists are JSON arrays of `{"id": ..., "scene_id": ...}`, the format of the
published 100-episode subsets: `id` an int or a string, `scene_id` a scene path or a scene name.
"""

from __future__ import annotations

import json
import os
import random
import re
import tempfile
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navprobe import DEFAULT_SEED
from navprobe.core.episode import EPISODE_KINDS, EpisodeSpec
from navprobe.episodes.formats import (
    GT_SUFFIX,
    GZ_JSON,
    RXR_ROLES,
    DatasetError,
    load_episodes,
    read_json,
    scene_name,
)

BUILTIN = "builtin"
BUILTIN_COUNT, BUILTIN_SEED = 100, DEFAULT_SEED
BUILTIN_FORMAT = "builtin:<kind>[:<count>[:<seed>]]"
SCENARIO_PREFIX = BUILTIN + ":scenario:"
STRATA = ("scene", "language", "none")
LIST_FORMAT = 'a JSON array of {"id", "scene_id"} objects'
_ROLE = re.compile(r"_(" + "|".join(RXR_ROLES) + r")$")


@dataclass(frozen=True)
class Dataset:
    """Episodes to evaluate and where they came from."""

    name: str  # as the user gave it
    benchmark: str  # "R2R-CE" | "RxR-CE" | "HM3D-ObjectNav" | "builtin-vln" | "builtin-objectnav"
    kind: str  # "vln" | "objectnav"
    episodes: tuple[EpisodeSpec, ...]
    source: str  # resolved file/folder, or the builtin spec


# ---------------------------------------------------------------- opening


def open_dataset(
    name_or_path: str,
    *,
    languages: Sequence[str] | None = None,
    gt: str | Path | None = None,
) -> Dataset:
    """The dataset named by a path or a built-in spec (see the module docstring).

    `languages` keeps RxR-CE episodes whose language equals an entry or starts with
    `entry-` (so "en" takes en-US and en-IN); each entry must match. `gt` is a VLN-CE
    ground-truth file to use instead of the one found beside the episode file. Raises
    DatasetError (one line) for anything that cannot be opened as asked.
    """
    if name_or_path.startswith(BUILTIN + ":"):
        if gt is not None:
            raise DatasetError(f"{name_or_path}: a ground-truth file applies to VLN-CE files only")
        dataset = _builtin(name_or_path)
    else:
        dataset = _from_file(name_or_path, gt)
    return dataset if languages is None else _filter_languages(dataset, languages)


def _builtin(spec: str) -> Dataset:
    if spec.startswith(SCENARIO_PREFIX):
        return _scenarios(spec)
    kind, count, seed = parse_builtin(spec)
    from navprobe.sim.episodes import iter_episodes

    episodes = tuple(iter_episodes(kind, count, seed))
    source = f"{BUILTIN}:{kind}:{count}:{seed}"
    return Dataset(spec, f"{BUILTIN}-{kind}", kind, episodes, source)


def _scenarios(spec: str) -> Dataset:
    from navprobe.sim.scenarios import GROUPS, SCENARIOS, scenario_set

    name = spec[len(SCENARIO_PREFIX) :]
    if name not in SCENARIOS and name not in GROUPS:
        known = ", ".join([*SCENARIOS, *GROUPS])
        raise DatasetError(f"{spec!r}: unknown scenario {name!r} (expected one of {known})")
    episodes = scenario_set(name)
    kind = episodes[0].kind
    return Dataset(spec, f"{BUILTIN}-{kind}", kind, episodes, spec)


def parse_builtin(spec: str) -> tuple[str, int, int]:
    """(kind, count, seed) of `builtin:<kind>[:<count>[:<seed>]]`; count >= 1, seed >= 0."""
    parts = spec.split(":")
    if parts[0] != BUILTIN or not 2 <= len(parts) <= 4:
        raise DatasetError(f"{spec!r}: expected {BUILTIN_FORMAT}")
    kind = parts[1]
    if kind not in EPISODE_KINDS:
        raise DatasetError(f"{spec!r}: kind must be vln or objectnav, got {kind!r}")
    count = _number(parts[2], "count", 1, spec) if len(parts) > 2 else BUILTIN_COUNT
    seed = _number(parts[3], "seed", 0, spec) if len(parts) > 3 else BUILTIN_SEED
    return kind, count, seed


def _number(text: str, name: str, least: int, spec: str) -> int:
    if not re.fullmatch(r"[0-9]+", text) or int(text) < least:
        raise DatasetError(f"{spec!r}: {name} must be an integer >= {least}, got {text!r}")
    return int(text)


def _from_file(name: str, gt: str | Path | None) -> Dataset:
    path = episode_file(name)
    episodes = tuple(load_episodes(path, gt))
    if not episodes:
        raise DatasetError(f"{path}: no episodes")
    kind = episodes[0].kind
    if gt is not None and kind != "vln":
        raise DatasetError(f"{path}: a ground-truth file applies to VLN-CE files only")
    return Dataset(name, _benchmark(path, episodes), kind, episodes, str(path))


def episode_file(name: str | Path) -> Path:
    """`name` if it is a file, else the only episode file (`*.json.gz`, not `*_gt`) in it."""
    path = Path(name)
    if path.is_file():
        return path
    if not path.is_dir():
        raise DatasetError(f"{path}: no such file or folder (expected an episode file)")
    files = sorted(p for p in path.glob("*" + GZ_JSON) if not p.name.endswith(GT_SUFFIX))
    if len(files) != 1:
        found = ", ".join(p.name for p in files) or "none"
        raise DatasetError(f"{path}: expected one episode file in the folder, found {found}")
    return files[0]


def _benchmark(path: Path, episodes: Sequence[EpisodeSpec]) -> str:
    kind = episodes[0].kind
    if all(e.scene_id.startswith(BUILTIN + "/") for e in episodes):
        return f"{BUILTIN}-{kind}"
    if kind == "objectnav":
        return "HM3D-ObjectNav"
    rxr = _ROLE.search(_stem(path)) or any(e.language is not None for e in episodes)
    return "RxR-CE" if rxr else "R2R-CE"


def _stem(path: Path) -> str:
    return path.name[: -len(GZ_JSON)] if path.name.endswith(GZ_JSON) else path.stem


def _filter_languages(dataset: Dataset, languages: Sequence[str]) -> Dataset:
    if dataset.benchmark != "RxR-CE":
        raise DatasetError(f"{dataset.source}: languages apply to RxR-CE, not {dataset.benchmark}")
    wanted = [w.strip() for w in languages if w.strip()]
    if not wanted:
        raise DatasetError(f"{dataset.source}: no language given")
    available = sorted({str(e.language) for e in dataset.episodes})
    for w in wanted:
        if not any(_language_matches(a, w) for a in available):
            raise DatasetError(
                f"{dataset.source}: no episode in language {w!r} (has {', '.join(available)})"
            )
    kept = tuple(
        e for e in dataset.episodes if any(_language_matches(str(e.language), w) for w in wanted)
    )
    return Dataset(dataset.name, dataset.benchmark, dataset.kind, kept, dataset.source)


def _language_matches(language: str, wanted: str) -> bool:
    language, wanted = language.lower(), wanted.lower()
    return language == wanted or language.startswith(wanted + "-")


# ---------------------------------------------------------------- episode lists


def read_episode_list(path: str | Path) -> list[tuple[str, str]]:
    """(scene_id, episode_id) pairs of an episode list file, in its order, ids as str."""
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, list) or not data:
        raise DatasetError(f"{path}: expected {LIST_FORMAT} (non-empty)")
    return [_list_entry(path, i, item) for i, item in enumerate(data)]


def _list_entry(path: Path, index: int, item: Any) -> tuple[str, str]:
    where = f"{path}: entry {index}"
    if not isinstance(item, dict) or "id" not in item or "scene_id" not in item:
        raise DatasetError(f"{where}: expected an object with 'id' and 'scene_id' ({LIST_FORMAT})")
    episode_id, scene_id = item["id"], item["scene_id"]
    if isinstance(episode_id, bool) or not isinstance(episode_id, (int, str)) or episode_id == "":
        raise DatasetError(f"{where}: 'id' must be an integer or a non-empty string")
    if not isinstance(scene_id, str) or not scene_id:
        raise DatasetError(f"{where}: 'scene_id' must be a non-empty string")
    return scene_id, str(episode_id)


def write_episode_list(path: str | Path, episodes: Iterable[EpisodeSpec]) -> None:
    """Write `episodes` as an episode list, one entry a line; decimal ids as integers.

    The file is replaced atomically (a temporary file beside it, then a rename).
    """
    path = Path(path)
    entries = [{"id": _list_id(e.episode_id), "scene_id": e.scene_id} for e in episodes]
    text = "[\n" + ",\n".join(json.dumps(entry, ensure_ascii=False) for entry in entries)
    _write_atomic(path, text + "\n]\n")


def _list_id(episode_id: str) -> int | str:
    return int(episode_id) if re.fullmatch(r"0|[1-9][0-9]*", episode_id) else episode_id


def _write_atomic(path: Path, text: str) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise DatasetError(f"{path}: cannot write ({e.strerror or e})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as e:
        raise DatasetError(f"{path}: cannot write ({e.strerror or e})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def select_episodes(
    dataset: Dataset, refs: list[tuple[str, str]], list_path: str
) -> tuple[EpisodeSpec, ...]:
    """The episodes of `refs` ((scene_id, episode_id) pairs), in the list's order.

    Scenes match by `scene_name`, so a list may give a scene path or a bare name.
    Raises DatasetError naming `list_path` for a duplicate or an unknown entry.
    """
    keys = [(scene_name(scene), episode_id) for scene, episode_id in refs]
    duplicates = [k for k, n in Counter(keys).items() if n > 1]
    if duplicates:
        raise DatasetError(
            f"{list_path}: {len(duplicates)} duplicate entries, first {_ref(duplicates[0])}"
        )
    index = {(scene_name(e.scene_id), e.episode_id): e for e in dataset.episodes}
    unknown = [k for k in keys if k not in index]
    if unknown:
        shown = ", ".join(_ref(k) for k in unknown[:5])
        raise DatasetError(
            f"{list_path}: {len(unknown)} of {len(keys)} entries match no episode of "
            f"{dataset.source}: {shown}{' ...' if len(unknown) > 5 else ''}"
        )
    return tuple(index[k] for k in keys)


def _ref(key: tuple[str, str]) -> str:
    return f"{key[0]}#{key[1]}"


# ---------------------------------------------------------------- subsets and summaries


def stratum(spec: EpisodeSpec, by: str) -> str:
    """The stratum of an episode: its scene name, its language, or "all" (by "none")."""
    if by == "scene":
        return scene_name(spec.scene_id)
    if by == "language":
        if spec.language is None:
            raise DatasetError(f"episode {spec.episode_id!r} has no language to stratify by")
        return spec.language
    if by == "none":
        return "all"
    raise ValueError(f"stratify by must be one of {', '.join(STRATA)}, got {by!r}")


def stratified_subset(
    episodes: Sequence[EpisodeSpec], n: int, by: str, seed: int
) -> list[EpisodeSpec]:
    """`n` episodes drawn without replacement, each stratum in proportion to its size.

    Quotas are `n * size / total` rounded down, the rest going to the largest
    remainders (ties: larger stratum, then name). Deterministic for a seed; the result
    keeps the input order.
    """
    episodes = list(episodes)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if n > len(episodes):
        raise ValueError(f"n = {n} is more than the {len(episodes)} episodes to draw from")
    groups: dict[str, list[int]] = {}
    for i, spec in enumerate(episodes):
        groups.setdefault(stratum(spec, by), []).append(i)
    rng = random.Random(seed)
    quotas = _quotas({k: len(v) for k, v in groups.items()}, n)
    chosen = [i for key in sorted(groups) for i in rng.sample(groups[key], quotas[key])]
    return [episodes[i] for i in sorted(chosen)]


def _quotas(sizes: dict[str, int], n: int) -> dict[str, int]:
    """Largest-remainder apportionment of `n` over `sizes` (exact integer arithmetic)."""
    total = sum(sizes.values())
    quotas = {k: n * size // total for k, size in sizes.items()}
    by_remainder = sorted(sizes, key=lambda k: (-(n * sizes[k] % total), -sizes[k], k))
    for key in by_remainder[: n - sum(quotas.values())]:
        quotas[key] += 1
    return quotas


def describe(dataset: Dataset) -> dict[str, Any]:
    """Counts of a dataset for `dataset show`.

    Keys: name, benchmark, kind, source, episodes (total), splits, scenes, languages,
    roles, categories (each a dict name -> count, most frequent first; empty when not
    applicable) and, for VLN, without_ground_truth (episodes with no gt path).
    """
    episodes = dataset.episodes
    summary: dict[str, Any] = {
        "name": dataset.name,
        "benchmark": dataset.benchmark,
        "kind": dataset.kind,
        "source": dataset.source,
        "episodes": len(episodes),
        "splits": {split_name(dataset.source): len(episodes)},
        "scenes": _counts(scene_name(e.scene_id) for e in episodes),
        "languages": _counts(e.language for e in episodes if e.language is not None),
        "roles": _counts(e.info["role"] for e in episodes if isinstance(e.info.get("role"), str)),
        "categories": _counts(e.object_category for e in episodes if e.object_category),
    }
    if dataset.kind == "vln":
        summary["without_ground_truth"] = sum(not e.gt_locations for e in episodes)
    return summary


def split_name(source: str) -> str:
    """Split of an episode file: `val_unseen` for `val_unseen/val_unseen_guide.json.gz`.

    Folder-named stems give the folder (`val/val_bertidx` -> val), content files their
    split folder, RxR stems lose the role; other files keep their stem; built-in sets
    are "builtin".
    """
    if source.startswith(BUILTIN + ":"):
        return BUILTIN
    path = Path(source)
    if path.parent.name == "content":
        return path.parent.parent.name
    stem, folder = _ROLE.sub("", _stem(path)), path.parent.name
    return folder if folder and (stem == folder or stem.startswith(folder + "_")) else stem


def _counts(values: Iterable[str | None]) -> dict[str, int]:
    counts = Counter(str(v) for v in values)
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
