"""Place memory: a sentence per view direction and a room guess, from the detections.

Without the agent's pose the distance of a detection is judged from its box: the
camera looks down, so the lower a box's bottom edge, the closer the object.
"""

from __future__ import annotations

from collections.abc import Sequence

from navprobe.core.observation import DIRECTIONS, Detection
from navprobe.reasoning.contexts import PlaceContext
from navprobe.reasoning.roles import PlaceMemoryReply
from navprobe.reasoning.scripted.rooms import guess_room, pretty

# (lowest share of the image height the box bottom reaches, rough distance), nearest first
BANDS = ((0.8, "close by"), (0.55, "a few metres away"), (0.0, "farther off"))


def place_memory(ctx: PlaceContext) -> PlaceMemoryReply:
    """One sentence for the place (room guess) and one per direction (objects seen)."""
    heights = [v.shape[0] for v in ctx.views] or [1] * len(DIRECTIONS)
    sentences = [
        _view_sentence([d for d in ctx.detections if d.view == k], heights[k % len(heights)])
        for k in range(len(DIRECTIONS))
    ]
    guess = guess_room(d.category for d in ctx.detections)
    if guess.room is None:
        place = "Unknown room: no room indicator detected."
    else:
        seen = ", ".join(pretty(c) for c in guess.indicators)
        place = f"Probably a {pretty(guess.room)}: {seen} detected."
    return PlaceMemoryReply(place=place, **dict(zip(DIRECTIONS, sentences, strict=True)))


def _view_sentence(detections: Sequence[Detection], height: int) -> str:
    if not detections:
        return "No landmark detected."
    ranked = sorted(detections, key=lambda d: -d.box[3])
    parts = [f"{_article(d.category)} {_band(d.box[3] / height)}" for d in ranked]
    text = ", ".join(parts)
    return f"{text[:1].upper()}{text[1:]}."


def _article(category: str) -> str:
    name = pretty(category)
    return f"{'an' if name[:1] in 'aeiou' else 'a'} {name}"


def _band(bottom: float) -> str:
    return next(words for low, words in BANDS if bottom >= low)
