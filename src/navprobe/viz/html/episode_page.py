"""The episode page: summary, maps, timeline and one panel per decision."""

from __future__ import annotations

from pathlib import Path

from navprobe.memory.records_kept import read_kept
from navprobe.viz.html.agenda import agenda_list
from navprobe.viz.html.call_requests import LoggedCalls
from navprobe.viz.html.decision_panel import decision_panel, key_values, model_calls
from navprobe.viz.html.document import document
from navprobe.viz.html.episode_data import RECORDS, Episode
from navprobe.viz.html.episode_pictures import EpisodePictures
from navprobe.viz.html.markup import Html, el, void
from navprobe.viz.html.scripts import DECISION_NAV

METRIC_KEYS = ("success", "spl", "ne", "osr", "ndtw", "sdtw", "dtg", "path_length",
               "decisions", "actions", "ended_by", "error")  # fmt: skip


def _summary(episode: Episode, pics: EpisodePictures, back: str | None) -> Html:
    cfg = episode.config
    reasoner = cfg.get("reasoner") or {}
    agent = cfg.get("agent") or {}
    metrics = {k: episode.metrics[k] for k in METRIC_KEYS if k in episode.metrics}
    about = {"ablation": agent.get("ablation"), "reasoner": reasoner.get("name"),
             "model": reasoner.get("model") if reasoner.get("name") == "openai" else None,
             "configuration": cfg.get("config_hash"), "folder": str(episode.folder)}  # fmt: skip
    return el("header",
              el("p", el("a", "← run report", href=back)) if back else None,
              el("h1", episode.title),
              el("p", episode.goal or "task goal not recorded (no task state)", class_="goal"),
              el("div", el("div", el("h3", "metrics (evaluator)"), key_values(metrics)),
                 el("div", el("h3", "run"), key_values({k: v for k, v in about.items() if v})),
                 el("div", el("h3", "video"), el("a", pics.video, href=pics.video))
                 if pics.video else None, class_="row"),
              el("p", "Keys: ← / → or k / j step through the decisions; the timeline links to "
                 "each one.", class_="muted small"),
              _kept_note(episode),
              class_="card")  # fmt: skip


def _kept_note(episode: Episode) -> Html | None:
    """What the pictures were drawn from when the records were compacted (records_kept)."""
    kept = read_kept(episode.folder / RECORDS) or {}
    if kept.get("mode") != "compact" or kept.get("error"):
        return None
    sent = " (the model's own images are in its call log as sent)" if episode.calls else ""
    text = (f"The views ({kept['view_width']} px wide) and move frames ({kept['frame_width']} "
            f"px) on this page are the compact copies kept after the episode{sent}; "
            "--keep-records all keeps every record as written.")  # fmt: skip
    return el("p", text, class_="muted small")


def _overview(pics: EpisodePictures) -> Html:
    figs = []
    if pics.overview:
        figs.append(el("figure", void("img", src=pics.overview, alt="the agent's final map"),
                       el("figcaption", "the agent's map at the end, rebuilt from its stored "
                          "views: executed trail (blue), places (N), frontiers (cyan), last "
                          "pose (red). Landmarks are not in the trace.")))  # fmt: skip
    if pics.evaluator:
        figs.append(
            el(
                "figure",
                void("img", src=pics.evaluator, alt="evaluator's route"),
                el(
                    "figcaption",
                    "the evaluator's picture (privileged, never shown to "
                    "the agent): reference path (green), executed path (blue), goal",
                ),
            )
        )
    if not figs:
        return el("p", "no map: the episode has no stored views", class_="muted")
    return el("section", el("h2", "Maps"), el("div", figs, class_="row overview"), class_="card")


def _timeline(episode: Episode) -> Html:
    ticks = []
    for d in episode.decisions:
        kind = d.action.get("type", "none")
        rounds = len(d.step.get("retrieval_rounds") or [])
        reason = (d.action.get("arguments") or {}).get("reason", "")
        ticks.append(
            el(
                "a",
                str(d.index),
                el("span", "●" * rounds or "·", class_="rounds"),
                href=f"#d{d.index}",
                class_=f"tick act-{kind}",
                title=f"{d.index}: {kind} — {reason} ({rounds} retrieval rounds)",
            )
        )
    return el("nav", ticks, class_="timeline", aria_label="decisions")


def _initial(episode: Episode, logged: LoggedCalls) -> Html:
    step = episode.initial
    cats = step.get("landmark_categories") or []
    return el("section", el("h2", "Before the first decision"),
              agenda_list(step.get("task_state")),
              el("h3", "landmark categories"),
              el("div", [el("span", c, class_="chip") for c in cats] or "–"),
              el("h3", "model calls"), model_calls(step.get("model_calls") or [], logged),
              class_="card")  # fmt: skip


def episode_page(episode: Episode, pics: EpisodePictures, back: str | None = None,
                 site: Path | None = None) -> str:  # fmt: skip
    """The page of `episode`; `back` links to the run page; `site` is the folder the page
    is written in (the call log's images are linked relative to it; absolute without)."""
    total = len(episode.decisions)
    logged = LoggedCalls(episode.calls, episode.folder / RECORDS, site)
    body = [
        _summary(episode, pics, back),
        _overview(pics),
        _initial(episode, logged),
        el("h2", f"{total} decisions"),
        _timeline(episode),
        [decision_panel(d, total, pics, logged) for d in episode.decisions],
    ]
    return document(f"NavProbe · {episode.title}", Html(el("div", body, id="episode",
                                                           data_decisions=total)),
                    (DECISION_NAV,))  # fmt: skip
