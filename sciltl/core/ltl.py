"""Temporal formulas as plain, immutable data.

One datatype serves every pass: the checker builds it from a spec (leaves are ``Atom``s that hold
belief predicates), desugaring and NNF rewrite it (``sciltl.compiler.passes``), the abstraction
replaces temporal-free parts by ``Prop``s, and the DFA backends read it. Spans never take part in
equality, so rewritten formulas compare by structure. ``NODES`` lists the node classes; every
dispatch over them raises ``unknown_node`` on any other class.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, TypeVar

from sciltl.errors import Span


@dataclass(frozen=True)
class Formula:
    """Base class of temporal formulas; ``span`` is where it was written, if anywhere."""

    # Excluded from equality and repr; keyword-only, so subclasses keep positional fields.
    span: Span | None = field(default=None, compare=False, repr=False, kw_only=True)

    def children(self) -> tuple["Formula", ...]:
        return ()


@dataclass(frozen=True)
class Const(Formula):
    value: bool


@dataclass(frozen=True)
class Prop(Formula):
    """An abstract proposition, named; what the DFA's alphabet is built from."""

    name: str


@dataclass(frozen=True)
class Atom(Formula):
    """A belief predicate (temporal-free): a ``sciltl.compiler.check.predicates`` value."""

    pred: Any


@dataclass(frozen=True)
class Not(Formula):
    arg: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


@dataclass(frozen=True)
class _Binary(Formula):
    left: Formula
    right: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class _Unary(Formula):
    arg: Formula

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
class _Bounded(Formula):
    bound: int
    arg: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.arg,)


class BoundedEventually(_Bounded):
    """``F[<=k] arg``: ``arg`` holds at one of the next ``k + 1`` positions (this one included)."""


class BoundedAlways(_Bounded):
    """``G[<=k] arg``: the next ``k + 1`` positions exist and ``arg`` holds at each of them.

    It is ``!F[<=k] !arg`` on infinite words, where NNF needs it; on a finite trace that ends
    within ``k`` steps it is false (strong next), as the unrolling ``arg & X(arg & X(...))``."""


TEMPORAL = (Next, WeakNext, Until, Release, WeakUntil, Eventually, Always, BoundedEventually,
            BoundedAlways)
_LEAVES = (Const, Prop, Atom)
_ONE_CHILD = (Not, Next, WeakNext, Eventually, Always)
_TWO_CHILDREN = (And, Or, Implies, Iff, Until, Release, WeakUntil)
_BOUNDED_NODES = (BoundedEventually, BoundedAlways)
# Every node class (subclasses count as their class); each dispatch over formula classes handles
# exactly these and raises ``unknown_node`` on anything else.
NODES = _LEAVES + _ONE_CHILD + _TWO_CHILDREN + _BOUNDED_NODES


def unknown_node(f: object) -> TypeError:
    """The error a dispatch over formula classes raises on a class it does not know."""
    return TypeError(f"unknown formula node {type(f).__name__}")


def rebuild(f: Formula, children: tuple[Formula, ...]) -> Formula:
    """The same node with new children (span kept)."""
    if isinstance(f, _LEAVES):
        return f
    if isinstance(f, _ONE_CHILD):
        return type(f)(children[0], span=f.span)
    if isinstance(f, _TWO_CHILDREN):
        return type(f)(children[0], children[1], span=f.span)
    if isinstance(f, _BOUNDED_NODES):
        return type(f)(f.bound, children[0], span=f.span)
    raise unknown_node(f)


def walk(f: Formula) -> Iterator[Formula]:
    """Pre-order traversal (a shared subformula is visited once per occurrence)."""
    stack = [f]
    while stack:
        g = stack.pop()
        if not isinstance(g, NODES):
            raise unknown_node(g)
        yield g
        stack.extend(reversed(g.children()))


R = TypeVar("R")


def fold(f: Formula, fn: Callable[[Formula, tuple[R, ...]], R]) -> R:
    """``fn(node, results of its children)`` bottom-up, without recursion.

    Each distinct node object is visited once, so a formula that shares subformulas (the
    unrolling of ``F[<=k]`` shares its argument across the ``k`` levels) costs its number of
    objects, not of its tree size, and any depth is fine."""
    done: dict[int, R] = {}
    stack: list[tuple[Formula, bool]] = [(f, False)]
    while stack:
        g, ready = stack.pop()
        if id(g) in done:
            continue
        if not isinstance(g, NODES):
            raise unknown_node(g)
        kids = g.children()
        if ready:
            done[id(g)] = fn(g, tuple(done[id(c)] for c in kids))
        else:
            stack.append((g, True))
            stack.extend((c, False) for c in reversed(kids) if id(c) not in done)
    return done[id(f)]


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


# Precedence, loosest first: <-> , -> (right assoc), | , & , U R W (right assoc), then the unary
# ! X WX F G F[<=k] G[<=k].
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
        if isinstance(g, BoundedAlways):
            return f"G[<={g.bound}] " + go(g.arg, 6)
        if type(g) in _UN:
            op = _UN[type(g)]
            inner = go(g.children()[0], 6)
            sep = "" if op == "!" else " "
            return op + sep + inner
        if not isinstance(g, _Binary) or type(g) not in _BIN:
            raise unknown_node(g)
        op, prec = _BIN[type(g)]
        right_assoc = type(g) in (Implies, Until, Release, WeakUntil)
        # Iff is non-associative in our grammar, so both sides bind tighter.
        lp = prec + 1 if (right_assoc or type(g) is Iff) else prec
        rp = prec if (right_assoc and type(g) is not Iff) else prec + 1
        s = f"{go(g.left, lp)} {op} {go(g.right, rp)}"
        return f"({s})" if prec < ctx else s

    return go(f, 0)
