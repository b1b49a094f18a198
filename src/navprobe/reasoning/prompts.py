"""Prompt files of the reasoning roles, rendered with named fields.

One Markdown file per role, `prompts/<role>.md`. A line `## system` starts the system
text and a later line `## user` the user template; text before `## system` is a note
for maintainers and is never sent. A role whose calls continue one conversation (the
executive within a decision) has a third part after a line `## round`: the text of each
call's own message, while `## user` opens the conversation. In every part `{name}` (a
lower-case identifier) is a field filled by `Prompt.render`; every other brace is
literal, so JSON examples need no escaping, and field values are inserted as they are
(never expanded again).
`prompt_digest` hashes every prompt file, for the run's configuration hash.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from typing import NamedTuple

from navprobe.reasoning.roles import ROLES

FIELD = re.compile(r"\{([a-z][a-z0-9_]*)\}")
SYSTEM, USER, ROUND = "## system", "## user", "## round"
_FOLDER = files("navprobe.reasoning") / "prompts"


class PromptError(ValueError):
    """A prompt file that cannot be parsed, or a render with the wrong fields."""


class Rendered(NamedTuple):
    """A prompt with its fields filled: system text, user text, round text ("" when the
    prompt has no round part)."""

    system: str
    user: str
    round: str = ""


@dataclass(frozen=True)
class Prompt:
    """The system text, user template and (optional) round template of one role."""

    role: str
    system: str
    user: str
    round: str = ""

    @classmethod
    def parse(cls, role: str, text: str) -> Prompt:
        """Split a prompt file's text at its `## system`, `## user` (and `## round`) lines."""
        lines = [line.rstrip() for line in text.splitlines()]
        if lines.count(SYSTEM) != 1 or lines.count(USER) != 1 or lines.count(ROUND) > 1:
            raise PromptError(f"prompt {role!r}: needs one {SYSTEM!r} and one {USER!r} line "
                              f"(and at most one {ROUND!r})")  # fmt: skip
        start, middle = lines.index(SYSTEM), lines.index(USER)
        end = lines.index(ROUND) if ROUND in lines else len(lines)
        if not start < middle < end:
            raise PromptError(f"prompt {role!r}: {SYSTEM!r}, {USER!r} and {ROUND!r} go in "
                              "that order")  # fmt: skip
        system = "\n".join(lines[start + 1 : middle]).strip()
        user = "\n".join(lines[middle + 1 : end]).strip()
        rnd = "\n".join(lines[end + 1 :]).strip()
        if not system or not user or (end < len(lines) and not rnd):
            raise PromptError(f"prompt {role!r}: its parts must not be empty")
        return cls(role, system, user, rnd)

    @property
    def fields(self) -> frozenset[str]:
        """The names of the fields used in every part."""
        return frozenset(FIELD.findall(self.system + self.user + self.round))

    def render(self, **values: str) -> Rendered:
        """Every part with every field filled; `PromptError` when a field is missing or
        a value is not used by the prompt."""
        missing, unused = self.fields - values.keys(), values.keys() - self.fields
        if missing or unused:
            raise PromptError(
                f"prompt {self.role!r}: missing fields {sorted(missing)}, unused values "
                f"{sorted(unused)}; the prompt's fields are {sorted(self.fields)}"
            )
        return Rendered(*(_fill(t, values) for t in (self.system, self.user, self.round)))


@cache
def load_prompt(role: str) -> Prompt:
    """The prompt of `role`, read once from its file."""
    if role not in ROLES:
        raise PromptError(f"no prompt for role {role!r}; roles: {', '.join(ROLES)}")
    return Prompt.parse(role, (_FOLDER / f"{role}.md").read_text(encoding="utf-8"))


def prompt_digest() -> str:
    """The sha256 (hex) over the names and bytes of every prompt file."""
    digest = hashlib.sha256()
    for path in sorted(_FOLDER.iterdir(), key=lambda p: p.name):
        if path.name.endswith(".md"):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _fill(template: str, values: dict[str, str]) -> str:
    return FIELD.sub(lambda m: values[m.group(1)], template)
