"""Capturing a 4-view panorama by turning in place.

Views are taken at relative headings 0, 90, 180 and 270 deg (front, left, back,
right) by three 90-degree turns, then a fourth turn restores the start heading:
12 simulator actions with 30-degree turns. The fourth turn observes nothing (no view
is rendered or sent for it).
"""

from __future__ import annotations

import dataclasses
import math

from navprobe.core.geometry import Pose
from navprobe.core.observation import View
from navprobe.envs.base import Environment


@dataclasses.dataclass(frozen=True, eq=False)
class Panorama:
    """Four views around one pose; `views[k].heading` is k * 90 deg (radians)."""

    pose: Pose
    views: tuple[View, ...]


def capture_panorama(env: Environment) -> Panorama:
    """Turn in place through the four headings and back; the episode budget applies."""
    first = env.observe()
    views = [dataclasses.replace(first.view, heading=0.0)]
    for k in range(1, 4):
        obs = env.turn(90.0)
        views.append(dataclasses.replace(obs.view, heading=k * math.pi / 2))
    env.turn(90.0, observe=False)
    return Panorama(first.pose, tuple(views))
