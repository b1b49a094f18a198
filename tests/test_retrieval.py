"""Retrieval tool, per-decision workspace, EKM consolidation and the full-graph context.

The BEV comes from a tiny test double of the occupancy map (`GridBev`); the graph
from real panoramas of a built-in episode (`test_memory_graph.explore`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from navprobe.core.geometry import Pose
from navprobe.core.observation import MoveOutcome
from navprobe.mapping.overlays import BEV_SHORT_SIDE_PX, legible_crop
from navprobe.memory.bev_overview import MIN_SIDE_M
from navprobe.memory.ekm import apply_operations, ekm_context
from navprobe.memory.errors import RequestError
from navprobe.memory.evidence_images import CAPTION_BAND, MOVEMENT_TILE, SHEET_COLUMNS
from navprobe.memory.evidence_records import path_points
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import FIELDS, MemoryIndex, build_index
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.memory.retrieval import Retriever, Workspace, ref_ranges
from navprobe.memory.view_projection import project_to_view
from test_memory_graph import explore, start_views, walk_episode

ALL_FIELDS = sorted({f for fields in FIELDS.values() for f in fields} | {"depth"})
BACKGROUND = 235


class GridBev:
    """Test double of the map's BEV: a light canvas with a 1 m grid covering `graph`."""

    def __init__(self, graph: EpisodicGraph, ppm: float = 30.0, margin: float = 1.5):
        pts = np.array(
            [n.pose.position for n in graph.nodes.values()]
            + [lm.position for lm in graph.landmarks.values()]
        )
        self.ppm, self.lo = ppm, pts[:, [0, 2]].min(0) - margin
        w, h = ((pts[:, [0, 2]].max(0) + margin - self.lo) * ppm).astype(int) + 1
        self.image = np.full((h, w, 3), BACKGROUND, np.uint8)
        step = round(ppm)
        self.image[::step], self.image[:, ::step] = 210, 210

    def bev_image(self) -> np.ndarray:
        return self.image

    def to_px(self, points_xyz: np.ndarray) -> np.ndarray:
        p = np.asarray(points_xyz, float).reshape(-1, 3)
        return (p[:, [0, 2]] - self.lo) * self.ppm


@dataclass
class Memory:
    graph: EpisodicGraph
    knowledge: EntityKnowledge
    index: MemoryIndex
    retriever: Retriever
    bev: GridBev


@pytest.fixture(scope="module")
def memory(tmp_path_factory) -> Memory:
    walk = walk_episode(RecordStore(tmp_path_factory.mktemp("episode")))
    bev = GridBev(walk.graph)
    index = build_index(walk.graph, walk.knowledge, walk.current)
    return Memory(walk.graph, walk.knowledge, index, Retriever(walk.graph, index, bev), bev)


def _request(ref: str, *fields: str, query: str = "what is there?") -> dict:
    return {"query": query, "items": [{"ref": ref, "fields": list(fields)}]}


def _content(img: np.ndarray) -> np.ndarray:
    """The picture below the caption band, as int for comparisons."""
    return img[CAPTION_BAND:].astype(int)


def _changed(img: np.ndarray, raw: np.ndarray, uv: np.ndarray) -> float:
    """Share of pixels (u, v) where the evidence image differs from the raw view."""
    u, v = np.clip(uv.astype(int).T, 0, [[raw.shape[1] - 1], [raw.shape[0] - 1]])
    return float((np.abs(_content(img)[v, u] - raw[v, u].astype(int)).sum(axis=1) > 60).mean())


def _cropped(bev, keep):
    """The map as a BEV overview crops and scales it around the points `keep`, before it
    draws anything; and its world -> pixel map."""
    return legible_crop(bev.bev_image(), bev.to_px, keep, MIN_SIDE_M)


def _box_outline(box) -> np.ndarray:
    x0, y0, _, y1 = box
    ys = np.arange(y0 + 5, y1 - 1)
    return np.stack([np.full(len(ys), x0), ys], axis=1)


# -- every advertised field ----------------------------------------------------------------
def test_every_advertised_field_is_retrieved_with_its_drawings(memory):
    seen = set()
    for ref, entry in memory.index.entries.items():
        for name in entry.retrievable():
            info = entry.fields[name]
            batch = memory.retriever.retrieve(_request(ref, name))
            assert [(im.ref, im.field) for im in batch.images] == [(ref, name)] * len(batch.images)
            for im in batch.images:
                assert im.image.dtype == np.uint8 and im.image.std() > 10, im.label
            expected = 1 if name == "movement_rgb" else info.count
            assert len(batch.images) == expected, (ref, name)
            assert batch.records[0].startswith(f"{ref}: ") and ref in batch.text()
            _check_drawing(memory.graph, memory.bev, entry.kind, ref, name, info, batch.images)
            seen.add((entry.kind, name))
    assert seen == {(k, f) for k, fields in FIELDS.items() for f in fields}


def _check_drawing(graph, bev, kind, ref, name, info, images) -> None:
    store = graph.store
    if (kind, name) == ("node", "rgb"):
        for im, obs in zip(images, graph.nodes[ref].obs_ids, strict=True):
            assert np.array_equal(_content(im.image), store.rgb(obs)) and im.records == (obs,)
            assert (im.image[:CAPTION_BAND] > 200).any()  # the caption
    elif (kind, name) == ("node", "landmarks"):
        node = graph.nodes[ref]
        for im, obs in zip(images, info.records, strict=True):
            view = node.obs_ids.index(obs)
            assert im.records == (obs,)
            for det in (d for d in node.detections if d.view == view):
                assert _changed(im.image, store.rgb(obs), _box_outline(det.box)) > 0.8
    elif (kind, name) == ("edge", "rgb"):
        obs = info.records[0]
        proj = project_to_view(store, obs, path_points(graph.edges[ref]))
        assert proj.visible.any() and images[0].records == (obs,)
        assert _changed(images[0].image, store.rgb(obs), proj.uv[proj.visible]) > 0.8
    elif name == "trajectory":
        edge = graph.edges[ref]
        ends = [graph.nodes[n].pose.position for n in (edge.source, edge.target)]
        base, to_px = _cropped(bev, [*ends, *path_points(edge)])
        assert _changed(images[0].image, base, to_px(path_points(edge))) > 0.8
        assert images[0].records == ()  # a map, drawn from no record
    elif name == "movement_rgb":
        sheet, cols = images[0].image, min(info.count, SHEET_COLUMNS)
        assert images[0].records == tuple(info.records)
        rows = math.ceil(info.count / cols)
        tw, th = MOVEMENT_TILE  # the camera's 16:9 frames scaled to cover a tile
        assert sheet.shape[:2] == (rows * th + (rows - 1) * 4, cols * tw + (cols - 1) * 4)
        last = cv2.resize(store.rgb(info.records[-1]), (tw, th), interpolation=cv2.INTER_LINEAR)
        r, c = divmod(info.count - 1, cols)
        tile = sheet[r * (th + 4) :, c * (tw + 4) :][:th, :tw]
        assert np.array_equal(tile[40:], last[40:])  # the last key frame, below its caption
    else:
        lm = graph.landmarks[ref]
        for im, s in zip(images, lm.sightings, strict=True):
            assert _changed(im.image, store.rgb(s.obs_id), _box_outline(s.box)) > 0.8
            assert im.records == (s.obs_id,)


# -- every non-advertised field, bad refs, malformed requests ------------------------------
def test_every_field_that_is_not_advertised_fails_with_a_clear_error(memory):
    reasons = {"unknown field": 0, "not available": 0, "already provided": 0}
    for ref, entry in memory.index.entries.items():
        for name in ALL_FIELDS:
            if name in entry.retrievable():
                continue
            with pytest.raises(RequestError) as err:
                memory.retriever.retrieve(_request(ref, name))
            msg = str(err.value)
            assert "\n" not in msg and msg.startswith("retrieval request rejected: ")
            assert f"{ref}" in msg
            if name not in FIELDS[entry.kind]:
                assert (
                    f"{entry.kind} fields are {', '.join(FIELDS[entry.kind])}, not {name!r}" in msg
                )
                reasons["unknown field"] += 1
            elif entry.fields.get(name) and entry.fields[name].provided:
                assert "already provided" in msg and f"request {ref}.landmarks or" in msg
                reasons["already provided"] += 1
            else:
                assert f"{ref}.{name} is not available ({entry.missing[name]})" in msg
                reasons["not available"] += 1
    assert reasons["unknown field"] and reasons["already provided"] == 1


def test_unavailable_fields_name_the_reason_and_the_valid_options():
    views = start_views()
    graph = EpisodicGraph(RecordStore())
    a = graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [])
    b = graph.add_place(views, Pose((0.0, 0.0, 0.0), 0.0), [])
    graph.add_transition(a, b, MoveOutcome([], [], 0, True))
    index = build_index(graph, EntityKnowledge(), b)
    retriever = Retriever(graph, index, GridBev(graph))
    with pytest.raises(RequestError) as err:
        retriever.retrieve(_request("n0", "landmarks"))
    assert str(err.value) == (
        "retrieval request rejected: items[0]: n0.landmarks is not available (no landmark was "
        "detected at n0); available for n0: rgb"
    )
    with pytest.raises(
        RequestError,
        match=r"e0.movement_rgb is not available \(no frames were "
        r"recorded on e0\); available for e0: nothing",
    ):
        retriever.retrieve(_request("e0", "movement_rgb"))


def test_unknown_refs_and_malformed_requests_are_one_line_errors(memory):
    n_lm = len(memory.graph.landmarks)
    cases = [
        (
            _request("n9", "rgb"),
            f"items[0].ref 'n9' is unknown; valid refs: n0-n3, e0-e2, "
            f"landmark_0-landmark_{n_lm - 1}",
        ),
        (
            {"items": [{"ref": "n0", "fields": ["rgb"]}]},
            "invalid retrieval request: missing field query",
        ),
        (_request("n0"), "items[0].fields: List should have at least 1 item"),
        ({"query": "q", "items": []}, "items: List should have at least 1 item"),
        ({**_request("n0", "rgb"), "why": "x"}, "unknown field why"),
        (
            {"query": "q", "items": [{"ref": "n0", "fields": "rgb"}]},
            "items[0].fields: Input should be a valid list",
        ),
    ]
    for request, expected in cases:
        with pytest.raises(RequestError) as err:
            memory.retriever.retrieve(request)
        assert expected in str(err.value) and "\n" not in str(err.value)


def test_several_problems_are_reported_together_and_provided_fields_are_skipped(memory):
    bad = {
        "query": "q",
        "items": [
            {"ref": "n0", "fields": ["rgb", "trajectory"]},
            {"ref": "landmark_99", "fields": ["rgb"]},
        ],
    }
    with pytest.raises(RequestError) as err:
        memory.retriever.retrieve(bad)
    assert "items[0]: n0 is a node; node fields are rgb, landmarks, not 'trajectory'" in str(
        err.value
    )
    assert "items[1].ref 'landmark_99' is unknown" in str(err.value)
    batch = memory.retriever.retrieve(_request("n3", "rgb", "landmarks", "landmarks"))
    assert batch.skipped == ("n3.rgb",) and batch.items == (("n3", ("landmarks",)),)
    assert "skipped (already provided): n3.rgb" in batch.text()
    assert ref_ranges(["n0", "n1", "n3", "e0", "landmark_2"]) == "n0-n1, n3, e0, landmark_2"


# -- workspace -----------------------------------------------------------------------------
def test_workspace_accumulates_rounds_and_a_cumulative_bev_until_cleared(memory):
    ws = Workspace(max_rounds=2)
    empty = ws.bev_image(memory.graph, memory.bev)
    assert np.array_equal(empty, _cropped(memory.bev, [])[0])  # the whole map, nothing drawn
    assert min(empty.shape[:2]) == BEV_SHORT_SIDE_PX
    ws.probe(memory.retriever, _request("e1", "trajectory", query="did I pass the bed?"))
    with pytest.raises(RequestError, match="conclusion of round 1 first"):
        ws.probe(memory.retriever, _request("n0", "rgb"))
    ws.conclude("yes, e1 runs past the bed")
    _, drawn = ws.bev(memory.graph, memory.bev)
    assert [e.ref for e in drawn.edges] == ["e1"] and drawn.landmarks == ()
    with pytest.raises(RequestError, match="n9"):
        ws.probe(memory.retriever, _request("n9", "rgb"))
    ws.probe(
        memory.retriever,
        {
            "query": "where is the lamp?",
            "items": [{"ref": "landmark_0", "fields": ["rgb"]}, {"ref": "n0", "fields": ["rgb"]}],
        },
    )
    ws.conclude("the lamp is left of n0")
    second, drawn = ws.bev(memory.graph, memory.bev)
    lamp = memory.graph.landmarks["landmark_0"].position
    keep = [p for _, p in drawn.nodes] + [lamp] + [p for e in drawn.edges for p in e.path]
    base, to_px = _cropped(memory.bev, keep)
    u, v = to_px(np.array([lamp]))[0].astype(int)
    assert np.abs(second[v, u].astype(int) - base[v, u]).sum() > 60  # its square is drawn
    assert ws.inspected == ["e1", "landmark_0", "n0"]
    with pytest.raises(RequestError, match="budget of 2 rounds"):
        ws.probe(memory.retriever, _request("n1", "rgb"))
    ws.updates.append("complete sg1: passed the bed")
    text = ws.text()
    for part in (
        "2 of 2 rounds",
        "did I pass the bed?",
        "e1.trajectory",
        "yes, e1 runs past",
        "landmark_0.rgb, n0.rgb",
        "failed request:",
        "complete sg1",
        "inspected refs",
    ):
        assert part in text
    assert len(ws.failures) == 3
    ws.clear()
    assert not (ws.rounds or ws.failures or ws.updates or ws.inspected) and ws.rounds_left == 2
    assert np.array_equal(ws.bev_image(memory.graph, memory.bev), empty)


# -- EKM -----------------------------------------------------------------------------------
def test_ekm_applies_all_or_nothing_on_retrieved_refs_and_skips_duplicates(memory):
    know = memory.knowledge.copy()
    first = know.items("n0")[0]
    good = [
        {"op": "add", "ref": "n0", "content": "a door on the left leads to the hall"},
        {"op": "update", "ref": "n0", "knowledge_id": first.knowledge_id, "content": "a bedroom"},
    ]
    bad = [
        *good,
        {"op": "add", "ref": "n2", "content": "x"},
        {"op": "remove", "ref": "n0", "knowledge_id": "k999"},
        {"op": "rename", "ref": "n0"},
    ]
    before = [k.model_dump() for k in know.items("n0")]
    result = apply_operations(know, bad, ["n0", "e1"], "n3")
    assert not result.ok and [k.model_dump() for k in know.items("n0")] == before
    assert result.errors[0] == (
        "op 3 (add n2): n2 was not retrieved in this decision (retrieved refs: n0, e1)"
    )
    ids = [k.knowledge_id for k in know.items("n0")]  # op 4 sees op 1's new item
    assert result.errors[1].startswith(
        f"op 4 (remove n0): 'k999' is not a knowledge id of n0 (its ids: {', '.join(ids)}, k"
    )
    assert result.errors[2] == (
        "op 5 (rename n0): unknown 'op' 'rename'; expected one of 'add', 'update', 'remove'"
    )
    assert "\n" not in result.error and len(result.errors) == 3
    dupes = [*good, good[0], {"op": "add", "ref": "n0", "content": know.items("n0")[1].content}]
    result = apply_operations(know, dupes, ["n0", "e1"], "n3")
    assert result.ok and len(result.applied) == 2 and len(result.skipped) == 2
    assert "repeats an earlier operation" in result.skipped[0]
    assert f"duplicate of {know.items('n0')[1].knowledge_id}" in result.skipped[1]
    assert know.items("n0")[0].content == "a bedroom" and know.items("n0")[0].update_node_id == "n3"
    assert know.items("n0")[-1].content == "a door on the left leads to the hall"
    again = apply_operations(know, [good[1]], ["n0"], "n3")
    assert again.ok and again.skipped == (f"op 1 (update n0): duplicate of {first.knowledge_id}",)
    removed = apply_operations(
        know, [{"op": "remove", "ref": "n0", "knowledge_id": first.knowledge_id}], ["n0"], "n3"
    )
    assert removed.ok and first.knowledge_id not in [k.knowledge_id for k in know.items("n0")]
    assert memory.knowledge.items("n0")[0] == first  # the episode's knowledge was never touched


def test_ekm_context_is_text_with_rounds_updates_and_knowledge(memory):
    ws = Workspace()
    ws.probe(memory.retriever, _request("n1", "rgb", query="is n1 the hallway?"))
    ws.conclude("n1 is a hallway with two doors")
    ws.updates.append("add sg2: enter the second door")
    text = ekm_context(ws, memory.knowledge)
    assert text.splitlines()[0] == "retrieved refs: n1"
    assert "is n1 the hallway?" in text and "n1 is a hallway with two doors" in text
    assert "add sg2" in text and f"[{memory.knowledge.items('n1')[0].knowledge_id}]" in text


# -- compact index vs the full-graph context -----------------------------------------------
@pytest.mark.slow
def test_compact_index_is_much_smaller_than_the_full_graph_context():
    sizes = {}
    for walk in explore(RecordStore(None), 40):
        decision = len(walk.graph.nodes)
        if decision in (10, 20, 40):
            index = build_index(walk.graph, walk.knowledge, walk.current)
            full = Retriever(walk.graph, index, GridBev(walk.graph)).full_graph()
            sizes[decision] = (index.size(), full.size())
    for decision, (compact, full) in sizes.items():
        print(
            f"decisions {decision}: index {compact.chars} chars, 0 images; full graph "
            f"{full.chars} chars, {full.images} images ({full.pixels / 1e6:.1f} Mpx); "
            f"text ratio {full.chars / compact.chars:.1f}x"
        )
        assert compact.images == 0 and full.images > 4 * decision
    compact, full = sizes[40]
    assert full.chars > 2 * compact.chars and full.images > 300
