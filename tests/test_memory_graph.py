"""Record store, episodic graph, entity knowledge and the compact index.

Graphs are built from real panoramas of a built-in episode (the simulator only makes
the frames; the memory code sees views, poses and detections, like the agent).
"""

from __future__ import annotations

import dataclasses
import math
import pkgutil
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import navprobe.memory
from navprobe.core.camera import CameraConfig
from navprobe.core.geometry import Pose
from navprobe.core.observation import DIRECTIONS, Detection, MoveFrame, MoveOutcome, View
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory.evidence_records import key_frames
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import build_index
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.sim.episodes import iter_episodes

CAMERA = CameraConfig(width=320, height=180)
CATEGORIES = (
    "bed",
    "wardrobe",
    "dresser",
    "plant",
    "lamp",
    "bookshelf",
    "desk",
    "sofa",
    "chair",
    "table",
    "tv_monitor",
    "toilet",
    "sink",
)
STEP = (2.0, 4.0)  # straight-line distance range of the next move target, metres


@dataclasses.dataclass
class Walk:
    graph: EpisodicGraph
    knowledge: EntityKnowledge
    current: str


def explore(store: RecordStore, places: int, seed: int = 3) -> Iterator[Walk]:
    """Walk a built-in episode, adding one place per decision like the agent does
    (panorama, detections, move edge, place and transition knowledge); yields after each."""
    env = BuiltinEnv(CAMERA, max_actions=100_000)
    env.reset(next(iter_episodes("vln", 1, seed=seed)))
    detector, rng = SensorDetector(CATEGORIES), np.random.default_rng(seed)
    walk = Walk(EpisodicGraph(store), EntityKnowledge(), "")
    outcome = None
    for _ in range(places):
        pano = capture_panorama(env)
        dets = [d for k, v in enumerate(pano.views) for d in detector.detect(v, k)]
        node = walk.graph.add_place(pano.views, pano.pose, dets)
        sentences = [f"{d} view of {node}" for d in DIRECTIONS]
        walk.knowledge.seed_place(node, f"place {node}", sentences)
        walk.knowledge.seed_landmarks(walk.graph, node)
        if outcome is not None:
            edge = walk.graph.add_transition(walk.current, node, outcome)
            walk.knowledge.add(edge, f"walked from {walk.current} to {node}", node)
        walk.current = node
        yield walk
        outcome = env.move_to(_next_target(env, rng), 100)
    env.close()


def _next_target(env: BuiltinEnv, rng: np.random.Generator) -> tuple[float, float, float]:
    """A navigable point `STEP` metres away, drawn from the simulator's grid (test only)."""
    grid, here = env.sim.grid, env.sim.pose.xyz
    cells = np.argwhere(grid.layers[0].navigable)
    while True:
        x, z = grid.cell_center(*(int(c) for c in cells[rng.integers(len(cells))]))
        if STEP[0] <= math.hypot(x - here[0], z - here[2]) <= STEP[1]:
            return (x, float(here[1]), z)


def walk_episode(store: RecordStore, places: int = 4) -> Walk:
    *_, walk = explore(store, places)
    return walk


@pytest.fixture(scope="module")
def walked(tmp_path_factory) -> tuple[Walk, Path]:
    folder = tmp_path_factory.mktemp("episode") / "records"
    return walk_episode(RecordStore(folder)), folder


def start_views(seed: int = 3) -> tuple[View, ...]:
    """The 4 real views of an episode's start panorama (reused for synthetic places)."""
    env = BuiltinEnv(CAMERA)
    env.reset(next(iter_episodes("vln", 1, seed=seed)))
    views = capture_panorama(env).views
    env.close()
    return views


@pytest.fixture(scope="module")
def views() -> tuple[View, ...]:
    return start_views()


def _det(category: str, x: float, score: float = 0.8, view: int = 0) -> Detection:
    return Detection(category, score, (10, 20, 60, 80), (x, 0.5, 1.0), view)


# -- record store --------------------------------------------------------------------------
def test_images_are_written_once_and_referenced_by_id(walked):
    walk, folder = walked
    store, graph = walk.graph.store, walk.graph
    frames = sum(len(e.frame_ids) for e in graph.edges.values())
    assert len(list(folder.glob("o*.jpg"))) == 4 * len(graph.nodes)
    assert len(list(folder.glob("o*.depth.png"))) == 4 * len(graph.nodes)
    assert len(list(folder.glob("f*.jpg"))) == frames > 0
    assert len((folder / "records.jsonl").read_text().splitlines()) == len(store)
    ids = [o for n in graph.nodes.values() for o in n.obs_ids]
    assert ids == [f"o{k}" for k in range(len(ids))]
    assert store.rgb("o0").shape == (CAMERA.height, CAMERA.width, 3)
    reopened = RecordStore.open(folder)
    assert len(reopened) == len(store)
    assert np.array_equal(reopened.rgb("o5"), store.rgb("o5"))
    assert np.allclose(reopened.view_meta("o5").cam_to_world, store.view_meta("o5").cam_to_world)
    assert reopened.frame_pose("f3") == store.frame_pose("f3")


def test_in_memory_store_keeps_one_encoded_copy_and_a_bounded_cache(views):
    store = RecordStore(None, cache_size=2)
    view = dataclasses.replace(views[0], rgb=np.array(views[0].rgb, copy=True))
    ids = [store.add_view(view) for _ in range(4)]
    view.rgb[:] = 0  # the store kept no reference to the caller's array
    first = store.rgb(ids[0])
    assert first.mean() > 20 and not first.flags.writeable
    assert np.abs(first.astype(int) - views[0].rgb).mean() < 4  # JPEG round trip
    assert store.rgb(ids[0]) is first  # cached
    store.rgb(ids[1]), store.rgb(ids[2])
    assert store.rgb(ids[0]) is not first  # evicted by the bounded LRU cache, decoded again
    assert np.array_equal(store.rgb(ids[0]), first)
    depth = store.depth(ids[0])
    assert depth.shape == (CAMERA.height // 4, CAMERA.width // 4)
    assert np.allclose(depth, views[0].depth[2::4, 2::4], atol=1e-3)
    with pytest.raises(KeyError, match="o9"):
        store.rgb("o9")


# -- graph ---------------------------------------------------------------------------------
def test_place_nodes_hold_pose_views_floor_and_detections(walked):
    graph = walked[0].graph
    assert list(graph.nodes) == ["n0", "n1", "n2", "n3"]
    for node in graph.nodes.values():
        assert len(node.obs_ids) == 4 and node.floor == 0
        assert [graph.store.view_meta(o).heading for o in node.obs_ids] == pytest.approx(
            [k * math.pi / 2 for k in range(4)]
        )
        for det in node.detections:
            assert det.landmark_id in graph.landmarks and 0 <= det.view < 4
    assert graph.landmarks and all(len(lm.sightings) <= 4 for lm in graph.landmarks.values())
    edges = list(graph.edges.values())
    assert [(e.source, e.target, e.relation) for e in edges] == [
        ("n0", "n1", "move"),
        ("n1", "n2", "move"),
        ("n2", "n3", "move"),
    ]
    assert all(e.path[0] == graph.nodes[e.source].pose for e in edges)


def test_landmark_merges_same_class_within_one_metre(views):
    graph = EpisodicGraph(RecordStore())
    graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [_det("chair", 0.0)])
    graph.add_place(views, Pose((1.0, 0.0, 0.0), 0.0), [_det("chair", 0.9), _det("sofa", 0.0)])
    assert list(graph.landmarks) == ["landmark_0", "landmark_1"]
    chair = graph.landmarks["landmark_0"]
    assert chair.count == 2 and chair.position == pytest.approx((0.45, 0.5, 1.0))
    assert chair.nodes == ("n0", "n1")
    # 1.2 m from the chair's mean position: a second chair
    graph.add_place(views, Pose((2.0, 0.0, 0.0), 0.0), [_det("chair", 1.65)])
    assert graph.landmarks["landmark_2"].category == "chair"
    assert graph.landmarks["landmark_0"].count == 2
    # the nearest of two candidates within range wins
    graph.add_place(views, Pose((2.0, 0.0, 0.0), 0.0), [_det("chair", 1.4)])
    assert graph.landmarks["landmark_2"].count == 2 and len(graph.landmarks) == 3
    assert [d.landmark_id for d in graph.nodes["n3"].detections] == ["landmark_2"]


def test_landmark_keeps_four_detections_by_score_then_recency(views):
    graph = EpisodicGraph(RecordStore())
    scores = [0.7, 0.9, 0.7, 0.8, 0.9, 0.6]
    for k, s in enumerate(scores):
        graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [_det("lamp", 0.01 * k, s, k % 4)])
    lamp = graph.landmarks["landmark_0"]
    assert lamp.count == 6 and len(lamp.sightings) == 4
    assert [(s.node_id, s.score) for s in lamp.sightings] == [
        ("n4", 0.9),
        ("n1", 0.9),
        ("n3", 0.8),
        ("n2", 0.7),
    ]
    assert lamp.sightings[0].obs_id == graph.nodes["n4"].obs_ids[0]
    assert lamp.position[0] == pytest.approx(np.mean([0.01 * k for k in range(6)]))


def test_repeated_traversal_increments_the_count_and_stores_nothing_new(views):
    graph = EpisodicGraph(RecordStore())
    a = graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [])
    b = graph.add_place(views, Pose((2.0, 0.0, 0.0), 0.0), [])
    poses = [Pose((0.5 * k, 0.0, 0.0), 0.0) for k in range(1, 5)]
    move = MoveOutcome(poses, [MoveFrame(views[0].rgb, p) for p in poses[1::2]], 4, True)
    e = graph.add_transition(a, b, move)
    stored = len(graph.store)
    assert graph.add_transition(a, b, move) == e
    assert graph.edges[e].traversals == 2 and len(graph.store) == stored
    assert graph.add_transition(a, b, move, "stairs_up") == "e1"
    assert graph.add_transition(b, a, move) == "e2"
    with pytest.raises(ValueError, match="relation"):
        graph.add_transition(a, b, move, "jump")
    with pytest.raises(KeyError, match="n7"):
        graph.add_transition(a, "n7", move)


def test_add_place_rejects_bad_input(views):
    graph = EpisodicGraph(RecordStore())
    with pytest.raises(ValueError, match="4 views"):
        graph.add_place(views[:3], Pose((0.0, 0.0, 0.0), 0.0), [])
    with pytest.raises(ValueError, match="view 5"):
        graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [_det("lamp", 0.0, view=5)])
    assert len(graph.store) == 0 and not graph.nodes  # nothing was stored
    with pytest.raises(KeyError, match="x1"):
        graph.kind("x1")


# -- knowledge -----------------------------------------------------------------------------
def test_entity_knowledge_ids_updates_and_copies():
    know = EntityKnowledge()
    know.seed_place("n0", "A bedroom.", ["a bed", "", "a door", "a lamp"])
    assert [k.content for k in know.items("n0")] == [
        "A bedroom.",
        "front: a bed",
        "back: a door",
        "right: a lamp",
    ]
    assert [k.knowledge_id for k in know.items("n0")] == ["k1", "k2", "k3", "k4"]
    assert know.add("n0", "A bedroom.", "n1") is None  # exact duplicate
    copy = know.copy()
    know.update("n0", "k2", "front: a double bed", "n2")
    know.remove("n0", "k3")
    assert [k.knowledge_id for k in know.items("n0")] == ["k1", "k2", "k4"]
    assert know.items("n0")[1].update_node_id == "n2"
    assert len(copy.items("n0")) == 4 and copy.items("n0")[1].content == "front: a bed"
    assert know.add("e0", "turned left at the sofa", "n1").knowledge_id == "k5"
    with pytest.raises(KeyError, match="k3"):
        know.remove("n0", "k3")


def test_landmark_knowledge_is_seeded_once_per_new_landmark(walked):
    walk = walked[0]
    for lm in walk.graph.landmarks.values():
        (item,) = walk.knowledge.items(lm.landmark_id)
        assert item.update_node_id == lm.nodes[0]
        assert item.content.startswith(f"{lm.category} detected from {lm.nodes[0]} (")


# -- index ---------------------------------------------------------------------------------
def test_index_lists_refs_knowledge_fields_and_marks_current_views(walked):
    walk = walked[0]
    index = build_index(walk.graph, walk.knowledge, "n3")
    text = index.text()
    assert text == build_index(walk.graph, walk.knowledge, "n3").text()  # deterministic
    for ref in walk.graph.refs():
        assert f"\n{ref}" in text
        for item in walk.knowledge.items(ref):
            assert f"[{item.knowledge_id}] {item.content}" in text
    assert "n3 (current)" in text and "rgb (4 views, already provided)" in text
    assert text.count("already provided") == 1 and text.count("rgb (4 views)") == 3
    for ref, edge in walk.graph.edges.items():
        keys = index.entries[ref].fields["movement_rgb"]
        assert f"movement_rgb ({keys.count} key frames)" in text
        assert keys.records[0] == edge.frame_ids[0] and keys.records[-1] == edge.frame_ids[-1]
    for ref, lm in walk.graph.landmarks.items():
        n = len(lm.sightings)
        assert f"{ref}: {lm.category}" in text and index.entries[ref].fields["rgb"].count == n
    assert index.size().images == 0 and index.size().chars == len(text)


def test_index_names_why_a_field_is_missing(walked, views):
    graph = EpisodicGraph(RecordStore())
    a = graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [])
    b = graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [])
    graph.add_transition(a, b, MoveOutcome([], [], 0, True))
    index = build_index(graph, EntityKnowledge(), b)
    assert index.entries["n0"].missing == {"landmarks": "no landmark was detected at n0"}
    assert set(index.entries["e0"].missing) == {"rgb", "trajectory", "movement_rgb"}
    assert "e0: n0->n1 move, floor 0\n" in index.text() and "fields: none" in index.text()
    assert "e0: n0->n1 move, floor 0, 0.0 m" in build_index(graph, EntityKnowledge(), b,
                                                           geometry=True).text()  # fmt: skip
    assert index.retrievable()  # n0.rgb


METRIC = re.compile(r"\d+\.\d+ m\b|\(-?\d+\.\d+, -?\d+\.\d+\)|heading|deg\b")


def test_the_index_holds_no_geometry_unless_asked_and_ties_entities_by_ref(walked):
    walk = walked[0]
    compact = build_index(walk.graph, walk.knowledge, "n3")
    assert not METRIC.search(compact.text()), METRIC.search(compact.text())
    for ref, edge in walk.graph.edges.items():
        assert f"{ref}: {edge.source}->{edge.target} {edge.relation}, floor 0" in compact.text()
    for ref, lm in walk.graph.landmarks.items():
        assert f"{ref}: {lm.category}, floor 0, detected {lm.count}x from {lm.nodes[0]}" in (
            compact.text()
        )
    metric = build_index(walk.graph, walk.knowledge, "n3", geometry=True).text()
    assert METRIC.search(metric) and len(metric) > len(compact.text())


def test_key_frames_first_distance_or_turn_then_last():
    line = [Pose((0.25 * k, 0.0, 0.0), 0.0) for k in range(10)]
    assert key_frames(line, 0.8, math.radians(45)) == [0, 4, 8, 9]
    turn = [Pose((0.0, 0.0, 0.0), math.radians(30 * k)) for k in range(5)]
    assert key_frames(turn, 0.8, math.radians(45)) == [0, 2, 4]
    assert key_frames(line[:1], 0.8, 1.0) == [0] and key_frames([], 0.8, 1.0) == []


def test_memory_never_imports_the_simulator_or_environments():
    names = [f"navprobe.memory.{m.name}" for m in pkgutil.iter_modules(navprobe.memory.__path__)]
    assert "navprobe.memory.retrieval" in names
    code = (
        f"import importlib, sys\nfor n in {names!r}: importlib.import_module(n)\n"
        "bad = [m for m in sys.modules if m.startswith(('navprobe.sim', 'navprobe.envs'))]\n"
        "assert not bad, bad"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
