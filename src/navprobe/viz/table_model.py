"""The table model every report table is built in, independent of the output format,
and `Report`: the tables of one evaluation folder, as the writers and pages get them.

A cell is text, an integer, a plain number (`Num`, e.g. a paper figure) or a statistic
over runs (`Stat`: mean ± sample std, the std shown as "–" for a single run); None is an
empty cell, shown as "–".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

DASH = "–"


@dataclass(frozen=True)
class Num:
    """A plain number printed with `digits` decimals."""

    value: float
    digits: int = 1

    def text(self) -> str:
        return f"{self.value:.{self.digits}f}" if math.isfinite(self.value) else DASH


@dataclass(frozen=True)
class Stat:
    """A mean over runs and its sample std (None for one run)."""

    mean: float
    std: float | None
    digits: int = 1

    def text(self, pm: str = "±") -> str:
        return f"{self.mean_text()} {pm} {self.std_text()}"

    def mean_text(self) -> str:
        return Num(self.mean, self.digits).text()

    def std_text(self) -> str:
        return DASH if self.std is None else Num(self.std, self.digits).text()


Cell = str | int | Num | Stat | None


@dataclass(frozen=True)
class Table:
    """A titled table; `slug` names its CSV file, `note` explains how it was computed.
    `row_names`, when given, is the configuration each row stands for where its first
    cell names it only in part (an ablation), so that a terminal can key it as the
    other tables key that configuration."""

    slug: str
    title: str
    header: list[str]
    rows: list[list[Cell]]
    note: str = ""
    row_names: tuple[str, ...] = ()
    stat_columns: frozenset[int] = field(init=False)

    def __post_init__(self) -> None:
        if self.row_names and len(self.row_names) != len(self.rows):
            raise ValueError(f"table {self.slug}: {len(self.row_names)} row names, "
                             f"{len(self.rows)} rows")  # fmt: skip
        for row in self.rows:
            if len(row) != len(self.header):
                raise ValueError(f"table {self.slug}: row {row} does not match {self.header}")
        stats = {k for row in self.rows for k, c in enumerate(row) if isinstance(c, Stat)}
        object.__setattr__(self, "stat_columns", frozenset(stats))


def cell_text(cell: Cell) -> str:
    """A cell as display text."""
    if cell is None:
        return DASH
    if isinstance(cell, Num | Stat):
        return cell.text()
    return str(cell)


@dataclass(frozen=True)
class Report:
    """The tables of one folder, the warnings met building them, and the labeller used."""

    folder: Path
    tables: list[Table]
    warnings: list[str]
    labeller: str
    metrics: dict = field(default_factory=dict)  # the results tables as data (metrics.json)
