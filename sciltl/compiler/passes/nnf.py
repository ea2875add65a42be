"""Negation normal form (SEMANTICS §5): negations are pushed down to the leaves.

``->``, ``<->`` and ``W`` are first rewritten by ``desugar`` (the one definition of each); the
rewrite here then uses the infinite-word dualities (``!X f == X !f``, ``!(f U g) == !f R !g``,
``!F f == G !f``, ``!F[<=k] f == G[<=k] !f``, ...), since sc-iLTL is interpreted on infinite
belief paths. A negated ``Atom`` becomes the atom with the complementary comparison
(``pred.negate()``); a negated ``Prop`` stays a literal ``Not(Prop)``. The bounded operators stay
whole; the backends unroll them.

Every operator the rewrite creates by duality, and the ``R`` that stands for a user's ``W``,
remembers the user's node it came from, so the co-safe check can point at the user's source:
pass ``origins`` to collect ``id(new node) -> source node``.
"""
from __future__ import annotations

from sciltl.core.ltl import (
    Always, And, Atom, BoundedAlways, BoundedEventually, Const, Eventually, Formula, Iff, Implies,
    Next, Not, Or, Prop, Release, Until, WeakNext, WeakUntil, unknown_node, walk)
from sciltl.compiler.passes.desugar import desugar


def _negate_leaf(f: Formula) -> Formula:
    if isinstance(f, Atom) and hasattr(f.pred, "negate"):
        return Atom(f.pred.negate(), span=f.span)
    return Not(f, span=f.span)


def to_nnf(f: Formula, origins: dict[int, Formula] | None = None) -> Formula:
    """The NNF of ``f``; ``origins`` (if given) receives the source node of each dual operator."""
    sources: dict[int, Formula] = {}
    core = desugar(f, sources)
    memo: dict[tuple[int, bool, int], Formula] = {}

    def source(g: Formula) -> Formula:
        """The node of ``f`` that ``g`` (a node of ``core``) stands for."""
        return sources.get(id(g), g)

    def mark(new: Formula, g: Formula) -> Formula:
        if origins is not None:
            origins[id(new)] = source(g)
        return new

    def pos(g: Formula) -> Formula:
        key = (id(g), True, 0)
        r = memo.get(key)
        if r is None:
            r = memo[key] = _pos(g)
        return r

    def neg(g: Formula, by: Not | None) -> Formula:
        """NNF of ``!g``; ``by`` is the user's ``Not`` directly above ``g``, if there is one."""
        key = (id(g), False, 0 if by is None else id(by))
        r = memo.get(key)
        if r is None:
            r = memo[key] = _neg(g, by)
        return r

    def _pos(g: Formula) -> Formula:
        match g:
            case Const() | Prop() | Atom():
                return g
            case Not():
                # A negation that `->`/`<->` introduced is not the user's: no `!` to point at.
                return neg(g.arg, g if isinstance(source(g), Not) else None)
            case And() | Or() | Until():
                return type(g)(pos(g.left), pos(g.right), span=g.span)
            case Release():
                new = Release(pos(g.left), pos(g.right), span=g.span)
                return mark(new, g) if isinstance(source(g), WeakUntil) else new
            case Next() | WeakNext() | Eventually() | Always():
                return type(g)(pos(g.arg), span=g.span)
            case BoundedEventually() | BoundedAlways():
                return type(g)(g.bound, pos(g.arg), span=g.span)
        raise unknown_node(g)

    def _neg(g: Formula, by: Not | None) -> Formula:
        src: Formula = by if by is not None else g
        span = src.span
        match g:
            case Const():
                return Const(not g.value, span=span)
            case Prop() | Atom():
                leaf = _negate_leaf(g)
                if by is None:
                    return leaf
                return Atom(leaf.pred, span=span) if isinstance(leaf, Atom) else Not(g, span=span)
            case Not():
                return pos(g.arg)
            case And():
                return Or(neg(g.left, None), neg(g.right, None), span=span)
            case Or():
                return And(neg(g.left, None), neg(g.right, None), span=span)
            case Next() | WeakNext():
                # On infinite words there is always a next position, so strong and weak next agree.
                return Next(neg(g.arg, None), span=span)
            case Eventually():
                return mark(Always(neg(g.arg, None), span=span), src)
            case Always():
                return mark(Eventually(neg(g.arg, None), span=span), src)
            case Until():
                return mark(Release(neg(g.left, None), neg(g.right, None), span=span), src)
            case Release():
                return mark(Until(neg(g.left, None), neg(g.right, None), span=span), src)
            case BoundedEventually():
                # k + 1 positions without the argument: still decided on a finite prefix.
                return mark(BoundedAlways(g.bound, neg(g.arg, None), span=span), src)
            case BoundedAlways():
                return mark(BoundedEventually(g.bound, neg(g.arg, None), span=span), src)
        raise unknown_node(g)

    return pos(core)


def is_nnf(f: Formula) -> bool:
    """Whether negations occur only directly above leaves and there is no ``->``/``<->``/``W``."""
    ok = True
    for g in walk(f):   # to the end: an unknown node is an error, even after a violation
        if isinstance(g, (Implies, Iff, WeakUntil)):
            ok = False
        elif isinstance(g, Not) and not isinstance(g.arg, (Prop, Atom)):
            ok = False
    return ok
