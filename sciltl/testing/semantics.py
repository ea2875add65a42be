"""Reference evaluators of LTL: on infinite lasso traces and on finite (LTLf) traces.

They are deliberately simple (one boolean vector per subformula, fixpoints by iteration) so that
tests can trust them as the meaning against which rewrites and automata are checked. A letter is
the set of proposition names that hold; ``Atom`` leaves are evaluated by a caller-given function.
"""
from __future__ import annotations

from typing import Callable, Sequence

from sciltl.core.ltl import (
    Always, And, Atom, BoundedAlways, BoundedEventually, Const, Eventually, Formula, Iff, Implies,
    Next, Not, Or, Prop, Release, Until, WeakNext, WeakUntil, unknown_node)

Letter = frozenset  # of proposition names


def _leaf(g: Formula, letters: Sequence, atom: Callable | None) -> list[bool]:
    if isinstance(g, Prop):
        return [g.name in a for a in letters]
    if not isinstance(g, Atom):
        raise TypeError(f"not a leaf: {type(g).__name__}")
    if atom is None:
        raise TypeError("an Atom leaf needs an atom evaluator")
    return [bool(atom(g.pred, a)) for a in letters]


def _boolean(g: Formula, a: list[bool], b: list[bool]) -> list[bool] | None:
    """The position-wise connectives, the same on both semantics; None for a temporal one."""
    match g:
        case And():
            return [x and y for x, y in zip(a, b)]
        case Or():
            return [x or y for x, y in zip(a, b)]
        case Implies():
            return [(not x) or y for x, y in zip(a, b)]
        case Iff():
            return [x == y for x, y in zip(a, b)]
    return None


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
        match g:
            case Const():
                return [g.value] * n
            case Prop() | Atom():
                return _leaf(g, letters, atom)
            case Not():
                return [not x for x in ev(g.arg)]
            case Next() | WeakNext():
                a = ev(g.arg)
                return [a[succ[i]] for i in range(n)]
            case Eventually():
                return until([True] * n, ev(g.arg))
            case Always():
                return release([False] * n, ev(g.arg))
            case BoundedEventually() | BoundedAlways():
                # Position i looks at i, succ(i), ..., k steps on: k + 1 positions.
                a = ev(g.arg)
                some = isinstance(g, BoundedEventually)
                sat = a
                for _ in range(g.bound):
                    sat = [(a[i] or sat[succ[i]]) if some else (a[i] and sat[succ[i]])
                           for i in range(n)]
                return sat
            case And() | Or() | Implies() | Iff() | Until() | Release() | WeakUntil():
                a, b = ev(g.left), ev(g.right)
            case _:
                raise unknown_node(g)
        pointwise = _boolean(g, a, b)
        if pointwise is not None:
            return pointwise
        match g:
            case Until():
                return until(a, b)
            case Release():
                return release(a, b)
            case WeakUntil():
                # a W b: a holds until b, or forever (the greatest fixpoint of b | a & X(a W b)).
                sat = [True] * n
                for _ in range(n + 1):
                    sat = [b[i] or (a[i] and sat[succ[i]]) for i in range(n)]
                return sat
        raise unknown_node(g)

    return ev(f)[0]


def eval_finite(f: Formula, trace: Sequence, atom: Callable | None = None) -> bool:
    """Whether the non-empty finite trace satisfies ``f`` under LTLf semantics.

    ``X`` is strong next (false at the last position), ``WX`` weak next (true there);
    ``F[<=k]`` looks at the positions ``i..i+k`` that exist, ``G[<=k]`` needs all of them to
    exist (strong, as ``a & X(a & ...)``)."""
    letters = list(trace)
    n = len(letters)
    if n == 0:
        raise ValueError("LTLf traces are non-empty")

    def ev(g: Formula) -> list[bool]:
        match g:
            case Const():
                return [g.value] * n
            case Prop() | Atom():
                return _leaf(g, letters, atom)
            case Not():
                return [not x for x in ev(g.arg)]
            case Next():
                a = ev(g.arg)
                return [i + 1 < n and a[i + 1] for i in range(n)]
            case WeakNext():
                a = ev(g.arg)
                return [i + 1 >= n or a[i + 1] for i in range(n)]
            case BoundedEventually():
                a = ev(g.arg)
                return [any(a[i:min(n, i + g.bound + 1)]) for i in range(n)]
            case BoundedAlways():
                a = ev(g.arg)
                return [i + g.bound < n and all(a[i:i + g.bound + 1]) for i in range(n)]
            case Eventually() | Always():
                a = ev(g.arg)
                out = [False] * n
                acc = isinstance(g, Always)
                for i in range(n - 1, -1, -1):
                    acc = (a[i] or acc) if isinstance(g, Eventually) else (a[i] and acc)
                    out[i] = acc
                return out
            case And() | Or() | Implies() | Iff() | Until() | Release() | WeakUntil():
                a, b = ev(g.left), ev(g.right)
            case _:
                raise unknown_node(g)
        pointwise = _boolean(g, a, b)
        if pointwise is not None:
            return pointwise
        # The fixpoints, from the last position back: U is the least (false after the end),
        # R and W the greatest (true after the end).
        out = [False] * n
        acc = not isinstance(g, Until)
        for i in range(n - 1, -1, -1):
            match g:
                case Until() | WeakUntil():
                    acc = b[i] or (a[i] and acc)
                case Release():
                    acc = b[i] and (a[i] or acc)
            out[i] = acc
        return out

    return ev(f)[0]
