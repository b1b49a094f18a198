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
from navprobe.drawing.marks import labelled_square, numbered_circle
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.overlays import (
    BEV_CIRCLE_PX,
    BEV_LABEL_MIN_PX,
    BEV_LABEL_SCALE,
    BEV_LONG_SIDE_MAX_PX,
    BEV_SHORT_SIDE_PX,
)
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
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
