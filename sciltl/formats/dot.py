"""DFA files: DOT text, SVG/PNG through Graphviz's ``dot`` program, and the JSON document.

The drawing itself (DOT with simplified guards) is ``sciltl.core.drawing``, where a ``DFA``'s
notebook display finds it too; its names are re-exported here.
"""
from __future__ import annotations

from pathlib import Path

from sciltl.core.dfa import DFA
from sciltl.core.drawing import (cube_text, edges, guard_cubes, guard_text,  # noqa: F401
                                 prime_implicants, to_dot)
from sciltl.errors import SciltlError

FORMATS = ("svg", "png")


def render(dfa: DFA, path: str | Path, fmt: str = "svg", legend: dict[str, str] | None = None
           ) -> Path:
    """Write the drawing to ``path`` as SVG or PNG (needs Graphviz's ``dot``)."""
    import graphviz   # lazy: only drawing needs it, and every sciltlc start would pay for it

    if fmt not in FORMATS:
        raise SciltlError(f"unknown drawing format {fmt!r} (choose from {', '.join(FORMATS)})")
    src = graphviz.Source(to_dot(dfa, legend))
    try:
        data = src.pipe(format=fmt)
    except graphviz.ExecutableNotFound:
        raise SciltlError("drawing the DFA needs Graphviz's `dot` program, which is not on PATH: "
                          "apt-get install graphviz (or write --dot text instead)") from None
    except graphviz.CalledProcessError as e:
        raise SciltlError(f"Graphviz `dot` failed: {e.stderr.decode(errors='replace').strip()}"
                          ) from None
    path = Path(path)
    path.write_bytes(data)
    return path


def to_json(dfa: DFA, legend: dict[str, str] | None = None) -> dict:
    """The DFA document of ``sciltlc dfa --json``: ``DFA.to_json()`` (what ``DFA.from_json``
    reads back) with the readable parts beside it: the legend, the states with their roles, and
    one transition per edge with its guard and the letters behind it."""
    doc = dfa.to_json()
    doc["legend"] = {p: str(legend[p]) for p in dfa.props if legend and p in legend}
    doc["states"] = [{"id": q, "initial": q == dfa.init, "accepting": bool(dfa.accepting[q]),
                      "trap": q == dfa.trap} for q in range(dfa.n_states)]
    doc["transitions"] = [{"from": q, "to": t, "guard": guard_text(letters, dfa.props),
                           "letters": letters} for q, t, letters in edges(dfa)]
    return doc
