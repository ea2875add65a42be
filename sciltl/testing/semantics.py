"""Reference evaluators of LTL: on infinite lasso traces and on finite (LTLf) traces.

They are deliberately simple (one boolean vector per subformula, fixpoints by iteration) so that
tests can trust them as the meaning against which rewrites and automata are checked. A letter is
the set of proposition names that hold; ``Atom`` leaves are evaluated by a caller-given function.
"""
from __future__ import annotations

from typing import Callable, Sequence

from sciltl.core.ltl import (
    Always, And, Atom, BoundedEventually, Const, Eventually, Formula, Iff, Implies, Next, Not, Or,
    Prop, Release, Until, WeakNext, WeakUntil)

Letter = frozenset  # of proposition names


def _leaf(g: Formula, letters: Sequence, atom: Callable | None) -> list[bool]:
    if isinstance(g, Prop):
        return [g.name in a for a in letters]
    if atom is None:
        raise TypeError("an Atom leaf needs an atom evaluator")
    return [bool(atom(g.pred, a)) for a in letters]


def eval_lasso(f: Formula, prefix: Sequence, loop: Sequence,
               atom: Callable | None = None) -> bool:
    """Whether the infinite word ``prefix · loop^ω`` satisfies ``f`` (LTL, infinite semantics).

    ``loop`` must be non-empty. Strong and weak next coincide on infinite words."""
    if not loop:
        raise ValueError("the loop of a lasso must be non-empty")
    letters = list(prefix) + list(loop)
    n = len(letters)
    succ = [i + 1 for i in range(n - 1)] + [len(prefix)]

    def until(a: list[bool], b: list[bool]) -> list[bool]:
        sat = [False] * n
        for _ in range(n + 1):
            sat = [b[i] or (a[i] and sat[succ[i]]) for i in range(n)]
        return sat

    def release(a: list[bool], b: list[bool]) -> list[bool]:
        sat = [True] * n
        for _ in range(n + 1):
            sat = [b[i] and (a[i] or sat[succ[i]]) for i in range(n)]
        return sat

    def ev(g: Formula) -> list[bool]:
        if isinstance(g, Const):
            return [g.value] * n
        if isinstance(g, (Prop, Atom)):
            return _leaf(g, letters, atom)
        if isinstance(g, Not):
            return [not x for x in ev(g.arg)]
        if isinstance(g, (Next, WeakNext)):
            a = ev(g.arg)
            return [a[succ[i]] for i in range(n)]
        if isinstance(g, Eventually):
            return until([True] * n, ev(g.arg))
        if isinstance(g, Always):
            return release([False] * n, ev(g.arg))
        if isinstance(g, BoundedEventually):
            a = ev(g.arg)
            sat = a
            for _ in range(g.bound):
                sat = [a[i] or sat[succ[i]] for i in range(n)]
            return sat
        a, b = ev(g.left), ev(g.right)
        if isinstance(g, And):
            return [x and y for x, y in zip(a, b)]
        if isinstance(g, Or):
            return [x or y for x, y in zip(a, b)]
        if isinstance(g, Implies):
            return [(not x) or y for x, y in zip(a, b)]
        if isinstance(g, Iff):
            return [x == y for x, y in zip(a, b)]
        if isinstance(g, Until):
            return until(a, b)
        if isinstance(g, Release):
            return release(a, b)
        if isinstance(g, WeakUntil):
            return release(b, [x or y for x, y in zip(a, b)])
        raise TypeError(f"unknown formula node {type(g).__name__}")

    return ev(f)[0]


def eval_finite(f: Formula, trace: Sequence, atom: Callable | None = None) -> bool:
    """Whether the non-empty finite trace satisfies ``f`` under LTLf semantics.

    ``X`` is strong next (false at the last position), ``WX`` weak next (true there)."""
    letters = list(trace)
    n = len(letters)
    if n == 0:
        raise ValueError("LTLf traces are non-empty")

    def ev(g: Formula) -> list[bool]:
        if isinstance(g, Const):
            return [g.value] * n
        if isinstance(g, (Prop, Atom)):
            return _leaf(g, letters, atom)
        if isinstance(g, Not):
            return [not x for x in ev(g.arg)]
        if isinstance(g, Next):
            a = ev(g.arg)
            return [i + 1 < n and a[i + 1] for i in range(n)]
        if isinstance(g, WeakNext):
            a = ev(g.arg)
            return [i + 1 >= n or a[i + 1] for i in range(n)]
        if isinstance(g, (Eventually, Always, BoundedEventually)):
            a = ev(g.arg)
            out = [False] * n
            acc = isinstance(g, Always)
            for i in range(n - 1, -1, -1):
                if isinstance(g, Eventually):
                    acc = a[i] or acc
                elif isinstance(g, Always):
                    acc = a[i] and acc
                else:
                    acc = any(a[i:min(n, i + g.bound + 1)])
                out[i] = acc
            return out
        a, b = ev(g.left), ev(g.right)
        if isinstance(g, And):
            return [x and y for x, y in zip(a, b)]
        if isinstance(g, Or):
            return [x or y for x, y in zip(a, b)]
        if isinstance(g, Implies):
            return [(not x) or y for x, y in zip(a, b)]
        if isinstance(g, Iff):
            return [x == y for x, y in zip(a, b)]
        out = [False] * n
        if isinstance(g, Until):
            acc = False
            for i in range(n - 1, -1, -1):
                acc = b[i] or (a[i] and acc)
                out[i] = acc
        elif isinstance(g, Release):
            acc = True
            for i in range(n - 1, -1, -1):
                acc = b[i] and (a[i] or acc)
                out[i] = acc
        elif isinstance(g, WeakUntil):
            acc = True
            for i in range(n - 1, -1, -1):
                acc = b[i] or (a[i] and acc)
                out[i] = acc
        else:
            raise TypeError(f"unknown formula node {type(g).__name__}")
        return out

    return ev(f)[0]
