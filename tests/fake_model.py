"""A local OpenAI-compatible server that plays a model: a valid reply for every role.

The role is read from the request's structured-output schema name (`response_format:
json_schema`), or in JSON mode (`response_format: json_object`, the schema carried in the
message text) from the root `title` of the first JSON schema found in the messages; the
reply is decided from the request's text. `ModelServer(faults)` replaces the k-th request's
reply (a `Scripted` response, or a function of the valid answer); `delay_s` delays every
reply (a slow model, for the evaluation benchmark); `stop_at` is the decision at which
the skill policy stops (before it, it explores).

`ModelServer(roles={"grounder": script, ...})` scripts replies per role and per call: for
each request of that role (the role named by the schema, `ROLE_OF`), `script(turn)` gets
a `Turn` (the role, `k` the 1-based count of that role's requests so far, repairs
included, the request's text and the valid answer) and returns a reply dict, a `Scripted`
response, or None for the valid answer. `server.turns` holds every request as a `Turn`,
in order; `server.of(role)` those of one role.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass

from fake_openai_server import FakeOpenAIServer, Received, Scripted, reply


def user_text(body: dict) -> str:
    """Every text part of the conversation, in order."""
    return "\n".join(_text(m["content"]) for m in body["messages"])


def round_text(body: dict) -> str:
    """The text of the latest round: the last user message that is not a request to
    correct a rejected reply (a conversation that goes on, as the executive's does in a
    decision, is answered for its latest round)."""
    for m in reversed(body["messages"]):
        text = _text(m["content"])
        if m["role"] == "user" and not text.startswith(REJECTED):
            return text
    return ""


def _text(content) -> str:
    if isinstance(content, str):
        return content
    return "\n".join(p["text"] for p in content if p.get("type") == "text")


def schema_name(body: dict) -> str | None:
    """The reply schema's name: `json_schema.name`, else (JSON mode) the root `title` of the
    first JSON schema in the message text; None if neither is there."""
    fmt = body.get("response_format") or {}
    if fmt.get("type") == "json_schema":
        return (fmt.get("json_schema") or {}).get("name")
    schema = embedded_schema(user_text(body))
    return schema.get("title") if schema else None


def embedded_schema(text: str) -> dict | None:
    """The first JSON object in `text` that looks like a schema (has `properties`)."""
    decoder, start = json.JSONDecoder(), text.find("{")
    while start != -1:
        try:
            found, end = decoder.raw_decode(text, start)
        except ValueError:
            start = text.find("{", start + 1)
            continue
        if isinstance(found, dict) and "properties" in found:
            return found
        start = text.find("{", end)
    return None


def model_answer(body: dict, stop_at: int = 1) -> dict:
    """A valid reply for the role of this request, decided from its text."""
    name = schema_name(body)
    text = user_text(body)
    if name == "InitialAgendaReply":
        return {"subgoals": ["walk to the goal", "stop there"]}
    if name == "LandmarkCategoriesReply":
        return {"categories": ["chair", "bed", "sofa"]}
    if name == "PlaceMemoryReply":
        return dict.fromkeys(("place", "front", "left", "back", "right"), "a room")
    if name == "ExecutiveReply":
        return _executive(round_text(body))
    if name == "EkmReply":
        ref = re.search(r"refs?: ([\w]+)", text)
        return {
            "ops": [{"op": "add", "ref": ref.group(1), "content": "seen before"}] if ref else []
        }
    if name == "SkillReply":
        decision = int(re.search(r"[Dd]ecision (\d+)", text).group(1))
        if decision < stop_at:
            return {"action": {"type": "GoToWaypoint", "direction": "any", "subgoal_id": "sg1",
                               "reason": "explore"}}  # fmt: skip
        return {
            "action": {
                "type": "Stop",
                "approach": "stay",
                "stop_objective": "the goal's stopping relation",
                "reason": "done",
            }
        }
    if name == "GrounderReply":
        return _grounder(text)
    raise AssertionError(f"unexpected schema {name}")


def _grounder(text: str) -> dict:
    """The first label shown, with the view it is captioned in ("bev" when no view
    caption names one)."""
    for view, group in re.findall(r"current view (\w+) \(labels ([\d, ]+)\)", text):
        found = [int(x) for x in group.split(",") if x.strip()]
        if found:
            return {"reason": "first shown", "view": view, "label": found[0]}
    labels = [int(x) for g in re.findall(r"labels ([\d, ]+)\)", text) for x in g.split(",")
              if x.strip()]  # fmt: skip
    if labels:
        return {"reason": "first shown", "view": "bev", "label": labels[0]}
    return {"reason": "none shown", "view": None, "label": None}


def _executive(text: str) -> dict:
    out = {"conclusion": None, "assessment": "moving on", "task_ops": [], "retrieval": None,
           "terminal": None, "missing_constraints": []}  # fmt: skip
    if "Evidence for query:" in text:
        out["conclusion"] = {"answer": "n0 looked like a room", "supporting_refs": ["n0"],
                             "unknown": ""}  # fmt: skip
    elif "Retrieval allowed: yes" in text:
        out["retrieval"] = {"query": "what was at n0?", "items": [{"ref": "n0", "fields": ["rgb"]}]}
    if "Terminal check: yes" in text:
        out["terminal"] = "done"
        out["task_ops"] = [{"op": "complete", "subgoal_id": s, "result": "reached"}
                           for s in re.findall(r"(sg\d+) \[active", text)]  # fmt: skip
    return out


ROLE_OF = {"InitialAgendaReply": "initial_agenda", "LandmarkCategoriesReply": "landmark_categories",
           "PlaceMemoryReply": "place_memory", "ExecutiveReply": "executive", "EkmReply": "ekm",
           "SkillReply": "skill_policy", "GrounderReply": "grounder"}  # fmt: skip
REJECTED = "Your previous reply was rejected"  # how the client asks for a correction


@dataclass(frozen=True)
class Turn:
    """One request as a role script sees it."""

    role: str  # "executive", "skill_policy", ... (from the schema name)
    k: int  # 1-based: the k-th request of this role, repair requests included
    text: str  # every text part of the conversation, in order (`user_text`)
    answer: dict  # the valid reply `model_answer` would send
    body: dict

    @property
    def latest(self) -> str:
        """The text of the latest round (`round_text`)."""
        return round_text(self.body)

    @property
    def repair(self) -> bool:
        """The request asks to correct a rejected reply (the last message is the feedback)."""
        last = self.body["messages"][-1]["content"]
        return isinstance(last, str) and last.startswith(REJECTED)

    @property
    def decision(self) -> int | None:
        """The decision the request names ("Decision 2, ..."), None if it names none."""
        found = re.search(r"Decision (\d+)", self.text)
        return int(found.group(1)) if found else None


RoleScript = Callable[[Turn], "dict | Scripted | None"]


class ModelServer(FakeOpenAIServer):
    """Answers every role validly; `faults[k]` replaces the k-th request's answer and
    `roles[role](turn)` a role's answers (see the module docstring)."""

    def __init__(self, faults: dict[int, object] | None = None, *, delay_s: float = 0.0,
                 stop_at: int = 1, roles: dict[str, RoleScript] | None = None):  # fmt: skip
        super().__init__()
        self.faults = faults or {}
        self.delay_s, self.stop_at = delay_s, stop_at
        self.roles = roles or {}
        self.turns: list[Turn] = []

    def of(self, role: str) -> list[Turn]:
        """The requests of `role`, in order."""
        return [t for t in self.turns if t.role == role]

    def respond_to(self, received: Received) -> Scripted:
        with self._lock:
            self.requests.append(received)
            k = len(self.requests)
            answer = model_answer(received.body, self.stop_at)
            role = ROLE_OF.get(schema_name(received.body) or "", "unknown")
            turn = Turn(role, len(self.of(role)) + 1, user_text(received.body), answer,
                        received.body)  # fmt: skip
            self.turns.append(turn)
        fault = self.faults.get(k)
        if fault is None and role in self.roles:
            fault = self.roles[role](turn)
            if isinstance(fault, dict):
                fault = reply(fault, delay_s=self.delay_s)
        if callable(fault):
            return fault(answer)
        return fault if fault is not None else reply(answer, delay_s=self.delay_s)
