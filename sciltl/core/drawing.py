"""Drawing DFAs as Graphviz DOT, and as SVG where Graphviz is installed (a notebook shows a
``DFA`` through ``svg``; ``sciltl.formats.dot`` writes the files and the JSON form).

Edges are merged per (source, target) and labelled with a small sum of products over the
proposition names: the prime implicants of the set of letters taking that edge (Quine-McCluskey),
an essential-first greedy cover of them, ``true`` when every letter does.

The functions read any explicit automaton with ``props``, ``delta``, ``init``, ``accepting`` and
``trap`` (a ``sciltl.core.dfa.DFA``); this module imports nothing of ``dfa`` so that ``DFA``'s
rich display can use it.
"""
from __future__ import annotations

import html
import shutil
import subprocess
from typing import Iterable, Protocol

import numpy as np

Cube = tuple[int, int]  # (care mask, value bits), as in sciltl.core.dfa

# Seconds a notebook waits for Graphviz to draw a DFA before it shows the text instead.
DRAW_TIMEOUT = 10.0


class Automaton(Protocol):
    """What drawing reads of a DFA."""

    props: tuple[str, ...]
    delta: np.ndarray
    init: int
    accepting: np.ndarray
    trap: int

    @property
    def n_states(self) -> int: ...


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


def guard_cubes(letters: Iterable[int], n_props: int, dont_care: Iterable[int] = ()
                ) -> list[Cube]:
    """A small set of cubes whose union covers ``letters`` and nothing else but don't-cares:
    essential primes, then greedily the prime covering most of what is left (fewest literals on
    ties)."""
    todo = set(int(m) for m in letters)
    dc = set(int(m) for m in dont_care) - todo
    if len(todo) + len(dc) == 1 << n_props:
        return [(0, 0)]
    primes = prime_implicants(todo | dc, n_props)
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


def guard_text(letters: Iterable[int], props: tuple[str, ...], dont_care: Iterable[int] = ()
               ) -> str:
    """A readable guard for a set of letter indices, e.g. ``located & !landed | landed``
    (simplified using the ``dont_care`` letters, which never occur)."""
    letters = list(letters)
    if not letters:
        return "false"
    cubes = guard_cubes(letters, len(props), dont_care)
    return " | ".join(cube_text(c, props) for c in cubes)


def edges(dfa: Automaton) -> list[tuple[int, int, list[int]]]:
    """``(source, target, letters)`` per edge, sources and targets in state order; letters the
    DFA records as impossible (``dont_care``) are left out, and an edge with no other is not
    drawn."""
    out = []
    dc = set(getattr(dfa, "dont_care", ()))
    for q in range(dfa.n_states):
        row = dfa.delta[q]
        for t in np.unique(row).tolist():
            letters = [m for m in np.nonzero(row == t)[0].tolist() if m not in dc]
            if letters:
                out.append((q, t, letters))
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


def to_dot(dfa: Automaton, legend: dict[str, str] | None = None, name: str = "dfa") -> str:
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
        attrs = [f"label={_q(guard_text(letters, dfa.props, getattr(dfa, 'dont_care', ())))}"]
        if t == dfa.trap:
            attrs += ["style=dashed", 'color="grey45"', 'fontcolor="grey35"']
        lines.append(f"  q{q} -> q{t} [{', '.join(attrs)}];")
    body = "\n".join(lines) + "\n"
    if legend:
        body += _legend_node(legend, dfa.props)
    return body + "}\n"


def svg(dfa: Automaton, legend: dict[str, str] | None = None,
        timeout: float = DRAW_TIMEOUT) -> str | None:
    """The drawing as SVG text, or None when Graphviz's ``dot`` program is missing, fails or
    takes more than ``timeout`` seconds (its layout can take minutes on a wide automaton): a
    notebook then shows the text summary instead of waiting."""
    exe = shutil.which("dot")
    if exe is None:
        return None
    try:
        res = subprocess.run([exe, "-Tsvg"], input=to_dot(dfa, legend).encode("utf-8"),
                             capture_output=True, timeout=timeout)
    except (subprocess.TimeoutExpired, OSError):
        return None
    return res.stdout.decode("utf-8") if res.returncode == 0 else None
