"""From the options of `navprobe eval` to what runs: episodes, configurations, executor.

Everything that can be wrong with the input is found here, before any episode starts:
an unreadable dataset or episode list, unknown ids, scenes the environment cannot
load, bad options, a Ray address that does not answer. Each is a one-line ValueError.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from navprobe import DEFAULT_SEED
from navprobe.agent.config import ABLATIONS, AgentConfig
from navprobe.core.camera import CameraConfig
from navprobe.core.episode import EpisodeSpec
from navprobe.eval.env_slots import split_env_spec
from navprobe.eval.executors import Executor, make_executor
from navprobe.eval.jobs import RunSettings
from navprobe.eval.runner import make_settings
from navprobe.perception.factory import check_detector
from navprobe.reasoning.config import BackendConfig
from navprobe.reasoning.factory import REASONERS, ReasonerOptions

CACHE_MODES = ("off", "readwrite", "replay")


@dataclass(frozen=True)
class EvalRequest:
    """The options of `navprobe eval`, as given."""

    dataset: str
    out: Path
    episodes: Path | None = None
    list_numbering: str = "file"  # or "global": the published HM3D-v2 list's counter
    languages: str | None = None
    limit: int | None = None
    runs: int = 3
    workers: int = 1
    executor: str = "local"
    ray_address: str | None = None
    reasoner: str = "scripted"
    backend: BackendConfig | None = None  # the openai reasoner's model settings
    ablation: str = "full"
    cache: str = "off"
    cache_path: Path | None = None
    prices: Path | None = None
    max_decisions: int = 40
    max_actions: int = 500  # the episode's action budget
    index_geometry: bool = False  # metric geometry in the memory index
    resolution: str = "960x540"
    seed: int = DEFAULT_SEED
    env: str = "builtin"
    env_timeout_s: float = 60.0
    detector: str = "sensor"
    yolo_weights: Path | None = None
    keep_records: str = "compact"  # after each episode (memory.records_kept)
    agent: AgentConfig | None = None  # one configuration as a whole (`eval --config`) ...
    camera: CameraConfig | None = None  # ... and its camera, instead of the flags'


@dataclass
class EvalPlan:
    """The episodes, one `RunSettings` per ablation, and the executor to run them on."""

    episodes: tuple[EpisodeSpec, ...]
    settings: list[RunSettings]
    executor: Executor


def prepare(req: EvalRequest) -> EvalPlan:
    """Check every option and build the plan; ValueError (one line) for bad input."""
    _check_options(req)
    check_env(req.env, req.workers)
    dataset, episodes = _episodes(req)
    camera = req.camera or parse_resolution(req.resolution)
    prices = _prices(req.prices)
    opts = ReasonerOptions(name=req.reasoner, backend=req.backend, cache_mode=req.cache,
                           cache_path=req.cache_path)  # fmt: skip
    agents = [req.agent] if req.agent else [AgentConfig(ablation=a, max_decisions=req.max_decisions,
                                                        max_actions=req.max_actions,
                                                        index_geometry=req.index_geometry)
                                            for a in parse_ablations(req.ablation)]  # fmt: skip
    settings = [
        make_settings(dataset=req.dataset, benchmark=dataset.benchmark, agent=agent,
                      reasoner=opts, camera=camera, seed=req.seed, out=req.out, prices=prices,
                      env=req.env, env_timeout_s=req.env_timeout_s, detector=req.detector,
                      yolo_weights=req.yolo_weights, keep_records=req.keep_records)
        for agent in agents
    ]  # fmt: skip
    return EvalPlan(episodes, settings, make_executor(req.executor, req.workers, req.ray_address))


def _check_options(req: EvalRequest) -> None:
    if req.runs < 1:
        raise ValueError(f"--runs must be at least 1, got {req.runs}")
    if req.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {req.workers}")
    if req.limit is not None and req.limit < 1:
        raise ValueError(f"--limit must be at least 1, got {req.limit}")
    if req.max_decisions < 1:
        raise ValueError(f"--max-decisions must be at least 1, got {req.max_decisions}")
    if req.max_actions < 1:
        raise ValueError(f"--max-actions must be at least 1, got {req.max_actions}")
    if req.reasoner not in REASONERS:
        raise ValueError(f"--reasoner must be one of {', '.join(REASONERS)}, got {req.reasoner!r}")
    if req.reasoner == "openai" and req.backend is None:
        raise ValueError("--reasoner openai needs a model: --model NAME or --model-config FILE")
    if req.cache not in CACHE_MODES:
        raise ValueError(f"--cache must be one of {', '.join(CACHE_MODES)}, got {req.cache!r}")
    if req.list_numbering not in ("file", "global"):
        raise ValueError(f"--list-numbering must be file or global, got {req.list_numbering!r}")
    if req.env_timeout_s <= 0:
        raise ValueError(f"--env-timeout must be positive, got {req.env_timeout_s}")
    check_detector(req.detector, req.yolo_weights)
    if req.cache == "replay" and (req.cache_path is None or not req.cache_path.is_file()):
        raise ValueError(f"--cache replay needs a recorded cache file; {req.cache_path} is not one")


def check_env(spec: str, workers: int) -> None:
    """`--env` names `builtin` or at least one remote server per worker."""
    from navprobe.envs.factory import check_env_spec

    addresses = split_env_spec(spec)
    for address in addresses:
        check_env_spec(address)
    if "builtin" in addresses and len(addresses) > 1:
        raise ValueError(f"--env: builtin cannot be listed with remote servers, got {spec!r}")
    if addresses != ["builtin"] and len(set(addresses)) < workers:
        raise ValueError(f"--env: a server serves one worker at a time; {workers} workers need "
                         f"{workers} addresses, got {len(set(addresses))}")  # fmt: skip


def parse_ablations(text: str) -> list[str]:
    """`full,no_ekm` -> ["full", "no_ekm"]; each must be a known ablation, no repeats."""
    names = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in names if a not in ABLATIONS]
    if unknown or not names:
        raise ValueError(f"--ablation must list names from {', '.join(ABLATIONS)}, got {text!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"--ablation names a configuration twice: {text!r}")
    return names


def parse_resolution(text: str) -> CameraConfig:
    """`960x540` -> a camera of that size (other settings: the paper's)."""
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or int(w) < 16 or int(h) < 16:
        raise ValueError(f"--resolution must be WIDTHxHEIGHT (at least 16x16), got {text!r}")
    return CameraConfig(width=int(w), height=int(h))


def _prices(path: Path | None):
    from navprobe.eval.costs import load_prices

    return load_prices(path) if path is not None else None


def _episodes(req: EvalRequest):
    from navprobe.eval.datasets import open_dataset, select_episodes

    languages = [x.strip() for x in req.languages.split(",")] if req.languages else None
    dataset = open_dataset(req.dataset, languages=languages)
    episodes = dataset.episodes
    if req.episodes is not None:
        episodes = select_episodes(dataset, _list_refs(req, dataset), str(req.episodes))
    episodes = tuple(episodes[: req.limit] if req.limit else episodes)
    if not episodes:
        raise ValueError(f"{req.dataset}: no episodes to evaluate")
    if req.env == "builtin":
        check_scenes(episodes)
    return dataset, episodes


def _list_refs(req: EvalRequest, dataset) -> list[tuple[str, str]]:
    """(scene_id, episode_id) of the episode list. `global` numbering (the authors'
    published HM3D-v2 list: one counter over the content files sorted by scene name)
    is translated to the index in each content file, the id habitat-lab gives."""
    from navprobe.eval.datasets import read_episode_list

    if req.list_numbering == "file":
        return read_episode_list(req.episodes)
    if dataset.benchmark != "HM3D-ObjectNav":
        raise ValueError(
            f"--list-numbering global is for HM3D ObjectNav lists, not {dataset.benchmark}"
        )
    from navprobe_envkit.habitat.datasets import translate_published_list

    read_episode_list(req.episodes)  # the list's own form, checked with its messages
    try:
        return translate_published_list(str(req.episodes), dataset.source)
    except ValueError as err:
        raise ValueError(f"{req.episodes}: {err}") from None


def check_scenes(episodes: tuple[EpisodeSpec, ...]) -> None:
    """ValueError naming the first scene the built-in environment cannot load."""
    from navprobe.sim.house import HouseSpec

    for ep in episodes:
        try:
            HouseSpec.parse(ep.scene_id)
        except ValueError:
            raise ValueError(
                f"scene {ep.scene_id!r} (episode {ep.episode_id}) is not a built-in house; "
                "the built-in environment runs only builtin/house_s<seed>_f<floors> scenes"
            ) from None
