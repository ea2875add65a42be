"""DFA files: DOT text, SVG/PNG through Graphviz's ``dot`` program, and the JSON document.

The drawing itself (DOT with simplified guards) is ``sciltl.core.drawing``, where a ``DFA``'s
notebook display finds it too; its names are re-exported here.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from sciltl.core.dfa import DFA
from sciltl.core.drawing import (cube_text, edges, guard_cubes, guard_text,  # noqa: F401
                                 prime_implicants, to_dot)
from sciltl.errors import SciltlError

FORMATS = ("svg", "png")


def render(dfa: DFA, path: str | Path, fmt: str = "svg", legend: dict[str, str] | None = None,
           timeout: float | None = None) -> Path:
    """Write the drawing to ``path`` as SVG or PNG (needs Graphviz's ``dot``), within
    ``timeout`` seconds: Graphviz's layout ran over 120 s on a DFA over 8 propositions, so
    ``sciltlc dfa --svg`` gives it the ``--timeout`` the construction had. Nothing is written
    unless the drawing is complete."""
    if fmt not in FORMATS:
        raise SciltlError(f"unknown drawing format {fmt!r} (choose from {', '.join(FORMATS)})")
    exe = shutil.which("dot")
    if exe is None:
        raise SciltlError("drawing the DFA needs Graphviz's `dot` program, which is not on PATH: "
                          "apt-get install graphviz (or write --dot text instead)")
    text = to_dot(dfa, legend)
    try:
        res = subprocess.run([exe, f"-T{fmt}"], input=text.encode("utf-8"), capture_output=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        raise SciltlError(f"Graphviz `dot` did not finish drawing the DFA ({dfa.n_states} states) "
                          f"within {timeout:g} s; raise --timeout, or write --dot text "
                          f"instead") from None
    if res.returncode != 0:
        raise SciltlError(f"Graphviz `dot` failed: {res.stderr.decode(errors='replace').strip()}")
    path = Path(path)
    try:
        path.write_bytes(res.stdout)
    except OSError as e:
        raise SciltlError(f"cannot write {path}: {e.strerror or e}") from None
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
