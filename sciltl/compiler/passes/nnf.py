"""Negation normal form (SEMANTICS §5): negations are pushed down to the leaves.

The rewrite uses the infinite-word dualities (``!X f == X !f``, ``!(f U g) == !f R !g``,
``!F f == G !f``, ...), since sc-iLTL is interpreted on infinite belief paths. A negated ``Atom``
becomes the atom with the complementary comparison (``pred.negate()``); a negated ``Prop`` stays a
literal ``Not(Prop)``. ``->`` and ``<->`` are expanded.

Every operator the rewrite creates by duality remembers where it came from, so the co-safe check
can point at the user's source: pass ``origins`` to collect ``id(new node) -> source node``.
"""
from __future__ import annotations

from sciltl.core.ltl import (
    Always, And, Atom, BoundedEventually, Const, Eventually, Formula, Iff, Implies, Next, Not, Or,
    Prop, Release, Until, WeakNext, WeakUntil)


def _negate_leaf(f: Formula) -> Formula:
    if isinstance(f, Atom) and hasattr(f.pred, "negate"):
        return Atom(f.pred.negate(), span=f.span)
    return Not(f, span=f.span)


def to_nnf(f: Formula, origins: dict[int, Formula] | None = None) -> Formula:
    """The NNF of ``f``; ``origins`` (if given) receives the source node of each dual operator."""

    def mark(new: Formula, source: Formula) -> Formula:
        if origins is not None:
            origins[id(new)] = source
        return new

    def pos(g: Formula) -> Formula:
        if isinstance(g, (Const, Prop, Atom)):
            return g
        if isinstance(g, Not):
            return neg(g.arg, g)
        if isinstance(g, And):
            return And(pos(g.left), pos(g.right), span=g.span)
        if isinstance(g, Or):
            return Or(pos(g.left), pos(g.right), span=g.span)
        if isinstance(g, Implies):
            return Or(neg(g.left, None), pos(g.right), span=g.span)
        if isinstance(g, Iff):
            return Or(And(pos(g.left), pos(g.right), span=g.span),
                      And(neg(g.left, None), neg(g.right, None), span=g.span), span=g.span)
        if isinstance(g, (Next, WeakNext, Eventually, Always)):
            return type(g)(pos(g.arg), span=g.span)
        if isinstance(g, BoundedEventually):
            return BoundedEventually(g.bound, pos(g.arg), span=g.span)
        if isinstance(g, (Until, Release, WeakUntil)):
            return type(g)(pos(g.left), pos(g.right), span=g.span)
        raise TypeError(f"unknown formula node {type(g).__name__}")

    def neg(g: Formula, by: Not | None) -> Formula:
        """NNF of ``!g``; ``by`` is the ``Not`` node directly above ``g``, if the source has one."""
        src: Formula = by if by is not None else g
        span = src.span
        if isinstance(g, Const):
            return Const(not g.value, span=span)
        if isinstance(g, (Prop, Atom)):
            leaf = _negate_leaf(g)
            return leaf if by is None else (Atom(leaf.pred, span=span) if isinstance(leaf, Atom)
                                            else Not(g, span=span))
        if isinstance(g, Not):
            return pos(g.arg)
        if isinstance(g, And):
            return Or(neg(g.left, None), neg(g.right, None), span=span)
        if isinstance(g, Or):
            return And(neg(g.left, None), neg(g.right, None), span=span)
        if isinstance(g, Implies):
            return And(pos(g.left), neg(g.right, None), span=span)
        if isinstance(g, Iff):
            return Or(And(pos(g.left), neg(g.right, None), span=span),
                      And(neg(g.left, None), pos(g.right), span=span), span=span)
        if isinstance(g, (Next, WeakNext)):
            # On infinite words there is always a next position, so strong and weak next agree.
            return Next(neg(g.arg, None), span=span)
        if isinstance(g, Eventually):
            return mark(Always(neg(g.arg, None), span=span), src)
        if isinstance(g, Always):
            return mark(Eventually(neg(g.arg, None), span=span), src)
        if isinstance(g, Until):
            return mark(Release(neg(g.left, None), neg(g.right, None), span=span), src)
        if isinstance(g, Release):
            return mark(Until(neg(g.left, None), neg(g.right, None), span=span), src)
        if isinstance(g, WeakUntil):
            # !(f W g) == !g U (!f & !g)
            ng = neg(g.right, None)
            return mark(Until(ng, And(neg(g.left, None), ng, span=span), span=span), src)
        if isinstance(g, BoundedEventually):
            # !F[<=k] f == !f & X(!f & X(...)): k+1 positions without f, decided on a finite prefix.
            nf = neg(g.arg, None)
            out: Formula = nf
            for _ in range(g.bound):
                out = And(nf, Next(out, span=span), span=span)
            return mark(out, src)
        raise TypeError(f"unknown formula node {type(g).__name__}")

    return pos(f)


def is_nnf(f: Formula) -> bool:
    """Whether negations occur only directly above leaves and there is no ``->``/``<->``."""
    from sciltl.core.ltl import walk

    for g in walk(f):
        if isinstance(g, (Implies, Iff)):
            return False
        if isinstance(g, Not) and not isinstance(g.arg, (Prop, Atom)):
            return False
    return True
