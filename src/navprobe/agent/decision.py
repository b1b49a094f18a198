"""One decision after arriving at a place (DECISION_LOOP.md section 1).

1. A pending Stop is judged first: the terminal check runs on the fresh panorama at the
   approach's endpoint, with the stop objective (the task's stopping relation the
   policy stated), the Stop's plan and the approach's frames, retrieval allowed. An
   approach that did not reach its waypoint is not checked: the next decision reports
   it as a failed move. "done" ends the episode with STOP; "continue" writes its missing
   constraints to the working memory and the decision goes on.
2. Executive rounds. Every executive run of the decision (the terminal check, the
   assessment, each reassessment) shares one workspace and one budget of `r_max`
   retrieval rounds (`DecisionProbe`).
3. Skill choice. A Backtrack switches the planning viewpoint to a visited place's
   stored panorama (at most `max_backtracks` switches, never at decision 0, never to
   the current place); the executive first reassesses on that place's stored views
   (the task state is no longer current), then the skill policy chooses there; the
   robot does not move until a move is grounded there.
4. Grounding. "No candidate fits" is feedback: the executive reassesses with it and
   the skill policy chooses again, at most `max_preparations` times; then the episode
   ends as a grounding failure with every feedback in its record.
5. The move, or a Stop: an approach move (or "stay") whose terminal check opens the
   next decision. A VerticalMove is grounded on candidates on the stairs in the current
   views (agent/stairs.py), walked to, and climbed on to the next landing; the next
   decision reports the stair move in its working memory (a new floor, or why not).

6. EKM, once at the end of a decision that retrieved and goes on (the episode did not
   end in it), over all the decision's retrieval rounds and conclusions.

Everything that happens goes to the decision's working memory, which every later
executive round, the skill policy and the grounder read, and to the trace.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navprobe.agent.acting import (
    SkillChoice,
    choose_skill,
    climb_stairs,
    consolidate,
    execute_move,
    ground,
    stair_candidates,
    stop_candidates,
)
from navprobe.agent.config import AgentConfig
from navprobe.agent.executive import DecisionProbe, ExecutiveOutcome, run_executive
from navprobe.agent.stairs import StairMove, stair_region
from navprobe.agent.state import EpisodeMemory, PendingStop, Place, StepRecord
from navprobe.core.observation import Detection
from navprobe.envs.base import Environment
from navprobe.memory.working_memory import WorkingMemory
from navprobe.reasoning.reasoner import Reasoner
from navprobe.reasoning.roles import Backtrack, Conclusion, GoToWaypoint, Stop, VerticalMove


@dataclass
class Ending:
    """How the episode ends in this decision, if it does (set on the outcome by the loop)."""

    stopped: bool = False
    ended_by: str | None = None
    error: str | None = None


@dataclass
class Decision:
    """The state of one decision at the physical place `place`."""

    env: Environment
    mem: EpisodeMemory
    place: Place
    step: StepRecord
    reasoner: Reasoner
    cfg: AgentConfig
    wm: WorkingMemory = field(default_factory=WorkingMemory)
    ending: Ending = field(default_factory=Ending)
    probe: DecisionProbe | None = None  # opened when the decision starts

    def run(self, pending: PendingStop | None) -> Ending:
        """Play the decision; the trace fields go to `step`."""
        self.probe = DecisionProbe.open(self.mem, self.place, self.cfg)
        try:
            self._previous_move()
            self.mem.last_outcome, self.mem.last_node = None, self.place.node_id
            if pending is not None and self._terminal_check(pending):
                return self.ending
            ex = self._executive()
            if ex is not None:
                self._act(ex.assessment, list(ex.conclusions))
            if self.cfg.ekm and not self.ending.stopped and self.ending.ended_by is None:
                consolidate(self.mem, self.place.node_id, self.reasoner, self.step,
                            self.probe.workspace)  # fmt: skip
        finally:
            self.step.data["working_memory"] = self.wm.to_list()
        return self.ending

    # -- before acting ----------------------------------------------------------------------
    def _previous_move(self) -> None:
        last = self.mem.last_outcome
        if (
            self.mem.last_vertical is None
            and last is not None
            and (not last.reached or last.truncated)
        ):
            why = "the action budget ended it" if last.truncated else "it stopped short"
            skill = self.mem.last_skill
            unchecked = "; the stop was not checked" if skill.startswith("Stop") else ""
            self.wm.add("previous_move", f"the last move ({skill}) did not reach its waypoint "
                                         f"({why}, {last.actions} actions){unchecked}")  # fmt: skip
        vertical, self.mem.last_vertical = self.mem.last_vertical, None
        if vertical is not None:  # every stair move is reported, failed or not
            floor = self.mem.graph.nodes[self.place.node_id].floor
            changed = vertical.climbed and floor != vertical.start_floor
            outcome = vertical.outcome if changed or not vertical.climbed else "no floor change"
            self.wm.add("stairs", vertical.feedback(floor), direction=vertical.direction,
                        outcome=outcome, changed=changed)  # fmt: skip
            return

    def _terminal_check(self, pending: PendingStop) -> bool:
        """Judge the pending Stop; True when the decision is over (done, or an error)."""
        check = self._executive(pending)
        node = self.mem.graph.nodes[self.place.node_id]
        self.step.data["terminal_check"] = {
            "objective": pending.objective, "plan": pending.plan,
            "frame_ids": list(pending.frame_ids),
            "node": node.node_id, "obs_ids": list(node.obs_ids),
            "terminal": check.terminal if check else None,
            "missing_constraints": check.missing if check else [],
        }  # fmt: skip
        if check is None:
            return True
        if check.terminal == "done":
            self.env.stop()
            self.ending.stopped, self.ending.ended_by = True, "stop"
            self.step.action = {"type": "STOP", "arguments": {"objective": pending.objective},
                                "outcome": {"terminal": "done"}}  # fmt: skip
            return True
        missing = "; ".join(check.missing) or "not stated"
        self.wm.add("terminal_check", f"continue: the stop at '{pending.objective}' is not "
                                      f"confirmed here; missing: {missing}")  # fmt: skip
        return False

    def _executive(self, terminal: PendingStop | None = None,
                   view: Place | None = None) -> ExecutiveOutcome | None:  # fmt: skip
        """Executive rounds at the physical place (on `view`'s stored views after a
        Backtrack switch); None (and the error set) on failure."""
        mem, step = self.mem, self.step
        before = mem.task_state.to_dict() if mem.task_state else None
        ex = run_executive(mem, self.place, step.decision, self.reasoner, self.cfg, step,
                           self.wm, self.probe, terminal, view)  # fmt: skip
        step.data.setdefault("task_state_before", before)
        after = mem.task_state.to_dict() if mem.task_state else None
        step.data.update(assessment=ex.assessment, task_state=after)
        if ex.error:
            self._fail("error", ex.error)
            return None
        mem.assessments.append(ex.assessment)
        return ex

    # -- acting -------------------------------------------------------------------------------
    def _act(self, assessment: str, conclusions: list[Conclusion]) -> None:
        view, switches, feedbacks = self.place, 0, []
        while True:
            anchors = self._anchors(view, switches)
            choice = choose_skill(self.mem, view, self.step.decision, assessment, conclusions,
                                  self.reasoner, self.step, self.wm, view is not self.place,
                                  anchors)  # fmt: skip
            if choice.reply is None:
                self._fail("error", f"skill policy: {choice.error}")
                return
            action = choice.reply.action
            self._record_skill(view, action)
            if isinstance(action, Backtrack):
                switches += 1
                view = stored_place(self.mem, action.anchor_node_id)
                self._switched(action.anchor_node_id)
                ex = self._executive(view=view)  # reassess on the anchor's stored views
                if ex is None:
                    return
                assessment, conclusions = ex.assessment, [*conclusions, *ex.conclusions]
                continue
            feedback = self._carry_out(view, action, choice)
            if feedback is None:
                return
            feedbacks.append(feedback)
            self.wm.add("grounding", f"{action.type} at {view.node_id}: {feedback}")
            self.step.data["preparations"] = len(feedbacks)
            if len(feedbacks) >= self.cfg.max_preparations:
                self._fail("grounding failure", "no waypoint fits the chosen action after "
                           f"{len(feedbacks)} preparations: " + " | ".join(feedbacks))  # fmt: skip
                return
            ex = self._executive()  # the task state is no longer current: reassess
            if ex is None:
                return
            assessment, conclusions = ex.assessment, [*conclusions, *ex.conclusions]
            view = self.place

    def _anchors(self, view: Place, switches: int) -> list[str]:
        """The visited places a Backtrack may switch to now."""
        if self.step.decision == 0 or switches >= self.cfg.max_backtracks:
            return []
        here = {self.place.node_id, view.node_id}
        return [n for n in self.mem.graph.nodes if n not in here]

    def _record_skill(self, view: Place, action) -> None:
        args = action.model_dump(exclude={"type"})
        self.step.data.setdefault("skills", []).append(
            {"type": action.type, "arguments": args, "place": view.node_id}
        )
        text = "; ".join(f"{k}: {v}" for k, v in args.items())
        self.wm.add("skill", f"{action.type} at {view.node_id} ({text})", type=action.type,
                    place=view.node_id, **args)  # fmt: skip
        self.step.action = {"type": action.type, "arguments": args}

    def _switched(self, anchor: str) -> None:
        self.step.data.setdefault("backtracks", []).append(anchor)
        here = self.place.node_id
        self.wm.add("backtrack", f"planning viewpoint switched to {anchor}: its stored "
                                 f"views; the robot has not moved (it is at {here})")  # fmt: skip
        self.step.action["outcome"] = {"planning_viewpoint": anchor}

    def _carry_out(self, view: Place, action, choice: SkillChoice) -> str | None:
        """Ground and execute a move or a Stop; the grounding feedback when none fits."""
        if isinstance(action, Stop):
            return self._stop(view, action)
        if isinstance(action, VerticalMove):
            return self._vertical(view, action)
        assert isinstance(action, GoToWaypoint)
        found = ground(self.mem, view, action, choice.candidates, choice.labelled, choice.bev,
                       self.reasoner, self.cfg, self.step, self.wm,
                       view is not self.place)  # fmt: skip
        if found.candidate is None:
            return found.feedback
        self._move(found.candidate)
        return None

    def _vertical(self, view: Place, action: VerticalMove) -> str | None:
        """Ground a VerticalMove on the stair candidates, walk there and climb on to the
        next landing; the outcome is judged at arrival (the next decision)."""
        if not any(d.category == "stairs" for d in view.detections):
            return f"no stairs are detected in the views of {view.node_id}"
        node = self.mem.graph.nodes[view.node_id]
        region = stair_region(self.mem.occupancy, view.views, view.detections, node.pose,
                              action.direction)  # fmt: skip
        cands, labelled, bev = stair_candidates(self.mem, view, region, self.step)
        found = ground(self.mem, view, action, cands, labelled, bev, self.reasoner, self.cfg,
                       self.step, self.wm, view is not self.place)  # fmt: skip
        if found.candidate is None:
            return found.feedback
        start = self.mem.graph.nodes[self.place.node_id]
        self._move(found.candidate)
        move = StairMove(action.direction, start.floor, start.pose.xyz[1])
        axis = region.axis if region is not None else None
        if axis is None:  # from the place planned from towards the grounded point
            d = np.subtract(found.candidate.position, node.pose.xyz)[[0, 2]]
            axis = d / max(float(np.hypot(*d)), 1e-6)
        summary = self.step.action["outcome"]
        climb_stairs(self.env, self.mem, move, region, axis, summary, self.cfg)
        self.step.data["stair_move"] = move.to_dict()
        summary["stair_move"] = move.outcome
        self.mem.last_vertical = move
        return None

    def _stop(self, view: Place, action: Stop) -> str | None:
        objective = action.stop_objective
        plan = f"Stop, approach '{action.approach}': {action.reason}"
        if action.approach.strip().lower() == "stay":
            self.mem.pending_stop = PendingStop(objective, plan, stay_place=self.place)
            self.step.action["outcome"] = {"approach": "stay", "terminal_check": "next decision"}
            return None
        cands, labelled, bev = stop_candidates(self.mem, view)
        found = ground(self.mem, view, action, cands, labelled, bev, self.reasoner, self.cfg,
                       self.step, self.wm, view is not self.place)  # fmt: skip
        if found.candidate is None:
            return found.feedback
        self._move(found.candidate)
        if not self.mem.last_outcome.reached:  # a failed approach is a failed move
            self.step.action["outcome"]["terminal_check"] = "none: the approach failed"
            return None
        self.mem.pending_stop = PendingStop.after(objective, plan, self.mem.last_frame_ids)
        self.step.action["outcome"]["terminal_check"] = "next decision"
        return None

    def _move(self, cand) -> None:
        """Walk from the robot's real pose to a candidate (of the physical or a stored
        place); the move's edge starts at the physical place."""
        self.mem.last_node = self.place.node_id
        action = self.step.action
        approach = action["arguments"].get("approach")
        self.mem.last_skill = action["type"] + (f" approaching '{approach}'" if approach else "")
        summary = execute_move(self.env, self.mem, cand.position, self.cfg)
        self.step.action["outcome"] = {"label": cand.label, "target": cand.position, **summary}

    def _fail(self, ended_by: str, error: str) -> None:
        self.ending.ended_by, self.ending.error = ended_by, error
        self.step.action.setdefault("outcome", {})["error"] = error
        self.step.action.setdefault("type", "none")


def stored_place(mem: EpisodeMemory, node_id: str) -> Place:
    """A visited node's panorama and detections, from the record store."""
    node = mem.graph.nodes[node_id]
    views = [mem.store.view(o) for o in node.obs_ids]
    lms = mem.graph.landmarks
    dets = [Detection(lms[d.landmark_id].category, d.score, d.box, lms[d.landmark_id].position,
                      d.view) for d in node.detections]  # fmt: skip
    return Place(node_id, views, dets)
