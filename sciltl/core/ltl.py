"""Temporal formulas as plain, immutable data.

One datatype serves every pass: the checker builds it from a spec (leaves are ``Atom``s that hold
belief predicates), NNF rewrites it, the abstraction replaces temporal-free parts by ``Prop``s, and
the DFA backends read it. Spans never take part in equality, so rewritten formulas compare by
structure.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Iterator

from sciltl.errors import Span


@dataclass(frozen=True)
class Formula:
    """Base class of temporal formulas."""

    def children(self) -> tuple["Formula", ...]:
        return ()


def _span() -> Any:
    return field(default=None, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Const(Formula):
    value: bool
    span: Span | None = _span()


@dataclass(frozen=True)
class Prop(Formula):
    """An abstract proposition, named; what the DFA's alphabet is built from."""

    name: str
    span: Span | None = _span()


@dataclass(frozen=True)
class Atom(Formula):
    """A belief predicate (temporal-free); ``pred`` is a ``sciltl.compiler.check.predicates`` value."""

    pred: Any
    span: Span | None = _span()


@dataclass(frozen=True)
class Not(Formula):
    arg: Formula
    span: Span | None = _span()

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


@dataclass(frozen=True)
class _Binary(Formula):
    left: Formula
    right: Formula
    span: Span | None = _span()

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class _Unary(Formula):
    arg: Formula
    span: Span | None = _span()

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


class And(_Binary):
    pass


class Or(_Binary):
    pass


class Implies(_Binary):
    pass


class Iff(_Binary):
    pass


class Until(_Binary):
    pass


class Release(_Binary):
    pass


class WeakUntil(_Binary):
    pass


class Next(_Unary):
    """Strong next: there is a next position and ``arg`` holds there."""


class WeakNext(_Unary):
    """Weak next: if there is a next position, ``arg`` holds there (LTLf only)."""


class Eventually(_Unary):
    pass


class Always(_Unary):
    pass


@dataclass(frozen=True)
class BoundedEventually(Formula):
    """``F[<=k] arg``: ``arg`` holds within ``k`` steps (sugar for nested ``X``/``|``)."""

    bound: int
    arg: Formula
    span: Span | None = _span()

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


TEMPORAL = (Next, WeakNext, Until, Release, WeakUntil, Eventually, Always, BoundedEventually)


def rebuild(f: Formula, children: tuple[Formula, ...]) -> Formula:
    """The same node with new children (span kept)."""
    if isinstance(f, _Binary):
        return type(f)(children[0], children[1], span=f.span)
    if isinstance(f, (Not, _Unary)):
        return type(f)(children[0], span=f.span)
    if isinstance(f, BoundedEventually):
        return BoundedEventually(f.bound, children[0], span=f.span)
    return f


def walk(f: Formula) -> Iterator[Formula]:
    """Pre-order traversal."""
    stack = [f]
    while stack:
        g = stack.pop()
        yield g
        stack.extend(reversed(g.children()))


def is_temporal_free(f: Formula) -> bool:
    return not any(isinstance(g, TEMPORAL) for g in walk(f))


def props(f: Formula) -> list[str]:
    """Proposition names in order of first appearance."""
    seen: dict[str, None] = {}
    for g in walk(f):
        if isinstance(g, Prop):
            seen.setdefault(g.name, None)
    return list(seen)


def conj(*fs: Formula) -> Formula:
    out: Formula | None = None
    for g in fs:
        out = g if out is None else And(out, g)
    return out if out is not None else Const(True)


def disj(*fs: Formula) -> Formula:
    out: Formula | None = None
    for g in fs:
        out = g if out is None else Or(out, g)
    return out if out is not None else Const(False)


# Precedence, loosest first: <-> , -> (right assoc), | , & , U R W (right assoc), unary ! X WX F G F[<=k].
_BIN = {Iff: ("<->", 1), Implies: ("->", 2), Or: ("|", 3), And: ("&", 4),
        Until: ("U", 5), Release: ("R", 5), WeakUntil: ("W", 5)}
_UN = {Not: "!", Next: "X", WeakNext: "WX", Eventually: "F", Always: "G"}


_SIMPLE = re.compile(r"!?[A-Za-z_][A-Za-z0-9_]*")


def to_text(f: Formula, leaf: Any = None) -> str:
    """Print in sciltl spec syntax, with just the parentheses the grammar needs.

    ``leaf`` prints ``Atom`` payloads (default: ``str``)."""

    def go(g: Formula, ctx: int) -> str:
        if isinstance(g, Const):
            return "true" if g.value else "false"
        if isinstance(g, Prop):
            return g.name
        if isinstance(g, Atom):
            s = leaf(g.pred) if leaf else str(g.pred)
            return f"({s})" if ctx > 0 and not _SIMPLE.fullmatch(s) else s
        if isinstance(g, BoundedEventually):
            return f"F[<={g.bound}] " + go(g.arg, 6)
        if type(g) in _UN:
            op = _UN[type(g)]
            inner = go(g.children()[0], 6)
            sep = "" if op == "!" else " "
            return op + sep + inner
        op, prec = _BIN[type(g)]
        right_assoc = type(g) in (Implies, Until, Release, WeakUntil)
        # Iff is non-associative in our grammar, so both sides bind tighter.
        lp = prec + 1 if (right_assoc or type(g) is Iff) else prec
        rp = prec if (right_assoc and type(g) is not Iff) else prec + 1
        s = f"{go(g.left, lp)} {op} {go(g.right, rp)}"
        return f"({s})" if prec < ctx else s

    return go(f, 0)
