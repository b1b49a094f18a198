"""Panoramas along the first moves of built-in episodes, for the tests that check the
agent's cheaper computations against the plain ones on real views."""

from __future__ import annotations

from navprobe.core.camera import CameraConfig
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.panorama import Panorama, capture_panorama
from navprobe.sim.episodes import iter_episodes


def route_panoramas(seed: int, turn: bool = True) -> list[list[Panorama]]:
    """Per kind (VLN, then ObjectNav), panoramas (320x180) of the first episode of `seed`:
    at its start and after each of its first two reference-path moves; the ObjectNav
    one also after a 45-degree turn, with `turn`."""
    env = BuiltinEnv(camera=CameraConfig(width=320, height=180))
    out = []
    try:
        for kind in ("vln", "objectnav"):
            episode = next(iter_episodes(kind, 1, seed))
            env.reset(episode)
            panoramas = [capture_panorama(env)]
            for goal in episode.reference_path[1:3] if episode.reference_path else []:
                env.move_to(tuple(goal), 40)
                panoramas.append(capture_panorama(env))
            if turn and kind == "objectnav":
                env.turn(45)
                panoramas.append(capture_panorama(env))
            out.append(panoramas)
    finally:
        env.close()
    return out
