"""The paper's habitat-lab configuration for each benchmark, as plain data.

Keys are habitat-lab's hydra structured-config keys (0.2.3 and later: the agent lives
under `habitat.simulator.agents.main_agent`; the backend checks that the composed base
config has that agent before applying these settings). Units: metres; degrees for `hfov`
and `turn_angle` (both ints in habitat-lab's schema); radians for a sensor's
`orientation` (Euler x, y, z, so pitch first). `habitat_overrides` gives hydra override
strings for `habitat.get_config(base_config, overrides)`, which the runtime module calls;
this module never imports habitat.

Paths in the settings are absolute (the data root is resolved first): habitat-lab's
dataset loaders join `scenes_dir` to each episode's `scene_id`, and habitat-sim opens a
relative scene dataset config from the process's working directory.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import Any

AGENT_NAME = "main_agent"
SEMANTIC_SENSOR = "semantic_sensor"
MAIN_AGENT = f"habitat.simulator.agents.{AGENT_NAME}"
HM3D_V2_SCENE_DATASET = (
    "data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json"
)


@dataclass(frozen=True)
class Camera:
    """RGB-D camera of the paper: pixels, degrees, metres above the agent's base."""

    width: int = 960
    height: int = 540
    hfov_deg: int = 135  # habitat-lab types hfov as an int
    sensor_height: float = 1.2
    pitch_deg: float = -30.0
    min_depth: float = 0.1
    max_depth: float = 5.0


@dataclass(frozen=True)
class Benchmark:
    """One benchmark: its habitat-lab base config, dataset and task, and paper settings.

    `data_path` keeps habitat's `{split}` placeholder and is relative to the data root
    (the directory holding `data/`), as is `scene_dataset` ("default": none); distances
    are metres. `agent_height` also sizes the navmesh: habitat-lab rebuilds it from the
    agent's radius and height (`default_agent_navmesh`).
    """

    name: str
    kind: str  # "vln" or "objectnav"
    base_config: str
    dataset_type: str
    task_type: str
    data_path: str
    success_distance: float
    agent_radius: float
    agent_height: float
    scenes_dir: str = "data/scene_datasets"
    scene_dataset: str = "default"


BENCHMARKS: dict[str, Benchmark] = {
    "r2r": Benchmark(
        "r2r", "vln", "benchmark/nav/vln_r2r.yaml", "R2RVLN-v1", "VLN-v0",
        "data/datasets/R2R_VLNCE_v1-3_preprocessed/{split}/{split}.json.gz", 3.0, 0.10, 1.2,
    ),
    # habitat-lab has no RxR-CE dataset class; the backend registers "RxR-VLN-CE-v1"
    # (the name VLN-CE uses) when no installed package has.
    "rxr": Benchmark(
        "rxr", "vln", "benchmark/nav/vln_r2r.yaml", "RxR-VLN-CE-v1", "VLN-v0",
        "data/datasets/RxR_VLNCE_v0/{split}/{split}_guide.json.gz", 3.0, 0.10, 1.2,
    ),
    # Success within 1.0 m of a goal view point (the paper's; habitat-lab's ObjectNav
    # task says 0.1). HM3D-v2 episodes name `hm3d_v0.2/...` scenes.
    "objectnav": Benchmark(
        "objectnav", "objectnav", "benchmark/nav/objectnav/objectnav_hm3d.yaml",
        "ObjectNav-v1", "ObjectNav-v1",
        "data/datasets/objectnav/hm3d/v2/{split}/{split}.json.gz", 1.0, 0.18, 0.88,
        scene_dataset=HM3D_V2_SCENE_DATASET,
    ),
}  # fmt: skip

FORWARD_STEP = 0.25  # metres
TURN_ANGLE = 30  # degrees
MAX_EPISODE_STEPS = 500


def benchmark(name: str) -> Benchmark:
    """The benchmark called `name`, or ValueError listing the known ones."""
    if name not in BENCHMARKS:
        raise ValueError(f"unknown benchmark {name!r}: expected one of {', '.join(BENCHMARKS)}")
    return BENCHMARKS[name]


def paper_settings(
    bench: Benchmark,
    split: str,
    data_root: str = ".",
    camera: Camera | None = None,
    gpu_device_id: int = 0,
    semantic: bool = False,
) -> dict[str, Any]:
    """Dotted habitat-lab config key -> value for `bench` on `split` with the paper's setup.

    Paths are absolute (`data_root` resolved against the working directory) with
    `{split}` filled in. `gpu_device_id` -1 renders on the CPU (Mesa's EGL). `semantic`
    configures a semantic camera like the RGB one (`sensor_overrides` adds it first).
    """
    cam = camera or Camera()
    root = os.path.abspath(data_root)
    agent_key = MAIN_AGENT
    settings: dict[str, Any] = {
        "habitat.environment.max_episode_steps": MAX_EPISODE_STEPS,
        "habitat.simulator.forward_step_size": FORWARD_STEP,
        "habitat.simulator.turn_angle": TURN_ANGLE,
        "habitat.simulator.habitat_sim_v0.allow_sliding": False,
        "habitat.simulator.habitat_sim_v0.gpu_device_id": gpu_device_id,
        f"{agent_key}.radius": bench.agent_radius,
        f"{agent_key}.height": bench.agent_height,
        "habitat.task.type": bench.task_type,
        "habitat.task.measurements.success.success_distance": bench.success_distance,
        "habitat.dataset.type": bench.dataset_type,
        "habitat.dataset.split": split,
        "habitat.dataset.data_path": os.path.join(root, bench.data_path.format(split=split)),
        "habitat.dataset.scenes_dir": os.path.join(root, bench.scenes_dir),
    }
    if bench.scene_dataset != "default":
        settings["habitat.simulator.scene_dataset"] = os.path.join(root, bench.scene_dataset)
    settings.update(_sensor_settings(f"{agent_key}.sim_sensors", cam, semantic))
    return settings


def sensor_overrides(semantic: bool) -> list[str]:
    """Hydra overrides adding the sensors habitat-lab's benchmark configs lack: a semantic
    camera (instance ids per pixel) when `semantic`; they go before `habitat_overrides`."""
    if not semantic:
        return []
    return [f"+habitat/simulator/sim_sensors@{MAIN_AGENT}.sim_sensors.{SEMANTIC_SENSOR}="
            f"{SEMANTIC_SENSOR}"]  # fmt: skip


def _sensor_settings(prefix: str, cam: Camera, semantic: bool = False) -> dict[str, Any]:
    """Identical RGB, depth (and semantic) sensors, plus the depth range in metres (not
    normalised)."""
    orientation = [math.radians(cam.pitch_deg), 0.0, 0.0]
    settings: dict[str, Any] = {}
    for sensor in ("rgb_sensor", "depth_sensor", *([SEMANTIC_SENSOR] if semantic else [])):
        key = f"{prefix}.{sensor}"
        settings[f"{key}.width"] = cam.width
        settings[f"{key}.height"] = cam.height
        settings[f"{key}.hfov"] = cam.hfov_deg
        settings[f"{key}.position"] = [0.0, cam.sensor_height, 0.0]
        settings[f"{key}.orientation"] = orientation
    settings[f"{prefix}.depth_sensor.min_depth"] = cam.min_depth
    settings[f"{prefix}.depth_sensor.max_depth"] = cam.max_depth
    settings[f"{prefix}.depth_sensor.normalize_depth"] = False
    return settings


def check_habitat_lab(habitat_lab_version: str) -> None:
    """ValueError for habitat-lab before 0.2.5: before 0.2.3 its yacs configs (upper-case
    keys) are not these settings', and 0.2.3-0.2.4 never rebuild the navmesh for the
    configured agent (`default_agent_navmesh` came with 0.2.5), so navigable area and
    geodesics would be the scene file's, not the paper's."""
    parts = tuple(int(p) for p in re.findall(r"\d+", habitat_lab_version)[:3])
    if parts < (0, 2, 3):
        raise ValueError(f"habitat-lab {habitat_lab_version} predates hydra configs "
                         f"(0.2.3); install habitat-lab 0.3.x")  # fmt: skip
    if parts < (0, 2, 5):
        raise ValueError(
            f"habitat-lab {habitat_lab_version} does not rebuild the navmesh "
            "for the configured agent (default_agent_navmesh came with 0.2.5): "
            "its geodesics are not the paper's; install habitat-lab 0.3.x"
        )


def check_agent_names(agent_names: Any, habitat_lab_version: str, base_config: str) -> None:
    """ValueError unless the composed base config names its agent `main_agent` (the key
    every setting here is under), naming the version and the agents found."""
    names = sorted(str(n) for n in agent_names)
    if AGENT_NAME not in names:
        raise ValueError(f"habitat-lab {habitat_lab_version}: {base_config} has agents "
                         f"{names or 'none'}, not {AGENT_NAME!r}; install habitat-lab "
                         "0.3.x")  # fmt: skip


def habitat_overrides(settings: dict[str, Any]) -> list[str]:
    """Hydra override strings `key=value` for `settings` (strings quoted, lists bracketed)."""
    return [f"{key}={_hydra_value(value)}" for key, value in settings.items()]


def _hydra_value(value: Any) -> str:
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_hydra_value(v) for v in value) + "]"
    if isinstance(value, str):
        return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"
    return repr(value)
