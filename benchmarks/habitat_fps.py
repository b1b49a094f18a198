"""habitat-sim's RGB-D frame time on an exported house, run by the Habitat venv's Python.

`python benchmarks/habitat_fps.py SCENE.glb POSES.json FRAMES` renders an RGB and a depth
camera (960x540, HFOV 135 deg, 1.2 m up, pitched -30 deg: the paper's) at each pose
(JSON list of [x, y, z, yaw] in the Habitat frame, metres and radians) on the CPU
(`gpu_device_id = -1`) and prints a JSON object: median milliseconds per RGB-D frame,
with and without the semantic camera, and the GL renderer's name. Needs only habitat_sim
and numpy (see bench_habitat.py, which runs it).
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time

import habitat_sim
import numpy as np

WIDTH, HEIGHT, HFOV, SENSOR_HEIGHT, PITCH_DEG = 960, 540, 135.0, 1.2, -30.0
WARMUP = 3


def simulator(scene: str, semantic: bool) -> habitat_sim.Simulator:
    """habitat-sim on the CPU with the paper's RGB-D (and semantic) cameras."""
    sim_cfg = habitat_sim.SimulatorConfiguration()
    sim_cfg.scene_id, sim_cfg.gpu_device_id = scene, -1
    kinds = [("rgb", habitat_sim.SensorType.COLOR), ("depth", habitat_sim.SensorType.DEPTH)]
    if semantic:
        kinds.append(("semantic", habitat_sim.SensorType.SEMANTIC))
    specs = []
    for uuid, kind in kinds:
        spec = habitat_sim.CameraSensorSpec()
        spec.uuid, spec.sensor_type, spec.resolution = uuid, kind, [HEIGHT, WIDTH]
        spec.position = np.array([0.0, SENSOR_HEIGHT, 0.0], dtype=np.float32)
        spec.orientation = np.array([math.radians(PITCH_DEG), 0.0, 0.0], dtype=np.float32)
        spec.hfov = HFOV
        specs.append(spec)
    agent = habitat_sim.agent.AgentConfiguration()
    agent.sensor_specifications = specs
    return habitat_sim.Simulator(habitat_sim.Configuration(sim_cfg, [agent]))


def frame_ms(sim: habitat_sim.Simulator, poses: list[list[float]], frames: int) -> float:
    """Median milliseconds of one observation (every camera rendered and read back)."""
    agent = sim.get_agent(0)
    times = []
    for i in range(WARMUP + frames):
        x, y, z, yaw = poses[i % len(poses)]
        state = habitat_sim.AgentState()
        state.position = np.array([x, y, z], dtype=np.float32)
        state.rotation = np.quaternion(math.cos(yaw / 2), 0.0, math.sin(yaw / 2), 0.0)
        agent.set_state(state)
        start = time.perf_counter()
        sim.get_sensor_observations()
        if i >= WARMUP:
            times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def main() -> None:
    scene, poses_file, frames = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with open(poses_file) as f:
        poses = json.load(f)
    out = {}
    for semantic in (False, True):
        sim = simulator(scene, semantic)
        out["rgbd_semantic_ms" if semantic else "rgbd_ms"] = frame_ms(sim, poses, frames)
        sim.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
