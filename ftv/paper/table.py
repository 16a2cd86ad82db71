"""The report's table model: a table is declared as a list of column specs (:class:`Col`:
CSV name, report label, unit, number format, and how a cell is taken from one source row);
:func:`build` is the one builder that turns specs and sources into a :class:`Table`, which
writes its CSV (``name [unit]`` headers) and its Markdown."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ..study.columns import fmt  # one CSV cell syntax for report and study tables
from ..units import header_unit
from .plan import PaperError


@dataclass(frozen=True)
class Col:
    """A table column: CSV name, report label, unit, number format (``s`` = text) and
    ``value(source) -> cell`` (default: ``source[key]`` of a dict source)."""

    key: str
    label: str
    unit: str
    fmt: str = ".3f"
    value: Callable | None = None

    def cell(self, source):
        if self.value is not None:
            return self.value(source)
        if self.key not in source:
            raise PaperError(f"row without {self.key!r}")
        return source[self.key]


@dataclass
class Table:
    """A report table and the CSV behind it. A cell is a number, text, bool or None
    (not available: an infeasible trim's outputs)."""

    slug: str
    title: str
    cols: list[Col]
    rows: list[list] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, values: dict) -> None:
        missing = [c.key for c in self.cols if c.key not in values]
        if missing:
            raise PaperError(f"table {self.slug}: row without {missing}")
        self.rows.append([values[c.key] for c in self.cols])

    def add_source(self, source) -> None:
        try:
            self.rows.append([c.cell(source) for c in self.cols])
        except PaperError as exc:
            raise PaperError(f"table {self.slug}: {exc}") from None

    def write_csv(self, path: Path) -> Path:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            # one syntax in every result file: text and flags without a unit, units as
            # pint writes them (ftv.units.header_unit), flags true/false
            w.writerow([c.key if c.unit == "-" else f"{c.key} [{header_unit(c.unit)}]"
                        for c in self.cols])  # fmt: skip
            for row in self.rows:
                w.writerow([fmt(v) for v in row])
        return path

    def markdown(self) -> list[str]:
        head = "| " + " | ".join(md_text(f"{c.label} [{c.unit}]") for c in self.cols) + " |"
        sep = "|" + "|".join("---" for _ in self.cols) + "|"
        lines = [head, sep]
        for row in self.rows:
            cells = [md_cell(v, c.fmt) for v, c in zip(row, self.cols, strict=True)]
            lines.append("| " + " | ".join(cells) + " |")
        return lines


def build(slug: str, title: str, cols: list[Col], sources: Iterable, notes=()) -> Table:
    """The one table builder: a row per source, a cell per column spec."""
    t = Table(slug, title, list(cols), notes=list(notes))
    for s in sources:
        t.add_source(s)
    return t


def md_cell(v, fmt: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float | int) and fmt != "s":
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        return format(v, fmt)
    return md_text(str(v))


def md_text(text: str) -> str:
    """``text`` as one Markdown table cell: a ``|`` (as in ``|αT|``) escaped, one line."""
    return text.replace("|", "\\|").replace("\n", " ")
