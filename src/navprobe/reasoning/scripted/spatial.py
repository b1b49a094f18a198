"""Ground-plane geometry of the agent's own poses: bearings, turns and walked trails.

World frame: Habitat's (y up, metres); yaw 0 faces -z and positive yaw turns left, so
a positive bearing is to the agent's left.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

from navprobe.core.geometry import Pose, heading_to, wrap_angle
from navprobe.memory.evidence_records import ground_distance
from navprobe.reasoning.scripted.known import Known, KnownEdge, KnownNode

Point = Sequence[float]


def bearing_deg(pose: Pose, point: Point) -> float:
    """Bearing of a world point from the agent's heading, degrees in [-180, 180), + left."""
    return math.degrees(wrap_angle(heading_to(pose.xyz, point) - pose.yaw))


def turn_deg(from_yaw: float, to_yaw: float) -> float:
    """Signed heading change, degrees in [-180, 180), + left."""
    return math.degrees(wrap_angle(to_yaw - from_yaw))


def travel_yaw(path: Sequence[Pose]) -> float:
    """The direction a move's path took the agent: start to end, or its final heading
    when it barely changed position."""
    a, b = path[0], path[-1]
    if ground_distance(a.position, b.position) < 0.3:
        return b.yaw
    return heading_to(a.xyz, b.xyz)


def side(bearing: float) -> str:
    return "left" if bearing > 0 else "right"


def node_index(known: Known, node_id: str) -> int:
    """Creation order of a place."""
    return known.order(node_id)


def edge_length(known: Known, edge: KnownEdge) -> float | None:
    """Walked length of a move as shown: its path, a stated length, or the distance
    between its ends; None when none is shown."""
    if edge.path is not None and len(edge.path) >= 2:
        return _walked(edge.path)
    if edge.length is not None:
        return edge.length
    a, b = (known.nodes[n].position for n in (edge.source, edge.target))
    return ground_distance(a, b) if a is not None and b is not None else None


def _walked(path: Sequence[Pose]) -> float:
    return sum(ground_distance(a.position, b.position) for a, b in pairwise(path))


@dataclass(frozen=True)
class Trail:
    """The places from a start place on, the moves between them and every pose the
    agent occupied on the way as far as shown (move paths included); `lengths` per
    move (None: not shown)."""

    nodes: tuple[KnownNode, ...]
    edges: tuple[KnownEdge, ...]
    poses: tuple[Pose, ...]
    lengths: tuple[float | None, ...] = ()

    @property
    def start(self) -> KnownNode:
        return self.nodes[0]

    @property
    def places(self) -> int:
        """Places visited after the start place."""
        return len(self.nodes) - 1

    @property
    def complete(self) -> bool:
        """Whether every move's path is shown."""
        return all(e.path is not None for e in self.edges)

    def moves(self, min_m: float) -> list[KnownEdge]:
        """The moves that walked at least `min_m` metres (a move whose length is not
        shown counts: a place is only added after a move)."""
        return [e for e, n in zip(self.edges, self.lengths, strict=True) if n is None or n >= min_m]

    def nearest(self, point: Point) -> tuple[float, Pose]:
        """Ground distance from `point` to the closest occupied pose, and that pose (inf
        and the point itself when no pose is shown)."""
        if not self.poses:
            return math.inf, Pose(tuple(point), 0.0)
        return min(
            ((ground_distance(p.position, point), p) for p in self.poses), key=lambda dp: dp[0]
        )

    def place_near(self, pose: Pose) -> str:
        """The trail's place nearest a pose (of those whose position is shown)."""
        placed = [n for n in self.nodes if n.position is not None] or list(self.nodes)
        return min(
            placed,
            key=lambda n: ground_distance(n.position, pose.position) if n.position else 0.0,
        ).node_id


def trail(
    known: Known, start: str, end: str | None = None, extra: Sequence[Pose] = (),
    ask: bool = True,
) -> Trail:  # fmt: skip
    """The trail from place `start` to place `end` (default: the latest), plus `extra`
    poses (e.g. where the agent stands now); with `ask`, each move whose path is not
    shown becomes a need."""
    order = list(known.nodes)
    last = order.index(end) if end is not None else len(order) - 1
    ids = order[order.index(start) : last + 1]
    nodes = tuple(known.nodes[n] for n in ids)
    edges = tuple(e for e in known.edges.values() if e.source in ids and e.target in ids)
    paths = [known.path(e.edge_id, ask) for e in edges]
    poses = [n.pose for n in nodes if n.pose is not None]
    poses += [p for path in paths if path for p in path] + list(extra)
    lengths = tuple(edge_length(known, e) for e in edges)
    return Trail(nodes, edges, tuple(poses), lengths)
