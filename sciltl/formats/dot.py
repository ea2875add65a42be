"""Drawing DFAs: Graphviz DOT text, SVG/PNG through the ``dot`` program, and a JSON form.

Edges are merged per (source, target) and labelled with a small sum of products over the
proposition names: the prime implicants of the set of letters taking that edge (Quine-McCluskey),
an essential-first greedy cover of them, ``true`` when every letter does.
"""
from __future__ import annotations

import html
from pathlib import Path
from typing import Iterable

import numpy as np

from sciltl.core.dfa import DFA, Cube
from sciltl.errors import SciltlError

FORMATS = ("svg", "png")


# ------------------------------------------------------------------ guards
def prime_implicants(letters: Iterable[int], n_props: int) -> list[Cube]:
    """The prime implicants (as ``(care, value)`` cubes) of the set of letters."""
    full = (1 << n_props) - 1
    level = {(full, m) for m in letters}
    primes: set[Cube] = set()
    while level:
        merged: set[Cube] = set()
        used: set[Cube] = set()
        for care, val in level:
            for b in range(n_props):
                bit = 1 << b
                if care & bit and not val & bit and (care, val | bit) in level:
                    merged.add((care & ~bit, val))
                    used.add((care, val))
                    used.add((care, val | bit))
        primes |= level - used
        level = merged
    return sorted(primes)


def _covers(cube: Cube, m: int) -> bool:
    return m & cube[0] == cube[1]


def guard_cubes(letters: Iterable[int], n_props: int) -> list[Cube]:
    """A small set of cubes whose union is exactly ``letters``: essential primes, then greedily
    the prime covering most of what is left (fewest literals on ties)."""
    todo = set(int(m) for m in letters)
    if len(todo) == 1 << n_props:
        return [(0, 0)]
    primes = prime_implicants(todo, n_props)
    chosen: list[Cube] = []
    for m in sorted(todo):
        cov = [p for p in primes if _covers(p, m)]
        if len(cov) == 1 and cov[0] not in chosen:
            chosen.append(cov[0])
    left = {m for m in todo if not any(_covers(c, m) for c in chosen)}
    while left:
        best = max(primes, key=lambda p: (sum(_covers(p, m) for m in left), -bin(p[0]).count("1")))
        chosen.append(best)
        left = {m for m in left if not _covers(best, m)}
    return sorted(chosen, key=lambda c: (bin(c[0]).count("1"), c))


def cube_text(cube: Cube, props: tuple[str, ...]) -> str:
    """A cube as a conjunction of literals (``true`` for the empty one)."""
    care, val = cube
    lits = [(p if val >> i & 1 else "!" + p) for i, p in enumerate(props) if care >> i & 1]
    return " & ".join(lits) if lits else "true"


def guard_text(letters: Iterable[int], props: tuple[str, ...]) -> str:
    """A readable guard for a set of letter indices, e.g. ``located & !landed | landed``."""
    letters = list(letters)
    if not letters:
        return "false"
    cubes = guard_cubes(letters, len(props))
    return " | ".join(cube_text(c, props) for c in cubes)


def edges(dfa: DFA) -> list[tuple[int, int, list[int]]]:
    """``(source, target, letters)`` per edge, sources and targets in state order."""
    out = []
    for q in range(dfa.n_states):
        row = dfa.delta[q]
        for t in np.unique(row).tolist():
            out.append((q, t, np.nonzero(row == t)[0].tolist()))
    return out


# ------------------------------------------------------------------ DOT
def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _legend_node(legend: dict[str, str], props: tuple[str, ...]) -> str:
    rows = "".join(
        f"<tr><td align=\"left\"><b>{html.escape(p)}</b></td>"
        f"<td align=\"left\">{html.escape(str(legend.get(p, '')))}</td></tr>"
        for p in list(props) + [p for p in legend if p not in props])
    return ('  legend [shape=plaintext, label=<<table border="0" cellborder="1" '
            f'cellspacing="0" cellpadding="4"><tr><td colspan="2"><b>propositions</b></td></tr>'
            f"{rows}</table>>];\n")


def to_dot(dfa: DFA, legend: dict[str, str] | None = None, name: str = "dfa") -> str:
    """Graphviz DOT text: states named by their numbers from the initial one, accepting states
    double-circled, the trap grey and dashed, an invisible node with an arrow into the initial
    state, one edge per (source, target) with a simplified guard, and a legend table mapping
    each proposition to its predicate text (when ``legend`` is given)."""
    lines = [f"digraph {_q(name)} {{",
             "  rankdir=LR;",
             '  node [shape=circle, fontname="Helvetica"];',
             '  edge [fontname="Helvetica", fontsize=11];',
             "  __start [shape=point, style=invis, width=0];",
             f"  __start -> q{dfa.init};"]
    for q in range(dfa.n_states):
        attrs = ["label=" + _q(f"{q}\ntrap" if q == dfa.trap else str(q))]
        if dfa.accepting[q]:
            attrs.append("shape=doublecircle")
        if q == dfa.trap:
            attrs += ['style="dashed,filled"', 'fillcolor="grey92"',
                      'color="grey45"', 'fontcolor="grey35"']
        lines.append(f"  q{q} [{', '.join(attrs)}];")
    for q, t, letters in edges(dfa):
        attrs = [f"label={_q(guard_text(letters, dfa.props))}"]
        if t == dfa.trap:
            attrs += ["style=dashed", 'color="grey45"', 'fontcolor="grey35"']
        lines.append(f"  q{q} -> q{t} [{', '.join(attrs)}];")
    body = "\n".join(lines) + "\n"
    if legend:
        body += _legend_node(legend, dfa.props)
    return body + "}\n"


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
