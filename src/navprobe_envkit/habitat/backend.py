"""The Habitat backend: habitat-lab's Env behind the server kit's backend interface.

NEEDS habitat-sim and habitat-lab (0.3.x; 0.2.5+ where the API allows), EGL (a GPU, or
the CPU through Mesa with `gpu_device_id` -1) and the benchmark's episode and scene
files. Tested (tests marked `habitat`) with habitat-sim 0.3.3 and habitat-lab 0.3.3 on
the CPU, on built-in houses exported as Habitat scenes (`navprobe sim export-habitat`);
NOT RUN on a GPU or on Matterport3D/HM3D scenes. Imported only when serving
(`python -m navprobe_envkit.habitat`).

Observations, moves and metrics are the protocol's records (`navprobe_envkit.protocol`):
Habitat world frame (y up, metres), yaw in radians, depth as metric z-depth.

Start-up (all before the simulator loads a scene): the data root is made absolute; the
dataset is built as habitat.Env would (`make_dataset(id_dataset=..., config=...)`), each
episode's scene dataset config made absolute, and every scene file checked at the path
the loader built; VLN needs its gt file (nDTW) and, unless `exact_dtw`, fastdtw.
Episodes are keyed (scene name, episode id) with habitat-lab's ids: ObjectNav ids are the
episode's index in its scene's content file.

With `semantic`, a semantic camera (the RGB camera's twin) gives each view's instance ids
and their categories (the scene's semantic annotations: HM3D `.semantic.txt`, MP3D
`.house`), for the sensor detector; scenes without annotations send none.
"""

from __future__ import annotations

import os
from typing import Any

import habitat
import numpy as np
from habitat.datasets import make_dataset
from habitat.tasks.nav.shortest_path_follower import ShortestPathFollower

from navprobe_envkit.habitat import config, datasets, follower, frames, metrics

TURN_ACTIONS = {True: follower.TURN_LEFT, False: follower.TURN_RIGHT}
OBJECTNAV_ID_HINT = (" (ObjectNav ids are the episode's index in its scene's content file, "
                     "as habitat-lab numbers them)")  # fmt: skip


class EpisodeOver(RuntimeError):
    """An action after STOP (the NavProbe client raises its own EpisodeOver for it)."""


class HabitatBackend:
    """One habitat-lab Env for one benchmark split, reset to the episodes clients ask for.

    `data_root` holds `data/` (datasets and scenes; resolved to an absolute path);
    `gpu_device_id` -1 renders on the CPU; `semantic` adds the semantic camera;
    `frame_every` is how often `move_to` records an RGB frame; `stop_radius` (planar
    metres) ends a `move_to`; `exact_dtw` computes nDTW by exact DTW instead of fastdtw.
    """

    name = "habitat"

    def __init__(
        self,
        benchmark: str,
        split: str,
        data_root: str = ".",
        gpu_device_id: int = 0,
        frame_every: int = 2,
        stop_radius: float = follower.STOP_RADIUS,
        exact_dtw: bool = False,
        semantic: bool = True,
    ) -> None:
        self.bench = config.benchmark(benchmark)
        self.data_root = os.path.abspath(data_root)
        self.frame_every, self.stop_radius, self.exact_dtw = frame_every, stop_radius, exact_dtw
        episode_file = os.path.join(self.data_root, self.bench.data_path.format(split=split))
        self._gt: dict[str, list] = {}
        if self.bench.kind == "vln":
            gt = datasets.require_gt_file(episode_file)
            self._gt = datasets.load_gt_locations(gt)
            if not exact_dtw:
                metrics.require_fastdtw()
        config.check_habitat_lab(habitat.__version__)
        base = habitat.get_config(self.bench.base_config)
        config.check_agent_names(
            base.habitat.simulator.agents.keys(), habitat.__version__, self.bench.base_config
        )
        settings = config.paper_settings(
            self.bench, split, self.data_root, config.Camera(), gpu_device_id, semantic
        )
        if self.bench.dataset_type == config.BENCHMARKS["rxr"].dataset_type:
            _register_rxr_dataset()
        overrides = config.sensor_overrides(semantic) + config.habitat_overrides(settings)
        cfg = habitat.get_config(self.bench.base_config, overrides)
        dataset = make_dataset(id_dataset=cfg.habitat.dataset.type, config=cfg.habitat.dataset)
        for e in dataset.episodes:
            e.scene_dataset_config = datasets.absolute_config(
                e.scene_dataset_config, self.data_root
            )
            datasets.check_files(e.scene_id, _built_files(e))
        if self.bench.kind == "vln":
            datasets.check_gt_covers((e.episode_id for e in dataset.episodes), self._gt, gt)
        self.env = habitat.Env(config=cfg, dataset=dataset)
        finder = self.env.sim.pathfinder
        if not (hasattr(finder, "get_island") and hasattr(finder, "is_navigable")):
            raise RuntimeError("habitat-sim before 0.2.3 has no navmesh island queries "
                               "(get_island, snap_point to an island): install 0.3.x")  # fmt: skip
        self._by_key = {
            datasets.episode_key({"scene_id": e.scene_id, "episode_id": e.episode_id}): e
            for e in self.env.episodes
        }
        self.camera = config.Camera()
        self._categories: dict[int, str] = {}
        self._reset_state(0)

    # -- backend interface -----------------------------------------------------------------
    def reset(self, episode: dict[str, Any]) -> dict[str, Any]:
        key = datasets.episode_key(episode)
        if key not in self._by_key:
            hint = OBJECTNAV_ID_HINT if self.bench.kind == "objectnav" else ""
            raise ValueError(
                f"episode {key[1]!r} of scene {key[0]!r} is not in this server's "
                f"{self.bench.name} split{hint}"
            )
        found = self._by_key[key]
        datasets.check_files(found.scene_id, _built_files(found))
        self.env.current_episode = found
        self._reset_state(episode.get("max_actions") or config.MAX_EPISODE_STEPS)
        self._last = self.env.reset()
        self._categories = _semantic_categories(self.env.sim) if "semantic" in self._last else {}
        self._positions = [self._pose()["position"]]
        self._follower = ShortestPathFollower(self.env.sim, self.stop_radius, return_one_hot=False)
        return self.observe()

    def observe(self) -> dict[str, Any]:
        return {"pose": self._pose(), "view": self._view(self._last), **self._state()}

    def turn(self, degrees: float, observe: bool = True) -> dict[str, Any]:
        """The observation after turning; with `observe=False` the state alone (the
        view is neither converted nor sent)."""
        action = TURN_ACTIONS[degrees > 0]
        for _ in range(round(abs(degrees) / config.TURN_ANGLE)):
            if not self._act(action):
                break
        return self.observe() if observe else self._state()

    def _state(self) -> dict[str, Any]:
        return {"actions_used": self._actions, "done": self._done()}

    def move_to(self, point: list, max_actions: int) -> dict[str, Any]:
        self._check_live()
        path: list = []
        frames_out: list = []
        start = self._actions
        goal = follower.choose_goal(
            point, self._pose()["position"], self._navigable, self._snap, self._island
        )
        if goal is None:  # nothing navigable on the agent's island: stay
            result = follower.FollowResult(0, False, self._budget_spent())
        else:

            def step(action: int) -> bool:
                if not self._act(action):
                    return False
                path.append(self._pose())
                if len(path) % self.frame_every == 0:
                    frames_out.append({"rgb": self._rgb(self._last), "pose": path[-1]})
                return True

            result = follower.follow(
                goal, self._next_action, step, self._distance_to, max_actions, self.stop_radius
            )
        return {
            "path": path,
            "frames": frames_out,
            "actions": self._actions - start,
            "reached": result.reached,
            "truncated": result.truncated,
            "actions_used": self._actions,
            "done": self._done(),
        }

    def stop(self) -> None:
        """End the episode. A STOP after the budget is spent (or once habitat's episode is
        over) is recorded but does not count: success and SPL stay 0, as in habitat-lab,
        where it would never run."""
        self._check_live()
        counted = metrics.stop_counts(self._actions, self._budget, self.env.episode_over)
        if counted:
            self._last = self.env.step(follower.STOP)
        self._actions += 1
        self._ended, self._stop_called = True, counted

    def metrics(self) -> dict[str, float]:
        """The benchmark's metrics and the success radius they used (m)."""
        return {**self._benchmark_metrics(), "success_radius": self.bench.success_distance}

    def _benchmark_metrics(self) -> dict[str, float]:
        episode = self.env.current_episode
        if self._positions is None:
            raise ValueError("metrics() needs an episode: call reset() first")
        if self.bench.kind == "objectnav":
            views = [v.agent_state.position for g in episode.goals for v in g.view_points]
            return metrics.objectnav_metrics(
                self._positions,
                views,
                self._geodesic,
                self._stop_called,
                self.bench.success_distance,
            )
        goal = list(episode.goals[0].position)
        return metrics.vln_metrics(
            self._positions,
            self._gt[str(episode.episode_id)],  # every id checked at start-up
            goal,
            self._geodesic,
            self._stop_called,
            self.bench.success_distance,
            exact_dtw=self.exact_dtw,
        )

    def close(self) -> None:
        self.env.close()

    # -- internals -------------------------------------------------------------------------
    def _reset_state(self, budget: int) -> None:
        self._budget, self._actions = budget, 0
        self._ended = self._stop_called = False  # STOP received / STOP that counted
        self._positions: list | None = None
        self._last: Any = None

    def _check_live(self) -> None:
        if self._positions is None:
            raise ValueError("no episode: call reset() first")
        if self._ended:
            raise EpisodeOver("the episode has ended (STOP was called)")

    def _budget_spent(self) -> bool:
        return self._actions >= self._budget or self.env.episode_over

    def _done(self) -> bool:
        return self._ended or self._budget_spent()

    def _act(self, action: int) -> bool:
        """One habitat action; False (nothing done) once the budget is spent."""
        self._check_live()
        if self._budget_spent():
            return False
        self._last = self.env.step(action)
        self._actions += 1
        self._positions.append(self._pose()["position"])
        return True

    def _pose(self) -> dict[str, Any]:
        state = self.env.sim.get_agent_state()
        return frames.agent_pose(state.position, state.rotation)

    def _rgb(self, observations: Any) -> np.ndarray:
        return np.ascontiguousarray(observations["rgb"][..., :3], dtype=np.uint8)

    def _view(self, observations: Any) -> dict[str, Any]:
        cam, pose = self.camera, self._pose()
        depth = frames.depth_metres(
            np.asarray(observations["depth"]), cam.min_depth, cam.max_depth, normalized=False
        )
        c2w = frames.camera_to_world(
            pose["position"], pose["yaw"], cam.sensor_height, cam.pitch_deg
        )
        return {
            "rgb": self._rgb(observations),
            "depth": depth,
            "intrinsics": np.array(frames.intrinsics(cam.width, cam.height, cam.hfov_deg)),
            "cam_to_world": np.array(c2w),
            "heading": 0.0,
            "min_depth": cam.min_depth,
            "max_depth": cam.max_depth,
            **self._segments(observations),
        }

    def _segments(self, observations: Any) -> dict[str, Any]:
        """The view's instance ids and the category of each id in view, or None for both
        when the scene has no semantic annotations (or no semantic camera is on)."""
        if not self._categories:
            return {"segmentation": None, "segment_names": None}
        ids = np.asarray(observations["semantic"]).reshape(self.camera.height, -1)
        seg = ids.astype(np.int32)
        names = {
            int(i): self._categories[int(i)] for i in np.unique(seg) if int(i) in self._categories
        }
        return {"segmentation": seg, "segment_names": names}

    def _next_action(self, goal: list) -> int:
        action = self._follower.get_next_action(np.asarray(goal, dtype=np.float32))
        return follower.STOP if action is None else int(action)

    def _geodesic(self, point: Any, goals: Any) -> float:
        """Geodesic metres from `point` to the nearest of `goals` (inf if unreachable)."""
        return float(self.env.sim.geodesic_distance(list(point), [list(g) for g in goals]))

    def _distance_to(self, goal: list) -> float:
        return follower.planar_distance(self._pose()["position"], goal)

    def _snap(self, point: list, island: int) -> list:
        target = np.asarray(point, dtype=np.float32)
        return list(self.env.sim.pathfinder.snap_point(target, island))

    def _island(self, point: list) -> int:
        return int(self.env.sim.pathfinder.get_island(np.asarray(point, dtype=np.float32)))

    def _navigable(self, point: list, max_y_delta: float) -> bool:
        target = np.asarray(point, dtype=np.float32)
        return bool(self.env.sim.pathfinder.is_navigable(target, max_y_delta))


def _semantic_categories(sim: Any) -> dict[int, str]:
    """Semantic id -> category name of the loaded scene's annotated objects (id 0 and
    unnamed or "Unknown" categories left out)."""
    scene = sim.semantic_scene
    out: dict[int, str] = {}
    for obj in getattr(scene, "objects", None) or []:
        category = obj.category.name() if obj is not None and obj.category is not None else ""
        if obj is not None and obj.semantic_id > 0 and category and category != "Unknown":
            out[int(obj.semantic_id)] = category
    return out


def _built_files(episode: Any) -> list:
    """The scene (and scene dataset config) of a loaded episode, as habitat built them."""
    config_file = getattr(episode, "scene_dataset_config", None)
    return datasets.built_scene_files(episode.scene_id, config_file)


def _register_rxr_dataset() -> None:
    """Register "RxR-VLN-CE-v1" (VLN-CE's name) unless some package already has: habitat-lab
    ships no RxR-CE dataset class, and its R2R class needs the R2R vocabulary."""
    from habitat.core.dataset import Dataset
    from habitat.core.registry import registry

    name = config.BENCHMARKS["rxr"].dataset_type
    if registry.get_dataset(name) is not None:
        return

    @registry.register_dataset(name=name)
    class RxRDataset(Dataset):
        # habitat.Env and make_dataset pass the dataset config as `config=` (as VLN-CE's
        # own RxR-VLN-CE-v1 class takes it).
        def __init__(self, config: Any = None) -> None:
            self.episodes = []
            if config is not None:
                path = config.data_path.format(split=config.split)
                self.episodes = [
                    _vln_episode(e, config.scenes_dir) for e in datasets.load_episodes(path)
                ]


def _vln_episode(raw: dict[str, Any], scenes_dir: str) -> Any:
    """habitat-lab's VLNEpisode of a raw VLN-CE episode (instruction text only)."""
    from habitat.tasks.nav.nav import NavigationGoal
    from habitat.tasks.vln.vln import InstructionData, VLNEpisode

    goals = [
        NavigationGoal(position=g["position"], radius=g.get("radius"))
        for g in raw.get("goals") or []
    ]
    return VLNEpisode(
        episode_id=str(raw["episode_id"]),
        scene_id=datasets.scene_path(str(raw["scene_id"]), scenes_dir),
        start_position=raw["start_position"],
        start_rotation=raw["start_rotation"],
        goals=goals,
        reference_path=raw.get("reference_path") or [],
        instruction=InstructionData(instruction_text=raw["instruction"]["instruction_text"]),
        trajectory_id=raw["trajectory_id"],
        info=raw.get("info"),
    )
