"""A report as blocks (text, table, figure, a test that could not run), written as Markdown, self-contained
HTML (figures embedded as base64 PNG) and JSON: one source, so the three always carry the same numbers."""

from __future__ import annotations

import base64
import dataclasses
import html
import math
from pathlib import Path

import pandas as pd

TEST_HEADERS = ("test", "groups", "statistic", "df", "p", "p (Holm)", "effect size", "95% CI", "n", "note")


def number(value, digits: int = 6) -> str:
    """A number as the report prints it (``digits`` significant digits); empty for NaN or None."""
    if value is None:
        return ""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(value):
        return ""
    if math.isinf(value):  # an F with no variance within the groups: printed, not a crash of the report
        return "inf" if value > 0 else "-inf"
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.{digits}g}"


@dataclasses.dataclass
class Block:
    kind: str  # "text", "table", "figure", "skip", "warning"
    text: str = ""
    headers: tuple = ()
    rows: list = dataclasses.field(default_factory=list)
    path: Path | None = None


@dataclasses.dataclass
class Section:
    title: str
    blocks: list[Block] = dataclasses.field(default_factory=list)

    def text(self, text: str) -> None:
        self.blocks.append(Block("text", text))

    def table(self, headers, rows) -> None:
        self.blocks.append(Block("table", headers=tuple(headers), rows=[list(map(str, r)) for r in rows]))

    def figure(self, path: Path, caption: str) -> None:
        self.blocks.append(Block("figure", caption, path=Path(path)))

    def skip(self, message: str) -> None:
        self.blocks.append(Block("skip", message))

    def warning(self, message: str) -> None:
        """A box the reader must not miss (people and bots pooled in one analysis)."""
        self.blocks.append(Block("warning", message))

    def tests(self, frame: pd.DataFrame) -> None:
        """The result frame as a table in :data:`TEST_HEADERS` layout."""
        rows = []
        for r in frame.itertuples(index=False):
            effect = (
                f"{number(r.effect_size)} ({r.effect_size_name})"
                if r.effect_size_name and not math.isnan(r.effect_size)
                else ""
            )
            ci = f"[{number(r.ci_low)}, {number(r.ci_high)}]" if not math.isnan(r.ci_low) else ""
            df = number(r.df) + (f", {number(r.df2)}" if not math.isnan(r.df2) else "")
            rows.append(
                [
                    r.test,
                    r.groups,
                    number(r.statistic),
                    df,
                    number(r.p),
                    number(r.p_adjusted),
                    effect,
                    ci,
                    number(r.n),
                    r.note,
                ]
            )
        self.table(TEST_HEADERS, rows)


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(title: str, sections: list[Section], data: str | None = None) -> str:
    """The report as Markdown: ``# title``, then ``data`` (whose data it is, ``participant_kinds.figure_footer``)
    as the first line under it, then the sections."""
    lines = [f"# {title}", ""] + ([data, ""] if data else [])
    for section in sections:
        lines += [f"## {section.title}", ""]
        for block in section.blocks:
            if block.kind == "text":
                lines += [block.text, ""]
            elif block.kind == "skip":
                lines += [f"> **Could not run:** {block.text}", ""]
            elif block.kind == "warning":
                lines += [f"> **Warning:** {block.text}", ""]
            elif block.kind == "figure":
                caption = block.text.replace("*", "\\*")  # a "w*" in the caption must not end its italics
                lines += [f"![{block.path.stem}](figures/{block.path.name})", "", f"*{caption}*", ""]
            elif block.kind == "table":
                lines.append("| " + " | ".join(_md_cell(h) for h in block.headers) + " |")
                lines.append("|" + "---|" * len(block.headers))
                lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in block.rows]
                lines.append("")
    return "\n".join(lines)


_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:.9em}td,th{border:1px solid #bbb;padding:.25em .5em}
th{background:#eee}.skip{background:#fff3cd;border-left:4px solid #e0a800;padding:.5em 1em}
.warning{background:#f8d7da;border:2px solid #c82333;padding:.75em 1em;font-weight:bold}
figure{margin:1em 0}figcaption{font-style:italic;font-size:.9em}img{max-width:100%}"""


def to_html(title: str, sections: list[Section], data: str | None = None) -> str:
    """The report as one self-contained HTML page (figures embedded), ``data`` under the title as in
    :func:`to_markdown`."""
    esc = html.escape
    parts = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title><style>{_STYLE}</style></head><body>"
    ]
    parts.append(f"<h1>{esc(title)}</h1>")
    if data:
        parts.append(f"<p class='data'>{esc(data)}</p>")
    for section in sections:
        parts.append(f"<h2>{esc(section.title)}</h2>")
        for block in section.blocks:
            if block.kind == "text":
                parts.append(f"<p>{esc(block.text)}</p>")
            elif block.kind == "skip":
                parts.append(f"<p class='skip'><b>Could not run:</b> {esc(block.text)}</p>")
            elif block.kind == "warning":
                parts.append(f"<p class='warning'>Warning: {esc(block.text)}</p>")
            elif block.kind == "figure":
                data = base64.b64encode(block.path.read_bytes()).decode("ascii")
                parts.append(
                    f"<figure><img alt='{esc(block.path.stem)}' src='data:image/png;base64,{data}'>"
                    f"<figcaption>{esc(block.text)}</figcaption></figure>"
                )
            elif block.kind == "table":
                head = "".join(f"<th>{esc(h)}</th>" for h in block.headers)
                body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in block.rows)
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
    parts.append("</body></html>")
    return "\n".join(parts)


def json_number(value):
    """A float for JSON (None for NaN or infinity)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def json_count(value):
    """A count or degrees of freedom for JSON: an int when whole (``n``, a t test's ``df``), a float when not
    (Welch's or a corrected df), None for NaN or infinity."""
    value = json_number(value)
    return int(value) if value is not None and value.is_integer() else value


def test_records(section: str, frame: pd.DataFrame) -> list[dict]:
    """The JSON summary's entries of one result frame."""
    return [
        {
            "name": f"{section}: {r.test}: {r.groups}",
            "section": section,
            "test": r.test,
            "groups": r.groups,
            "statistic": json_number(r.statistic),
            "df": json_count(r.df),
            "df2": json_count(r.df2),
            "p": json_number(r.p),
            "p_adjusted": json_number(r.p_adjusted),
            "effect": json_number(r.effect_size),
            "effect_name": r.effect_size_name,
            "ci": [json_number(r.ci_low), json_number(r.ci_high)],
            "n": json_count(r.n),
            "note": r.note,
        }
        for r in frame.itertuples(index=False)
    ]
