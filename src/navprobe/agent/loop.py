"""The NavProbe decision cycle over an `Environment`: formulate, probe, verify, act.

The agent is given only the task goal (instruction text or target category) and what
the environment's observations show; the caller resets the environment with the
episode and reads the evaluator's metrics afterwards.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from navprobe.agent.config import AgentConfig
from navprobe.agent.decision import Decision
from navprobe.agent.state import CallFailure, EpisodeMemory, Place, StepRecord
from navprobe.agent.timing import TimedEnvironment, split_times
from navprobe.agent.trace import TraceWriter, rounded
from navprobe.envs.base import Environment
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.task_state import TaskState
from navprobe.perception.detector import Detector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.contexts import AgendaContext, CategoriesContext, PlaceContext
from navprobe.reasoning.reasoner import Reasoner

PANORAMA_ACTIONS = 12


@dataclass(frozen=True)
class Task:
    """What the agent is told: the kind and the goal (instruction or target category)."""

    kind: str  # "vln" | "objectnav"
    goal: str
    target: str | None = None  # ObjectNav category


@dataclass
class EpisodeOutcome:
    """How an episode ended. `ended_by` "error" means a model call failed (no valid reply
    within its attempts): `error_kind` is then "model_connection" when the model could
    not be reached, else "model"; such an episode is an error, never a result."""

    decisions: int = 0
    stopped: bool = False
    ended_by: str = "decision budget"
    error: str | None = None
    error_kind: str | None = None
    landmark_categories: list[str] = field(default_factory=list)

    def model_failed(self, failure: CallFailure) -> None:
        """End the episode on a failed model call: it is the first cause of the end."""
        self.ended_by, self.error = "error", failure.error
        self.error_kind = "model_connection" if failure.connection else "model"


class NavProbeAgent:
    """One agent = one reasoner + config; `run` plays one episode into `folder`."""

    def __init__(self, reasoner: Reasoner, config: AgentConfig | None = None,
                 detector_factory: Callable[[list[str]], Detector] | None = None,
                 progress: Callable[[dict], None] | None = None):  # fmt: skip
        self.reasoner, self.cfg = reasoner, config or AgentConfig()
        self.detector_factory, self.progress = detector_factory, progress

    def run(self, env: Environment, task: Task, folder: Path) -> EpisodeOutcome:
        trace, out, env = TraceWriter(folder), EpisodeOutcome(), TimedEnvironment(env)
        mem = EpisodeMemory.create(task.goal, task.kind, folder)
        try:
            self._step_zero(mem, task, out, trace)
            while out.error is None and not self._over(env, out):
                step = StepRecord(out.decisions)
                t0, env_s = time.perf_counter(), env.seconds
                self._decide(env, mem, step, out)
                if step.failed_call is not None:
                    out.model_failed(step.failed_call)
                    step.data["failed_call"] = step.failed_call.error
                total = time.perf_counter() - t0
                step.data.update(split_times(total, env.seconds - env_s, step.model_calls))
                step.data["actions_used"] = env.actions_used
                trace.write(step.to_dict())
                out.decisions += 1
                if self.progress:
                    self.progress(step.to_dict())
        finally:
            mem.store.close()
            trace.close()
        return out

    # -- step 0 -------------------------------------------------------------------------
    def _step_zero(self, mem: EpisodeMemory, task: Task, out: EpisodeOutcome, trace) -> None:
        step = StepRecord(-1)
        if task.kind == "vln":
            res = step.calls(self.reasoner.initial_agenda(AgendaContext(task.goal)))
            if res.ok and self.cfg.task_state:
                mem.task_state = TaskState.for_vln(task.goal, res.reply.subgoals, "n0")
        elif self.cfg.task_state:
            mem.task_state = TaskState.for_objectnav(task.target or task.goal)
        cats = step.calls(self.reasoner.landmark_categories(
            CategoriesContext(task.goal, task.kind, task.target)))  # fmt: skip
        if cats.ok:
            out.landmark_categories = list(cats.reply.categories)
            if self.detector_factory is not None:
                mem.detector = self.detector_factory(detected_categories(out.landmark_categories))
        state = mem.task_state.to_dict() if mem.task_state else None
        if step.failed_call is not None:
            out.model_failed(step.failed_call)
            step.data["failed_call"] = step.failed_call.error
        step.data.update(step="initial", goal=task.goal,
                         landmark_categories=out.landmark_categories,
                         detected_categories=detected_categories(out.landmark_categories),
                         task_state=state)  # fmt: skip
        trace.write(step.to_dict())

    def _over(self, env: Environment, out: EpisodeOutcome) -> bool:
        if out.stopped:
            return True
        if env.done or env.actions_used + PANORAMA_ACTIONS > self.cfg.max_actions:
            out.ended_by = "action budget"
            return True
        return out.decisions >= self.cfg.max_decisions

    # -- one decision -------------------------------------------------------------------
    def _decide(self, env: Environment, mem: EpisodeMemory, step: StepRecord,
                out: EpisodeOutcome) -> None:  # fmt: skip
        pending, mem.pending_stop = mem.pending_stop, None
        if pending is not None and pending.stay_place is not None:  # no move: same views
            place = pending.stay_place
            step.data.update(node=place.node_id, reused_place=True,
                             obs_ids=list(mem.graph.nodes[place.node_id].obs_ids))  # fmt: skip
        else:
            place = self._observe(env, mem, step)
        ending = Decision(env, mem, place, step, self.reasoner, self.cfg).run(pending)
        if ending.stopped:
            out.stopped = True
        if ending.ended_by is not None:
            out.ended_by, out.error = ending.ended_by, ending.error

    def _observe(self, env: Environment, mem: EpisodeMemory, step: StepRecord) -> Place:
        pano = capture_panorama(env)
        mem.occupancy.integrate_views(pano.views, pano.pose)
        level = mem.occupancy.level_for(pano.pose.position[1])
        dets = []
        if mem.detector is not None:
            dets = [d for k, v in enumerate(pano.views) for d in mem.detector.detect(v, k)]
        node = mem.graph.add_place(pano.views, pano.pose, dets, floor=level)
        if mem.last_node is not None and mem.last_outcome is not None:
            relation = _relation(mem.graph.nodes[mem.last_node].pose.position[1], pano.pose)
            mem.graph.add_transition(mem.last_node, node, mem.last_outcome, relation,
                                     mem.last_frame_ids)  # fmt: skip
        res = step.calls(self.reasoner.place_memory(
            PlaceContext(node, [v.rgb for v in pano.views], dets)))  # fmt: skip
        if res.ok:
            r = res.reply
            mem.knowledge.seed_place(node, r.place, [r.front, r.left, r.back, r.right])
        mem.knowledge.seed_landmarks(mem.graph, node, self.cfg.index_geometry)
        step.data.update(node=node, pose={"position": pano.pose.position, "yaw": pano.pose.yaw},
                         floor=level, detections=[d.category for d in dets],
                         **_place_fields(mem.graph, node))  # fmt: skip
        return Place(node, list(pano.views), dets)


SKILL_CATEGORIES = ("stairs",)  # detected in every episode: VerticalMove is grounded on them


def detected_categories(chosen: list[str]) -> list[str]:
    """What the episode's detector looks for: the landmark categories the model chose,
    and the structural ones the agent's own skills need whatever it chose (a model
    asked for an ObjectNav target's neighbours rarely lists stairs)."""
    return list(dict.fromkeys([*chosen, *SKILL_CATEGORIES]))


def _place_fields(graph: EpisodicGraph, node_id: str) -> dict:
    """A new place's trace fields: its view ids, its detections (landmark, view, pixel
    box, score) and the landmarks they created or moved (id, category, position)."""
    node = graph.nodes[node_id]
    touched = dict.fromkeys(d.landmark_id for d in node.detections)
    landmarks = [graph.landmarks[lm] for lm in touched]
    return {
        "obs_ids": list(node.obs_ids),
        "place_detections": [{"landmark": d.landmark_id, "view": d.view, "box": list(d.box),
                              "score": round(d.score, 3)} for d in node.detections],
        "landmarks": [{"id": lm.landmark_id, "category": lm.category,
                       "position": rounded(lm.position)} for lm in landmarks],
    }  # fmt: skip


def _relation(prev_y: float, pose, climb_m: float = 1.0) -> str:
    """move, or stairs_up / stairs_down when the base height changed by > `climb_m`."""
    dy = pose.position[1] - prev_y
    if abs(dy) <= climb_m:
        return "move"
    return "stairs_up" if dy > 0 else "stairs_down"
