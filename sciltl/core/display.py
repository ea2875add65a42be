"""Short summaries of sciltl's objects, as text (``repr``) and as HTML (a notebook's display).

A summary is a title and rows of (label, value); both renderings keep it under ``MAX_LINES``
lines, so that printing a compiled spec, a model or a controller shows what it is, not its arrays.
"""
from __future__ import annotations

import html
from typing import Iterable, Sequence

import numpy as np

MAX_LINES = 20          # a summary never prints more lines than this
MAX_ITEMS = 8           # names listed in one row before "..."
MAX_WIDTH = 100         # characters of one value before it is cut


def names(items: Iterable[object], limit: int = MAX_ITEMS) -> str:
    """``a, b, c, ... (12 in all)``: the first ``limit`` items and the count when cut."""
    seq = [str(x) for x in items]
    if len(seq) <= limit:
        return ", ".join(seq)
    return ", ".join(seq[:limit]) + f", ... ({len(seq)} in all)"


def plural(k: int, word: str) -> str:
    """``1 state``, ``2 states``."""
    return f"{k} {word}{'' if k == 1 else 's'}"


def domain(values: Sequence[object]) -> str:
    """A variable's domain: ``0..3`` for a run of integers, else ``{a, b, ...}``."""
    vals = list(values)
    ints = [int(x) for x in vals if isinstance(x, (int, np.integer)) and not isinstance(x, bool)]
    if vals and len(ints) == len(vals) and ints == list(range(ints[0], ints[0] + len(ints))):
        return f"{ints[0]}..{ints[-1]}"
    return "{" + names(vals) + "}"


def _cut(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= MAX_WIDTH else text[:MAX_WIDTH - 3] + "..."


def _fit(rows: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    rows = list(rows)
    if len(rows) > MAX_LINES - 1:        # one line is the title
        keep = MAX_LINES - 2
        rows = rows[:keep] + [("...", f"{len(rows) - keep} more rows")]
    return rows


def text(title: str, rows: Sequence[tuple[str, str]]) -> str:
    """The summary as aligned text: the title, then one ``label  value`` line per row."""
    rows = _fit(rows)
    w = max((len(k) for k, _ in rows), default=0)
    return "\n".join([title] + [f"  {k.ljust(w)}  {_cut(v)}" for k, v in rows])


def to_html(title: str, rows: Sequence[tuple[str, str]], extra: str = "") -> str:
    """The summary as a small HTML table (``extra``: HTML placed under it, e.g. an SVG)."""
    body = "".join(
        f"<tr><th style=\"text-align:left;padding-right:1em\">{html.escape(k)}</th>"
        f"<td style=\"text-align:left\">{html.escape(_cut(v))}</td></tr>" for k, v in _fit(rows))
    return (f"<div><b>{html.escape(title)}</b><table>{body}</table>{extra}</div>")
