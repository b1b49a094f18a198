"""What each model call asked and got back, from the episode's call log: the request's
messages (text as sent, images as thumbnails linking the stored files) and the raw reply,
collapsed under one `<details>` per attempt."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from navprobe.viz.html.markup import Html, el, void

Line = dict[str, Any]


class LoggedCalls:
    """The call log's `lines` (by id) of an episode whose log sits in `log_folder`; its
    images are linked relative to the page's folder `site` when it is known, else as
    absolute file URLs (the page opens from disk)."""

    def __init__(self, lines: Mapping[int, Line], log_folder: Path,
                 site: Path | None = None) -> None:  # fmt: skip
        self.lines, self.log_folder, self.site = lines, Path(log_folder), site

    def exchanges(self, calls: list[Mapping[str, Any]]) -> Html | None:
        """One collapsed block per call attempt of `calls` the log holds; None when it
        holds none (a scripted run, or a trace written before the log existed)."""
        lines = [self.lines[c["call_id"]] for c in calls if c.get("call_id") in self.lines]
        if not lines:
            return None
        return el("div", [_exchange(line, self) for line in lines])

    def href(self, name: str) -> str:
        """The link to the stored image `name` (relative to the log's folder)."""
        path = self.log_folder / name
        if self.site is not None:
            return Path(os.path.relpath(path, self.site)).as_posix()
        return path.resolve().as_uri()


def _exchange(line: Line, links: LoggedCalls) -> Html:
    messages = line.get("messages") or []
    images = sum("image" in p for m in messages for p in m.get("parts") or [])
    summary = (f"call {line.get('id')} · {line.get('role')} attempt {line.get('attempt')}: "
               f"request ({len(messages)} messages, {images} images) and raw reply")  # fmt: skip
    return el("details",
              el("summary", summary),
              [_message(m, links) for m in messages],
              el("h3", "raw reply"), _reply(line),
              class_="round")  # fmt: skip


def _message(message: Mapping[str, Any], links: LoggedCalls) -> Html:
    """A message's parts in order: text as preformatted blocks, runs of images as
    thumbnails."""
    body: list[Html] = []
    thumbs: list[Html] = []
    for part in message.get("parts") or []:
        if "image" in part:
            href = links.href(part["image"])
            size = f"{part.get('width')}×{part.get('height')}"
            thumbs.append(el("a", void("img", src=href, alt=part["image"], title=size,
                                       loading="lazy"), href=href))  # fmt: skip
            continue
        if thumbs:
            body.append(el("div", thumbs, class_="thumbs"))
            thumbs = []
        body.append(el("div", el("pre", part.get("text", "")), class_="wide"))
    if thumbs:
        body.append(el("div", thumbs, class_="thumbs"))
    return el("div", el("h3", message.get("role", "?")), body)


def _reply(line: Line) -> Html:
    reply = line.get("reply")
    if reply is None:
        error = " ".join(str(line[k]) for k in ("error_kind", "error") if line.get(k))
        return el("p", f"no reply: {error or 'nothing came back'}", class_="muted")
    text = reply.get("text")
    note = [f"finish reason {reply.get('finish_reason')}"]
    if reply.get("refusal"):
        note.append(f"refusal: {reply['refusal']}")
    if line.get("error_kind"):
        note.append(f"rejected ({line['error_kind']}): {line.get('error')}")
    return el("div",
              el("div", el("pre", text), class_="wide") if text is not None else
              el("p", "no text content", class_="muted"),
              el("p", "; ".join(note), class_="muted small"))  # fmt: skip
