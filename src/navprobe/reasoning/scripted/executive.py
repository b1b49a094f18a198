"""Shared machinery of the scripted executive: what the context shows (`known_of`),
task-state drafts, verification by retrieval, the retrieval of what a judgement needs
and is not shown, and conclusions read from the retrieved records."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from navprobe.memory.index import MemoryIndex
from navprobe.memory.retrieval import EvidenceBatch, RetrievalItem, RetrievalRequest
from navprobe.memory.task_state import (
    AbandonOp,
    AddOp,
    AddPredicateOp,
    CompleteOp,
    OpBase,
    ReopenOp,
    RewriteOp,
    Subgoal,
    TaskState,
    UpdatePredicateOp,
)
from navprobe.reasoning.contexts import ExecutiveContext
from navprobe.reasoning.roles import Conclusion, ExecutiveReply
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.evidence import fact_texts
from navprobe.reasoning.scripted.known import (
    Known,
    add_bev,
    add_records,
    add_views,
    from_index,
)
from navprobe.reasoning.scripted.predicates import Finding
from navprobe.reasoning.scripted.spatial import node_index


def known_of(ctx: ExecutiveContext) -> Known:
    """Memory as this executive round is shown it: the index (and its knowledge), the
    current views, the cumulative BEV of what was inspected in the decision, the
    evidence of the previous round and, in the full_graph ablation, the preload."""
    known = from_index(ctx.index)
    if ctx.preload is not None:
        add_records(known, ctx.preload.facts, ctx.preload.images)
    add_bev(known, ctx.inspected)
    if ctx.evidence is not None:
        add_records(known, ctx.evidence.facts, ctx.evidence.images)
    add_views(known, ctx.current)
    return known


@dataclass
class Draft:
    """Task-state operations applied one by one to a copy, so that every operation sent
    is known to be valid and new ids are known."""

    state: TaskState
    node_id: str
    ops: list[OpBase] = field(default_factory=list)

    @classmethod
    def of(cls, state: TaskState, node_id: str) -> Draft:
        return cls(state.model_copy(deep=True), node_id)

    def apply(self, op: OpBase) -> None:
        result = self.state.apply([op], self.node_id)
        if not result.ok:
            raise ValueError(f"scripted executive built an invalid op: {result.error}")
        self.ops.append(op)

    def add(self, content: str, position: int) -> str:
        """Add a subgoal; its new id."""
        new_id = f"sg{self.state.next_subgoal}"
        self.apply(AddOp(content=content, position=position))
        return new_id

    def rewrite(self, subgoal_id: str, content: str) -> None:
        self.apply(RewriteOp(subgoal_id=subgoal_id, content=content))

    def complete(self, subgoal_id: str, result: str) -> None:
        self.apply(CompleteOp(subgoal_id=subgoal_id, result=result))

    def abandon(self, subgoal_id: str, result: str) -> None:
        self.apply(AbandonOp(subgoal_id=subgoal_id, result=result))

    def reopen(self, subgoal_id: str, position: int) -> None:
        self.apply(ReopenOp(subgoal_id=subgoal_id, position=position))

    def subgoal(self, subgoal_id: str) -> Subgoal:
        return next(s for s in self.state.agenda if s.subgoal_id == subgoal_id)

    def sync(self, subgoal_id: str, findings: Iterable[Finding], hold: set[str]) -> None:
        """Mirror findings as predicates: add the new, update changed statuses; contents
        in `hold` (awaiting verification) stay unconfirmed."""
        for f in findings:
            status = "confirmed" if f.confirmed and f.content not in hold else "unconfirmed"
            existing = {p.content.casefold(): p for p in self.subgoal(subgoal_id).predicates}
            old = existing.get(f.content.casefold())
            if old is None:
                self.apply(AddPredicateOp(subgoal_id=subgoal_id, content=f.content, status=status))
            elif old.status != status:
                op = UpdatePredicateOp(
                    subgoal_id=subgoal_id, predicate_id=old.predicate_id, status=status
                )
                self.apply(op)


@dataclass(frozen=True)
class Verdict:
    """A step judged: its findings, whether all hold, and the retrieval that would verify
    the confirmed ones (then those are held unconfirmed until the evidence is in)."""

    findings: list[Finding]
    request: RetrievalRequest | None
    hold: set[str]

    @property
    def ok(self) -> bool:
        return all(f.confirmed for f in self.findings) and self.request is None


def judge(
    findings: list[Finding],
    probe: Prober,
    query: str,
    partial: bool = False,
    known: frozenset[str] = frozenset(),
    needs: dict[str, tuple[str, ...]] | None = None,
) -> Verdict:
    """Retrieve what the judgement `needs` and was not shown (then every confirmed
    finding waits for it), else verify by retrieval the confirmed findings not `known`
    (already confirmed predicates, case-folded) when all findings hold (any, with
    `partial`)."""
    confirmed = [f for f in findings if f.confirmed]
    fresh = [f for f in confirmed if f.content.casefold() not in known]
    wanted = probe.request_needs(needs or {}, fresh, query)
    if wanted is not None:
        return Verdict(findings, wanted, {f.content for f in fresh})
    complete = len(confirmed) == len(findings)
    request = probe.request(fresh, query) if fresh and (complete or partial) else None
    hold = {f.content for f in fresh if probe.unverified(f)} if request else set()
    return Verdict(findings, request, hold)


def confirmed_predicates(subgoal: Subgoal) -> frozenset[str]:
    """The case-folded contents of a subgoal's confirmed predicates."""
    return frozenset(p.content.casefold() for p in subgoal.predicates if p.status == "confirmed")


@dataclass(frozen=True)
class Prober:
    """Which evidence can still be asked for in this round."""

    index: MemoryIndex
    verified: frozenset[str]  # refs retrieved in this decision
    allowed: bool

    @classmethod
    def of(cls, ctx: ExecutiveContext, cfg: ScriptedConfig, known: Known | None = None) -> Prober:
        """`known`: refs whose facts the index already holds (consolidated) need no
        verification by retrieval."""
        refs = set(ctx.workspace.inspected) | (known.consolidated if known else set())
        refs |= {ref for ref, _ in ctx.evidence.items} if ctx.evidence is not None else set()
        allowed = (
            ctx.can_retrieve
            and not ctx.terminal_check
            and len(ctx.workspace.rounds) < cfg.max_rounds
        )
        return cls(ctx.index, frozenset(refs), allowed)

    def unverified(self, finding: Finding) -> bool:
        return any(self._field(ref, fields) for ref, fields in finding.probes)

    def request(self, findings: Iterable[Finding], query: str) -> RetrievalRequest | None:
        """A request for the preferred available field of every unverified probe."""
        return self._request([p for f in findings for p in f.probes], query)

    def request_needs(self, needs: dict[str, tuple[str, ...]], findings: Iterable[Finding],
                      query: str) -> RetrievalRequest | None:  # fmt: skip
        """A request for what a judgement needs and was not shown (with the fields that
        would verify `findings`), None when nothing needed can be retrieved."""
        wanted = [(ref, fields) for ref, fields in needs.items() if self._field(ref, fields)]
        if not wanted:
            return None
        return self._request([*wanted, *(p for f in findings for p in f.probes)],
                             f"{query}: records not shown yet")  # fmt: skip

    def _request(self, probes, query: str) -> RetrievalRequest | None:
        if not self.allowed:
            return None
        items: dict[str, str] = {}
        for ref, fields in probes:
            name = self._field(ref, fields)
            if name is not None:
                items.setdefault(ref, name)
        if not items:
            return None
        return RetrievalRequest(
            query=query, items=[RetrievalItem(ref=r, fields=[n]) for r, n in items.items()]
        )

    def _field(self, ref: str, fields: tuple[str, ...]) -> str | None:
        entry = self.index.entries.get(ref)
        if entry is None or ref in self.verified or not self.allowed:
            return None
        return next((f for f in fields if f in entry.retrievable()), None)


def conclusion(batch: EvidenceBatch | None, findings: list[Finding]) -> Conclusion | None:
    """What the retrieved records showed, and which findings they settle."""
    if batch is None:
        return None
    refs = [ref for ref, _ in batch.items]
    related = [f for f in findings if set(f.refs) & set(refs)]
    facts = fact_texts(batch) or [f"{', '.join(refs)} retrieved"]
    answer = "; ".join([*facts, *(f.text() for f in related)])
    unknown = "; ".join(f.content for f in related if not f.confirmed) or "nothing"
    return Conclusion(answer=answer, supporting_refs=refs, unknown=unknown)


def effective_start(state: TaskState, subgoal: Subgoal, known: Known) -> str:
    """Where pursuing a subgoal began: its start place, or the latest place where an
    earlier subgoal was resolved, whichever is later."""
    ends = [r.subgoal.completion_node_id for r in state.history]
    places = [n for n in (subgoal.start_node_id, *ends) if n in known.nodes]
    return max(places, key=lambda n: node_index(known, n))


@dataclass
class Log:
    """What one executive round found and did."""

    notes: list[str] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)
    current: str = ""
    pending: list[Finding] = field(default_factory=list)  # not (yet) confirmed
    request: RetrievalRequest | None = None

    def judged(self, label: str, findings: list[Finding], hold: set[str]) -> None:
        self.findings += findings
        self.current = f"{label}: " + "; ".join(f.text() for f in findings)
        self.pending = [f for f in findings if not f.confirmed or f.content in hold]


def assemble(
    ctx: ExecutiveContext,
    log: Log,
    ops: list[OpBase],
    done: bool,
    open_items: list[str],
    fallback: str,
) -> ExecutiveReply:
    """The reply of a round; a terminal check answers done or continue with what is
    missing (the pending findings, other open items, else `fallback`)."""
    terminal = ("done" if done else "continue") if ctx.terminal_check else None
    lacking: list[str] = []
    if terminal == "continue":
        lacking = [f"{f.content}: {f.detail}" for f in log.pending] + open_items or [fallback]
    return ExecutiveReply(
        conclusion=conclusion(ctx.evidence, log.findings),
        assessment=" | ".join(filter(None, [*log.notes, log.current])) or "agenda empty",
        task_ops=ops,
        retrieval=log.request,
        terminal=terminal,
        missing_constraints=lacking,
    )
