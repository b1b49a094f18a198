"""The BEV overview: the map's bird's-eye view with memory entities drawn on it (edges
as highlighted paths with their end nodes, landmarks as squares `L<i>`, nodes as
numbered circles), its structured twin, and the BEV evidence images of retrieval.

World frame: Habitat (y up, metres). The BEV comes from the occupancy map through the
small `BevCanvas` contract: an image and a mapping of world points to its pixels (u
right, v down, origin top-left).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.drawing.marks import SquareMark, circle_rect, labelled_squares, numbered_circle
from navprobe.mapping.overlays import (
    BEV_CIRCLE_PX,
    BEV_LABEL_SCALE,
    BevEdge,
    BevTwin,
    legible_crop,
)
from navprobe.memory.evidence_images import (
    EvidenceImage,
    Shown,
    captioned,
    draw_path,
    landmark_color,
    ref_number,
)
from navprobe.memory.evidence_records import as_xyz, as_xyz_points, path_points
from navprobe.memory.graph import EpisodicGraph, TransitionEdge

MIN_SIDE_M = 8.0  # the cropped map spans at least this much, so that it keeps its context


class BevCanvas(Protocol):
    """A bird's-eye view of the map: an image and the world-to-pixel mapping."""

    def bev_image(self) -> np.ndarray:
        """The current BEV, (H, W, 3) uint8."""
        ...

    def to_px(self, points_xyz: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) (u, v) of world points (N, 3), metres."""
        ...


def bev_overview(graph: EpisodicGraph, bev: BevCanvas, refs: Iterable[str]) -> np.ndarray:
    """The BEV with the given entities: edges as highlighted paths (with their end nodes),
    landmarks as squares `L<i>`, nodes as numbered circles."""
    return bev_overview_twin(graph, bev, refs)[0]


def bev_overview_twin(
    graph: EpisodicGraph, bev: BevCanvas, refs: Iterable[str]
) -> tuple[np.ndarray, BevTwin]:
    """`bev_overview` and the twin of what it draws (the agent's pose: the latest pose
    of the map, drawn as its arrow). The map is cropped around the drawn entities and the
    agent, at least `MIN_SIDE_M` on a side, and scaled before anything is drawn on it
    (`mapping.overlays.legible_crop`), so that it is meant to be sent at its own size."""
    refs = list(refs)
    edges = [graph.edges[r] for r in refs if r in graph.edges]
    lms = [graph.landmarks[r] for r in refs if r in graph.landmarks]
    nodes = [r for r in refs if r in graph.nodes] + [n for e in edges for n in (e.source, e.target)]
    nodes = list(dict.fromkeys(nodes))
    agent = _agent_pose(bev)
    keep = [graph.nodes[n].pose.position for n in nodes] + [lm.position for lm in lms]
    keep += [p for e in edges for p in path_points(e)] + ([agent.xyz] if agent else [])
    img, to_px = legible_crop(bev.bev_image(), bev.to_px, keep, MIN_SIDE_M)
    for edge in edges:
        draw_path(img, to_px(path_points(edge)))
    marks = [SquareMark(to_px(np.array([lm.position]))[0], f"L{ref_number(lm.landmark_id)}",
                        landmark_color(lm.landmark_id)) for lm in lms]  # fmt: skip
    places = [(ref, to_px(np.array([graph.nodes[ref].pose.position]))[0]) for ref in nodes]
    circles = [circle_rect(uv, BEV_CIRCLE_PX) for _, uv in places]
    labelled_squares(img, marks, half=9, scale=BEV_LABEL_SCALE, avoid=circles)
    for ref, uv in places:
        numbered_circle(img, uv, ref_number(ref), radius=BEV_CIRCLE_PX)
    twin = BevTwin(
        nodes=tuple((r, as_xyz(graph.nodes[r].pose.position)) for r in nodes),
        edges=tuple(BevEdge(e.edge_id, e.source, e.target, as_xyz_points(path_points(e)))
                    for e in edges),
        landmarks=tuple((lm.landmark_id, lm.category, as_xyz(lm.position)) for lm in lms),
        agent=agent,
    )  # fmt: skip
    return img, twin


def edge_trajectory(graph: EpisodicGraph, edge: TransitionEdge, bev: BevCanvas) -> EvidenceImage:
    """The BEV with the edge's path highlighted between its two nodes."""
    label = f"{edge.edge_id} {edge.source}->{edge.target} trajectory"
    img, twin = bev_overview_twin(graph, bev, [edge.edge_id])
    shows = Shown(path=as_xyz_points(path_points(edge)), bev=twin)
    return captioned(edge.edge_id, "trajectory", label, img, (), shows)


def graph_bev(graph: EpisodicGraph, bev: BevCanvas) -> EvidenceImage:
    """The BEV of every entity in memory (the `full_graph` ablation's map)."""
    img, twin = bev_overview_twin(graph, bev, graph.refs())
    return captioned("graph", "bev", "BEV of every entity", img, (), Shown(bev=twin))


def _agent_pose(bev: BevCanvas) -> Pose | None:
    """The agent pose a BEV draws (its arrow), when the canvas has one."""
    poses = getattr(bev, "poses", None)
    return poses[-1] if poses else None
