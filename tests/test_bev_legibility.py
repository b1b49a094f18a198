"""The BEV the skill policy and the grounder are shown is legible: cropped and scaled
before anything is drawn, its labels at least 14 px tall, and sent at its own size."""

from __future__ import annotations

import base64

import cv2
import numpy as np
import pytest

from fake_model import ModelServer
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.observation import View
from navprobe.drawing.marks import (
    SquareMark,
    circle_rect,
    labelled_square,
    labelled_squares,
    numbered_circle,
)
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.overlays import (
    BEV_CIRCLE_PX,
    BEV_LABEL_MIN_PX,
    BEV_LABEL_SCALE,
    BEV_LONG_SIDE_MAX_PX,
    BEV_SHORT_SIDE_PX,
    NODE_FILL,
    SENT_WIDTH_PX,
    draw_views,
)
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.messages import encode_image
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.reasoning.roles import ROLES
from navprobe.sim.episodes import iter_episodes


def _ink_height(img: np.ndarray, ink: tuple[int, int, int]) -> int:
    rows = np.flatnonzero(np.all(np.abs(img.astype(int) - ink) < 60, axis=2).any(axis=1))
    return int(rows[-1] - rows[0] + 1) if len(rows) else 0


@pytest.mark.parametrize("label", ["1", "8", "17"])
def test_candidate_labels_are_at_least_14_px_tall(label):
    img = np.full((80, 80, 3), 128, np.uint8)
    numbered_circle(img, (40, 40), label, radius=BEV_CIRCLE_PX, fill=(255, 255, 255))
    inside = img[40 - BEV_CIRCLE_PX + 3 : 40 + BEV_CIRCLE_PX - 2, 30:50]  # inside the ring
    assert _ink_height(inside, (0, 0, 0)) >= BEV_LABEL_MIN_PX


def test_node_labels_are_at_least_14_px_tall():
    img = np.full((60, 160, 3), 255, np.uint8)
    labelled_square(img, (20, 30), "n12", half=9, fill=(40, 90, 230), scale=BEV_LABEL_SCALE)
    assert _ink_height(img[:, 32:], (40, 90, 230)) >= BEV_LABEL_MIN_PX


@pytest.mark.parametrize("width", [640, 960, 1280])
def test_visited_place_markers_are_at_least_14_px_tall_as_the_model_receives_them(width):
    height = width * 9 // 16
    k = np.array([[width / 2, 0, width / 2], [0, width / 2, height / 2], [0, 0, 1]], float)
    view = View(np.full((height, width, 3), 200, np.uint8), np.full((height, width), 5.0,
                np.float32), k, np.eye(4))  # fmt: skip
    point = (0.0, -0.5, -3.0)  # 3 m ahead of the camera (looking along -z), below it
    drawn = draw_views([view], [], {"n12": point})[0]
    jpeg = encode_image(drawn).jpeg
    sent = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    assert sent.shape[1] == SENT_WIDTH_PX  # what the backend sends at its default size
    mask = np.all(np.abs(sent.astype(int) - NODE_FILL) < 60, axis=2)
    cols = np.flatnonzero(mask.any(axis=0))
    u = cols[0]  # the square's left edge: the square, then a gap, then the label
    gap = next(c for c in range(u, sent.shape[1]) if not mask[:, c].any())
    square, label = sent[:, u:gap], sent[:, gap:]
    assert _ink_height(square, NODE_FILL) >= 14 and gap - u >= 14
    assert _ink_height(label, NODE_FILL) >= 14


def _overlap(a, b) -> bool:
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def test_labels_of_clustered_squares_cover_no_square_or_label_and_stay_in_the_image():
    img = np.full((240, 320, 3), 200, np.uint8)
    blue, orange = (20, 120, 230), (230, 120, 20)
    marks = [SquareMark(uv, f"landmark_{k}", blue)
             for k, uv in enumerate([(150, 120), (160, 126), (152, 136)])]  # fmt: skip
    marks.append(SquareMark((300, 60), "n3", orange))  # its label does not fit on the right
    rects = labelled_squares(img, marks, half=9, scale=BEV_LABEL_SCALE)
    squares = [(u - 9, v - 9, u + 9, v + 9) for u, v in (m.uv for m in marks)]
    assert len(rects) == 4
    for i, r in enumerate(rects):
        assert min(r[0], r[1]) >= 0 and r[2] <= 320 and r[3] <= 240
        assert not any(_overlap(r, o) for o in [*squares, *rects[:i], *rects[i + 1 :]])
    for r, m in zip(rects, reversed(marks), strict=True):  # the top mark is labelled first
        assert _ink_height(img[r[1] : r[3], r[0] : r[2]], m.fill) >= BEV_LABEL_MIN_PX


def test_a_label_makes_way_for_a_candidate_circle():
    img = np.full((200, 300, 3), 200, np.uint8)
    circle = circle_rect((150, 100), BEV_CIRCLE_PX)  # where the label would go first
    (rect,) = labelled_squares(img, [SquareMark((120, 100), "n2", (230, 120, 20))], half=9,
                               scale=BEV_LABEL_SCALE, avoid=[circle])  # fmt: skip
    assert not _overlap(rect, circle) and rect[2] <= 120 - 9  # on the square's left


def test_the_bev_sent_to_the_skill_policy_is_scaled_and_not_shrunk(tmp_path):
    episode = next(iter_episodes("vln", 1, 4))
    with ModelServer(stop_at=2) as server:
        role = RoleConfig(model="fake-model", max_tokens=800, timeout_s=5)
        config = BackendConfig(roles=dict.fromkeys(ROLES, role), base_url=server.base_url,
                               structured="json_schema")  # fmt: skip
        agent = NavProbeAgent(OpenAIReasoner(OpenAIBackend(config)), AgentConfig(max_decisions=2),
                              lambda c: SensorDetector(c))  # fmt: skip
        run_one(BuiltinEnv(camera=CameraConfig(width=320, height=180)), episode, agent,
                tmp_path, {})  # fmt: skip
    policy = [r for r in server.requests if _schema(r.body) == "SkillReply"]
    assert policy
    parts = [p for p in policy[-1].body["messages"][-1]["content"] if p["type"] == "image_url"]
    bev = _decode(parts[-1]["image_url"]["url"])
    views = _decode(parts[0]["image_url"]["url"])
    h, w = bev.shape[:2]
    assert min(h, w) == BEV_SHORT_SIDE_PX or max(h, w) == BEV_LONG_SIDE_MAX_PX
    assert views.shape[:2] == (180, 320)  # the camera views keep their size limit


def _schema(body: dict) -> str | None:
    return body.get("response_format", {}).get("json_schema", {}).get("name")


def _decode(url: str) -> np.ndarray:
    data = base64.b64decode(url.split(",", 1)[1])
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
