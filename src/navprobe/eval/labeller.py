"""Labelling retrieval queries with the paper's non-exclusive dimensions (spec section 10):
action execution, spatial/route relation, landmark/target identification.

`RuleLabeller` is transparent and offline: a query has a dimension when any of that
dimension's rules (named, case-insensitive regular expressions on word boundaries, in
`RULES` below) matches it. Rules are approximate by design; read them before trusting a
share. `ModelLabeller` asks the `query_labeller` role of an OpenAI-compatible model
(`reasoning/labelling.py`), one query per call, and keeps every label in the folder's
`LabelStore`. A bad reply leaves its query unlabelled with the error, and that is
recorded too (a second report pays nothing); a transport failure (timeout, connection,
HTTP error) is not recorded, so the next report retries it, and it stops the calls for
the remaining queries of this report.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import TYPE_CHECKING, Protocol

from navprobe.eval.label_store import LabelStore, QueryLabel
from navprobe.reasoning.labelling import QueryLabellerReply, load_labeller_prompt
from navprobe.reasoning.messages import Message

if TYPE_CHECKING:
    from navprobe.reasoning.backend import OpenAIBackend

_OBJECTS = ("bed|sofa|couch|chair|table|desk|toilet|sink|tv|television|monitor|plant|door"
            "|doorway|window|cabinet|shelf|counter|fridge|refrigerator|lamp|rug|picture"
            "|painting|mirror|bathtub|tub|shower|dresser|wardrobe|fireplace|piano|oven|stove"
            "|bench|stool|railing|arch|archway")  # fmt: skip
_ROOMS = ("room|bedroom|bathroom|kitchen|hallway|hall|corridor|dining|office|closet|laundry"
          "|garage|lobby|entryway|foyer|balcony|staircase|stairs|stairway")  # fmt: skip
RULES: dict[str, tuple[tuple[str, str], ...]] = {
    "action": (
        (
            "movement verb",
            r"turn(s|ed|ing)?|go(es|ing|ne)?|went|walk(s|ed|ing)?|mov(e|es|ed|ing)"
            r"|enter(s|ed|ing)?|exit(s|ed|ing)?|leav(e|es|ing)|pass(es|ed|ing)?|climb(s|ed|ing)?"
            r"|cross(es|ed|ing)?|head(s|ed|ing)? (to|into|towards?|for|up|down)|continu(e|es|ed)"
            r"|stop(s|ped|ping)?|reach(es|ed|ing)?|arriv(e|es|ed|ing)|ascend(ed)?|descend(ed)?"
            r"|approach(es|ed|ing)?|follow(s|ed|ing)?",
        ),
        (
            "subgoal or step progress",
            r"sg\d+|subgoals?|step \d+|satisf(y|ied)|complet(e|ed)"
            r"|done|already|executed|finished",
        ),
        ("asks what the robot did", r"(did|have|has) (i|we|the (robot|agent))"),
        ("where a move led", r"led|leads?|end(s|ed)? up"),
    ),
    "spatial": (
        ("direction", r"left|right|ahead|behind|front|straight|forward|opposite|sideways"),
        (
            "relation",
            r"next to|beside|near(by|est|er)?|between|past|beyond|towards?|across"
            r"|along|through|around the|close(r|st)? to|far(ther|thest)?|adjacent|facing",
        ),
        (
            "route order or extent",
            r"after|before|end of|route|path|direction|which way"
            r"|distance|how far|\d+(\.\d+)? ?(m|meters?|metres?)",
        ),
        ("floor", r"upstairs|downstairs|floors?|level|up the stairs|down the stairs"),
    ),
    "landmark": (
        (
            "identification",
            r"which(?! way)|what|identify|is (it|this|that|there)|really|see"
            r"|seen|visible|found|find|looks? like|contains?|located|where is|sightings?"
            r"|detect(ed|ion)?",
        ),
        ("landmark or target", r"landmark(_\d+)?|landmarks|target|objects?|goal"),
        ("room", _ROOMS),
        ("object category", f"({_OBJECTS})s?"),
    ),
}
TRANSPORT_ERRORS = frozenset({"timeout", "connection", "http", "cache_miss"})
_COMPILED = {
    dim: tuple((name, re.compile(rf"\b({rx})\b", re.IGNORECASE)) for name, rx in rules)
    for dim, rules in RULES.items()
}


class Labeller(Protocol):
    """Labels queries; `name` and `model` key its labels, `description` names it in reports."""

    name: str
    model: str | None
    description: str

    def label(self, queries: Iterable[str]) -> dict[str, QueryLabel]: ...


def rule_matches(query: str) -> dict[str, list[str]]:
    """The names of the rules that match `query`, per dimension (dimensions with a match)."""
    found = {
        dim: [name for name, rx in rules if rx.search(query)] for dim, rules in _COMPILED.items()
    }
    return {dim: names for dim, names in found.items() if names}


class RuleLabeller:
    """The keyword/regex rules of `RULES`; offline, deterministic, free."""

    name = "rules"
    model = None
    description = "rules (keyword/regex rules of navprobe.eval.labeller.RULES)"

    def label(self, queries: Iterable[str]) -> dict[str, QueryLabel]:
        return {q: QueryLabel(frozenset(rule_matches(q))) for q in queries}


class ModelLabeller:
    """The `query_labeller` role on an OpenAI-compatible model, labels kept in `store`."""

    name = "model"
    role = "query_labeller"

    def __init__(self, backend: OpenAIBackend, store: LabelStore) -> None:
        self.backend, self.store = backend, store
        self.model: str | None = backend.config.role(self.role).model
        self.description = f"model {self.model} (role {self.role})"

    def label(self, queries: Iterable[str]) -> dict[str, QueryLabel]:
        out: dict[str, QueryLabel] = {}
        down: str | None = None  # why the model is unreachable, once it is
        for query in dict.fromkeys(queries):
            cached = self.store.get(self.name, self.model, query)
            if cached is not None:
                out[query] = cached
            elif down is not None:
                out[query] = QueryLabel(None, f"not asked: {down}")
            else:
                out[query], transport = self._ask(query)
                if transport:
                    down = out[query].error
                else:
                    self.store.put(self.name, self.model, query, out[query])
        return out

    def _ask(self, query: str) -> tuple[QueryLabel, bool]:
        """The label of one query and whether a failure was a transport one."""
        system, user, _ = load_labeller_prompt(self.role).render(query=query)
        messages = [Message.system(system), Message.user(user)]
        result = self.backend.call(self.role, messages, QueryLabellerReply)
        if result.reply is None:
            kind = result.records[-1].error_kind if result.records else None
            return QueryLabel(None, result.error), kind in TRANSPORT_ERRORS
        return QueryLabel(_dimensions(result.reply)), False


def _dimensions(reply: QueryLabellerReply) -> frozenset[str]:
    flags = {"action": reply.action_execution, "spatial": reply.spatial_relation,
             "landmark": reply.landmark_identification}  # fmt: skip
    return frozenset(dim for dim, on in flags.items() if on)
