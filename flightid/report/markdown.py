"""The report as a document (sections of paragraphs, tables, figures, lists) and its markdown form.

The comparison report is built once as a :class:`Document`; :func:`to_markdown` writes it
with the figures as PNG links beside it, :func:`flightid.report.html.to_html` as one
self-contained HTML page.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Figure:
    """A rendered figure: file name (``name.png``), PNG bytes and caption."""

    name: str
    png: bytes
    caption: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


@dataclass
class Section:
    """A titled run of blocks: str (paragraph), Table, Figure, or list[str] (bullets)."""

    title: str
    blocks: list = field(default_factory=list)

    def add(self, block) -> "Section":
        self.blocks.append(block)
        return self


@dataclass
class Document:
    title: str
    intro: list[str] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)

    def section(self, title: str) -> Section:
        s = Section(title)
        self.sections.append(s)
        return s

    def figures(self) -> list[Figure]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, Figure)]


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown_table(table: Table) -> str:
    lines = ["| " + " | ".join(_md_cell(h) for h in table.header) + " |",
             "|" + "|".join(":---" if i == 0 else "---:" for i in range(len(table.header))) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in table.rows]
    out = "\n".join(lines)
    if table.notes:
        out += "\n\n" + "\n".join(f"{n}  " for n in table.notes)
    return out


def to_markdown(doc: Document) -> str:
    parts = [f"# {doc.title}", ""]
    parts += [p + "\n" for p in doc.intro]
    for sec in doc.sections:
        parts += [f"## {sec.title}", ""]
        for b in sec.blocks:
            if isinstance(b, str):
                parts += [b, ""]
            elif isinstance(b, Table):
                parts += [markdown_table(b), ""]
            elif isinstance(b, Figure):
                parts += [f"![{_md_cell(b.caption)}]({b.name})", "", f"*{b.caption}*", ""]
            elif isinstance(b, list):
                parts += [f"- {item}" for item in b] + [""]
    return "\n".join(parts).rstrip() + "\n"
