"""Readable tables of a study's results: the terminal (rich) and Markdown, from the same cells."""
from __future__ import annotations

import math


def fmt(v, digits: int = 4) -> str:
    """A cell: numbers to ``digits`` significant digits, missing values as '-'."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v)
    try:
        x = float(v)
    except (TypeError, ValueError):
        s = str(v)
        return "-" if s in ("", "<NA>", "nan", "None") else s
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def rich_table(title: str, header: list[str], rows: list[list[str]], right: set | None = None):
    from rich.table import Table
    from rich.text import Text

    # every string as Text: names, labels and messages come from outside and are never read as markup
    right = right if right is not None else set(range(1, len(header)))
    t = Table(title=Text(str(title)), show_header=True, header_style="bold")
    for i, h in enumerate(header):
        t.add_column(Text(str(h)), justify="right" if i in right else "left")
    for r in rows:
        t.add_row(*(Text(str(c)) for c in r))
    return t


def markdown_table(header: list[str], rows: list[list[str]], right: set | None = None) -> str:
    right = right if right is not None else set(range(1, len(header)))
    esc = [[c.replace("|", "\\|") for c in r] for r in [header] + rows]
    lines = ["| " + " | ".join(esc[0]) + " |",
             "|" + "|".join("---:" if i in right else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines) + "\n"


def frame_cells(df, columns: list[str]) -> list[list[str]]:
    out = []
    for _, row in df.iterrows():
        out.append([fmt(row[c].item() if hasattr(row[c], "item") else row[c]) for c in columns])
    return out
