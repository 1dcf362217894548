"""The report's content types: figures, tables and sections as plain data.

Every field is plain text (escaped by the templates with autoescape on) or
one of these types, so a section from anywhere (the findings of `sbc check`,
a user's extension) cannot inject markup. This module holds data only; the
pipeline is `sbc_cli.report.render`.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field

from sbc_cli.errors import SbcError

__all__ = ["ReportError", "ReportFigure", "ReportSection", "ReportTable"]


class ReportError(SbcError):
    """The inputs hold nothing a report can be made of."""


# --------------------------------------------------------------------------- content types


@dataclass
class ReportFigure:
    """One figure of the report: an inline PNG with its caption and alt text."""

    id: str
    number: str
    title: str
    caption: str
    provenance: str
    alt: str
    png: bytes
    width: int
    height: int

    @property
    def data_uri(self) -> str:
        """The PNG as a `data:` URI (the report never links to a file)."""
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass
class ReportTable:
    """A table of text cells; `title` names it in the contents, `numeric` right-aligns."""

    id: str
    title: str
    caption: str
    columns: list[str]
    rows: list[list[str]]
    numeric: list[bool] = field(default_factory=list)
    full: bool = False
    """Show every row (no scrolling box), for tables that must be read in full."""
    verdict_column: int | None = None
    """A column whose cells are verdicts, drawn as coloured badges."""

    def __post_init__(self) -> None:
        if not self.numeric:
            self.numeric = [False] * len(self.columns)


@dataclass
class ReportSection:
    """A section of the report; also the extension point for extra sections.

    Every field is plain text (escaped by the templates) or one of the
    content types above, so an extra section cannot inject markup.

    Attributes:
        id: anchor id (made unique and safe by `render_report`).
        title: heading, also listed in the table of contents.
        paragraphs: text paragraphs.
        items: a bullet list.
        figures: figures, each with caption and alt text.
        tables: tables.
        pre: preformatted text (e.g. the config).
        notes: small print after everything else.
        kind: a CSS hook ("missing", "config", "extra", ...).
        counts: verdict -> number, shown as coloured badges at the top of the report.
    """

    id: str
    title: str
    paragraphs: list[str] = field(default_factory=list)
    items: list[str] = field(default_factory=list)
    figures: list[ReportFigure] = field(default_factory=list)
    tables: list[ReportTable] = field(default_factory=list)
    pre: str | None = None
    notes: list[str] = field(default_factory=list)
    kind: str = ""
    counts: dict[str, int] = field(default_factory=dict)
