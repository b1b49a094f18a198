"""Which code wrote a result: a digest of the running package's source.

`code_digest()` is the sha256 (hex, first `DIGEST_CHARS`) over the relative path and the
bytes of every `.py` and `.md` file of the `navprobe` package (its prompts included), in
path order, computed once per process. Every evaluation result row records it as
`code`, so that an evaluation folder never mixes, unknowingly, episodes played by two
versions of the agent (`eval.runner` refuses to resume across a change).
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

DIGEST_CHARS = 16
_PACKAGE = Path(__file__).resolve().parent


@cache
def code_digest() -> str:
    """The digest of the package source this process runs."""
    return source_digest(_PACKAGE)


def source_digest(folder: Path) -> str:
    """The digest of the `.py` and `.md` files under `folder` (paths relative to it)."""
    digest = hashlib.sha256()
    files = sorted(p for p in folder.rglob("*") if p.suffix in (".py", ".md") and p.is_file())
    for path in files:
        digest.update(path.relative_to(folder).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:DIGEST_CHARS]
