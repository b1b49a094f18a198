"""One decision of an episode page: what the agent saw, asked, concluded and did."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any

from navprobe.core.observation import DIRECTIONS
from navprobe.viz.html.agenda import agenda_diff
from navprobe.viz.html.call_requests import LoggedCalls
from navprobe.viz.html.episode_data import Decision
from navprobe.viz.html.episode_pictures import EpisodePictures
from navprobe.viz.html.markup import Html, el, void
from navprobe.viz.html.tables import rows_table

CALL_COLUMNS = ("role", "model", "attempt", "prompt tokens", "completion tokens", "latency s",
                "cache hit", "finish", "error")  # fmt: skip
TIMES = (("agent_s", "agent"), ("model_s", "model"), ("env_s", "environment"),
         ("total_s", "total"))  # fmt: skip


def key_values(values: Mapping[str, Any]) -> Html:
    """A definition list of a mapping; nested values shown compactly."""
    items = []
    for key, value in values.items():
        items += [el("dt", key), el("dd", _compact(value), class_="reason" if key == "reason"
                                    else None)]  # fmt: skip
    return el("dl", items, class_="kv")


def _compact(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    if isinstance(value, list | tuple):
        return ", ".join(_compact(v) for v in value) or "–"
    if isinstance(value, dict):
        return "; ".join(f"{k}: {_compact(v)}" for k, v in value.items())
    return "–" if value is None else str(value)


def model_calls(calls: list[dict[str, Any]], logged: LoggedCalls | None = None) -> Html:
    """The table of a step's model calls, then what each asked and got back (`logged`)."""
    if not calls:
        return el("p", "no model calls", class_="muted")
    rows = [[c.get("role"), c.get("model"), c.get("attempt"), c.get("prompt_tokens"),
             c.get("completion_tokens"), c.get("latency_s"),
             "yes" if c.get("cache_hit") else "no", c.get("finish_reason"),
             " ".join(str(c[k]) for k in ("error_kind", "error") if c.get(k)) or None]
            for c in calls]  # fmt: skip
    table = el("div", rows_table(CALL_COLUMNS, rows), class_="wide")
    return table + (logged.exchanges(calls) if logged is not None else None)


def _views(d: Decision, pics: EpisodePictures) -> Html:
    """The 4 labelled views, two by two across the page."""
    views = pics.views.get(d.index) or []
    figs = [el("figure", void("img", src=src, alt=f"{DIRECTIONS[k]} view", loading="lazy"),
               el("figcaption", f"{DIRECTIONS[k]} view"))
            for k, src in enumerate(views)]  # fmt: skip
    if not figs:
        return el("p", "the views of this place are not in the record store", class_="muted")
    return el("div", figs, class_="views")


def _bev(d: Decision, pics: EpisodePictures) -> Html | None:
    bev = pics.bevs.get(d.index)
    if bev is None:
        return None
    caption = ("the agent's map at this decision: trail, places (N), labelled candidates, "
               "frontiers (cyan), pose (red)")  # fmt: skip
    return el("figure", void("img", src=bev, alt="map at this decision", loading="lazy"),
              el("figcaption", caption), class_="bev")  # fmt: skip


def _perception(step: dict[str, Any]) -> Html:
    seen = Counter(step.get("detections") or [])
    chips = [el("span", f"{cat} ×{n}" if n > 1 else cat, class_="chip") for cat, n in seen.items()]
    place = (f"place {step.get('node')} again (no move since the Stop that stayed)"
             if step.get("reused_place") else
             f"place {step.get('node')}, floor {step.get('floor', '?')}")  # fmt: skip
    return el("div", el("p", place, class_="muted"),
              el("div", chips or el("span", "no detections", class_="muted")))  # fmt: skip


def _round(k: int, rnd: dict[str, Any], pics: EpisodePictures) -> Html:
    items = [[el("code", ref), ", ".join(map(str, rest[0] if rest else []))]
             for ref, *rest in rnd.get("items") or []]  # fmt: skip
    concl = rnd.get("conclusion") or {}
    return el("div",
              el("div", f"round {k + 1}: ", el("span", rnd.get("query", ""), class_="query")),
              rows_table(("ref", "fields"), items) if items else None,
              el("p", f"{rnd.get('images', 0)} evidence images sent to the executive",
                 class_="muted small"),
              _sent_images(rnd, pics),
              key_values({"conclusion": concl.get("answer"),
                          "supporting refs": concl.get("supporting_refs"),
                          "unknown": concl.get("unknown")}) if concl else
              el("p", "no conclusion recorded", class_="muted"),
              class_="round")  # fmt: skip


def _sent_images(rnd: dict[str, Any], pics: EpisodePictures) -> Html:
    """Per image sent in the round, thumbnails of the records it was drawn from ("map"
    for a BEV drawing)."""
    if "image_ids" not in rnd:
        return el("p", "this trace does not name the records of its images", class_="muted small")
    figs = [el("div", [void("img", src=pics.thumbs[r], alt=f"record {r}", title=r,
                            loading="lazy") for r in ids if r in pics.thumbs]
               or el("span", "map", class_="chip"), class_="thumbs")
            for ids in rnd["image_ids"]]  # fmt: skip
    return el("div", figs, class_="sent")


def _terminal_check(step: dict[str, Any], pics: EpisodePictures) -> Html | None:
    """The terminal check that opened the decision: the objective, the verdict, what was
    missing, and the approach frames it was shown (the views above are the ones it
    judged, taken at the end of the approach)."""
    check = step.get("terminal_check")
    if not check:
        return None
    frames = [void("img", src=pics.thumbs[f], alt=f"approach frame {f}", title=f, loading="lazy")
              for f in check.get("frame_ids", []) if f in pics.thumbs]  # fmt: skip
    return el("div", el("h3", f"terminal check: {check.get('terminal') or 'no answer'}"),
              key_values({"stop objective": check.get("objective"),
                          "missing constraints": check.get("missing_constraints"),
                          "judged on the views of": check.get("node")}),
              el("div", frames, class_="thumbs") if frames else None,
              class_="round")  # fmt: skip


def _working_memory(step: dict[str, Any]) -> Html | None:
    """The decision's working memory, in order (what later calls of the decision read)."""
    entries = step.get("working_memory")
    if not entries:
        return None
    items = [el("li", el("span", e.get("kind", "?"), class_="chip"), " ", e.get("text", ""))
             for e in entries]  # fmt: skip
    return el("div", el("h3", "working memory"), el("ol", items))


def _skills(step: dict[str, Any]) -> Html | None:
    """Every skill choice of the decision, when there was more than one (a Backtrack
    switch, or a choice that found no waypoint)."""
    skills = step.get("skills") or []
    if len(skills) < 2:
        return None
    rows = [[k + 1, s.get("type"), s.get("place"),
             _compact({k: v for k, v in (s.get("arguments") or {}).items()})]
            for k, s in enumerate(skills)]  # fmt: skip
    return rows_table(("choice", "action", "planned from", "arguments"), rows)


def _stair_move(step: dict[str, Any]) -> Html | None:
    """A VerticalMove's climb: direction, base heights (m), actions and outcome."""
    move = step.get("stair_move")
    if not move:
        return None
    text = (f"{move.get('direction')}: base height {_compact(move.get('start_height'))} m → "
            f"{_compact(move.get('end_height'))} m, {move.get('actions')} actions over "
            f"{move.get('moves')} stair moves: {move.get('outcome')}; "
            f"{step.get('stair_candidates', 0)} candidates on the stairs")  # fmt: skip
    return el("div", el("h3", "stair move"), el("p", text))


def _action(d: Decision) -> Html:
    action = d.action
    args = dict(action.get("arguments") or {})
    reason = args.pop("reason", None)
    grounding = [key_values(g) for g in d.step.get("grounding") or []]
    return el("div",
              el("p", el("strong", action.get("type", "no action")), " — ",
                 el("span", reason or "no reason given", class_="reason")),
              key_values(args) if args else None,
              el("h3", "grounding") if grounding else None, grounding,
              el("h3", "outcome"), key_values(d.outcome) if d.outcome else
              el("p", "none recorded", class_="muted"))  # fmt: skip


def decision_panel(d: Decision, total: int, pics: EpisodePictures,
                   logged: LoggedCalls | None = None) -> Html:  # fmt: skip
    """The section of decision `d` of `total`; `logged` the episode's call log."""
    step, k = d.step, d.index
    nav = el(
        "span",
        el("a", "← previous", href=f"#d{k - 1}") if k > 0 else None,
        " ",
        el("a", "next →", href=f"#d{k + 1}") if k + 1 < total else None,
        class_="nav",
    )
    rounds = step.get("retrieval_rounds") or []
    times = {label: step[key] for key, label in TIMES if key in step}
    return el("section",
              el("h2", f"Decision {k} · {step.get('node', '?')} · {d.action.get('type', '?')}",
                 nav),
              _views(d, pics), _terminal_check(step, pics),
              el("div", el("div", _perception(step), el("h3", "assessment"),
                           el("p", step.get("assessment") or "–"), class_="grow"),
                 _bev(d, pics), class_="row"),
              el("h3", "task state"), agenda_diff(step.get("task_state_before"),
                                                  step.get("task_state")),
              el("ul", [el("li", c) for c in step.get("task_changes") or []]),
              el("h3", f"retrieval ({len(rounds)} rounds)"),
              [_round(i, r, pics) for i, r in enumerate(rounds)] or
              el("p", "no retrieval at this decision", class_="muted"),
              el("h3", "EKM operations"),
              el("ul", [el("li", op.get("op") or f"error: {op.get('error')}")
                        for op in step.get("ekm_ops") or []]) if step.get("ekm_ops") else
              el("p", "none", class_="muted"),
              _working_memory(step),
              el("h3", "skill"), _skills(step), _action(d), _stair_move(step),
              el("h3", "model calls"), model_calls(step.get("model_calls") or [], logged),
              el("p", "seconds: ", ", ".join(f"{n} {v:.2f}" for n, v in times.items()),
                 f"; actions used so far {step.get('actions_used', '?')}", class_="muted small"),
              class_="decision card", id=f"d{k}", data_decision=k)  # fmt: skip
