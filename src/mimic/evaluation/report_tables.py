"""HTML tables that fit the report page: one named frame per table, never wider than the page.

A table with more columns than the page holds is split into parts of fewer columns, each
repeating the key columns (the row's name), the way :mod:`mimic.terminal` splits a table for the
console; a header wraps at its words and underscores, a number is never wrapped or cut. The
column budget is in characters of the page's table font (``PAGE_CHARS``), measured against a
real browser by tests/evaluation/test_report_layout.py (no table's ``scrollWidth`` above its
frame's).

Used by ``mimic report`` (:mod:`mimic.evaluation.report`) and ``mimic demo``'s page
(:mod:`mimic.end_to_end.html_report`).
"""

from __future__ import annotations

import html
from collections.abc import Callable

import pandas as pd

from mimic.terminal import column_groups

#: Characters of table text one part may hold: a 13 px sans-serif digit is about 7.2 px wide,
#: so 120 characters (with the cells' padding counted as 3 each) fit a 1000 px wide page with
#: room to spare (the pages are at most 1200 px wide; a 1024 px window leaves about 960).
PAGE_CHARS = 120

#: The CSS of a table frame and its tables (both pages include it).
TABLE_CSS = """
figure.table-frame { margin: 0.8em 0 1.4em; padding: 0.4em 0.8em 0.6em; border: 1px solid #ccc;
  border-radius: 4px; max-width: 100%; box-sizing: border-box; overflow-x: auto; }
figure.table-frame figcaption { font-weight: 600; margin-bottom: 0.3em; }
figure.table-frame .part { color: #666; font-size: 0.85em; margin: 0.4em 0 0.1em; }
table.fit { border-collapse: collapse; font-size: 13px; }
table.fit th, table.fit td { border: 1px solid #ddd; padding: 2px 6px; text-align: right; }
table.fit th { background: #f2f2f2; font-weight: 600; vertical-align: bottom; }
table.fit td { white-space: nowrap; }
table.fit td.text { text-align: left; white-space: normal; }
"""


def default_format(v: object) -> str:
    """A cell's text: floats to 4 significant digits, "inf" kept, NaN and None as "–"."""
    if v is None:
        return "–"
    if isinstance(v, float):
        if v != v:  # NaN
            return "–"
        return "inf" if v in (float("inf"), float("-inf")) else f"{v:.4g}"
    return str(v)


def _header_html(name: str) -> str:
    """A header that may wrap at its underscores and spaces, never inside a word."""
    return "_<wbr>".join(html.escape(part) for part in str(name).split("_"))


def _part_html(df: pd.DataFrame, cols: list[int], text: list[list[str]], left: set[int]) -> str:
    head = "".join(f"<th>{_header_html(df.columns[i])}</th>" for i in cols)
    body = []
    for row in text:
        cells = "".join(
            f"<td class='text'>{html.escape(row[i])}</td>"
            if i in left
            else f"<td>{html.escape(row[i])}</td>"
            for i in cols
        )
        body.append(f"<tr>{cells}</tr>")
    return (
        f"<table class='fit'><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    )


def table_frame(
    name: str,
    df: pd.DataFrame,
    key: int = 1,
    fmt: Callable[[object], str] = default_format,
    chars: int = PAGE_CHARS,
) -> str:
    """``df`` as one ``<figure class="table-frame">`` captioned ``name``: one table, or parts of
    fewer columns (the first ``key`` columns in each) when the columns would not fit ``chars``
    characters. Text columns (strings longer than 24 characters) wrap; numbers never do."""
    text = [[fmt(v) for v in row] for row in df.itertuples(index=False, name=None)]
    heads = [str(c).replace("_", " ") for c in df.columns]
    long_text = {i for i in range(len(heads)) if any(len(r[i]) > 24 and " " in r[i] for r in text)}
    # a wrapping text column counts as 30 characters wide (its cells wrap to fit)
    sized = [[("x" * 30 if i in long_text else c) for i, c in enumerate(r)] for r in text]
    groups = column_groups(heads, sized, chars, min(key, len(heads)))
    parts = [f"<figcaption>{html.escape(name)}</figcaption>"]
    for n, cols in enumerate(groups, start=1):
        if len(groups) > 1:
            parts.append(f"<div class='part'>part {n} of {len(groups)}</div>")
        parts.append(_part_html(df, cols, text, long_text))
    return f"<figure class='table-frame' data-name='{html.escape(name)}'>{''.join(parts)}</figure>"
