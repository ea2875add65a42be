"""Desugaring: the one place where derived operators are defined by the core ones (SEMANTICS §5).

Two rewrites, used by every consumer of formulas:

* ``desugar`` removes ``->``, ``<->`` and ``W`` before NNF; it keeps the bounded operators::

      a -> b   ==  !a | b
      a <-> b  ==  (a & b) | (!a & !b)
      a W b    ==  b R (a | b)          (on infinite and on finite words)

* ``unroll_bounded`` turns ``F[<=k]`` and ``G[<=k]`` into ``X``-chains with *strong* next::

      F[<=k] a  ==  a | X(a | X(... | X a))      (k nexts)
      G[<=k] a  ==  a & X(a & X(... & X a))      (k + 1 positions must exist)

  Every DFA backend (and the Storm bridge) calls it just before translating: the bounded nodes
  stay whole through NNF, the abstraction and the printed NNF.

Both rewrites share subformulas instead of copying them (the argument of ``F[<=k]`` is one object
under all ``k`` levels; both sides of ``<->`` occur twice), and neither recurses, so a bound of
10,000 costs 10,000 nodes and no stack. Consumers of the unrolled formula must be iterative or
memoised too (``sciltl.core.ltl.fold``).
"""
from __future__ import annotations

from sciltl.core.ltl import (
    And, BoundedAlways, BoundedEventually, Formula, Iff, Implies, Next, Not, Or, Release,
    WeakUntil, fold, rebuild)


def desugar(f: Formula, origins: dict[int, Formula] | None = None) -> Formula:
    """``f`` without ``->``, ``<->`` and ``W`` (bounded operators kept).

    ``origins`` (if given) receives ``id(new node) -> the node of f it stands for`` for every node
    the rewrite creates, so later passes can point at what the user wrote. The negations that
    ``->`` and ``<->`` introduce map to the ``->``/``<->`` itself: they are not the user's ``!``
    (NNF tells the two apart by the class of the source). The result keeps ``f`` alive through
    the unchanged subformulas it shares, and the caller must keep ``f`` alive while it uses the
    ids."""

    def mark(new: Formula, src: Formula) -> Formula:
        if origins is not None:
            origins[id(new)] = origins.get(id(src), src)
        return new

    def step(g: Formula, kids: tuple[Formula, ...]) -> Formula:
        span = g.span
        if isinstance(g, Implies):
            a, b = kids
            return mark(Or(mark(Not(a, span=span), g), b, span=span), g)
        if isinstance(g, Iff):
            a, b = kids
            both = mark(And(a, b, span=span), g)
            neither = mark(And(mark(Not(a, span=span), g), mark(Not(b, span=span), g),
                               span=span), g)
            return mark(Or(both, neither, span=span), g)
        if isinstance(g, WeakUntil):
            a, b = kids
            return mark(Release(b, mark(Or(a, b, span=span), g), span=span), g)
        if all(k is c for k, c in zip(kids, g.children())):
            return g
        return mark(rebuild(g, kids), g)

    return fold(f, step)


def unroll_bounded(f: Formula) -> Formula:
    """``f`` with every ``F[<=k]``/``G[<=k]`` written out as ``k`` strong nexts (see above).

    This is the only unrolling of the bounded operators: the DFA backends and the Storm bridge
    call it before they translate. The meaning is the infinite-word one the NNF relies on
    (``!F[<=k] a`` is ``G[<=k] !a``, k + 1 positions without ``a``) read with strong next, which is
    also the LTLf meaning of the same chains."""

    def step(g: Formula, kids: tuple[Formula, ...]) -> Formula:
        if isinstance(g, (BoundedEventually, BoundedAlways)):
            (a,) = kids
            join = Or if isinstance(g, BoundedEventually) else And
            out = a
            for _ in range(g.bound):
                out = join(a, Next(out, span=g.span), span=g.span)
            return out
        if all(k is c for k, c in zip(kids, g.children())):
            return g
        return rebuild(g, kids)

    return fold(f, step)


def desugar_all(f: Formula) -> Formula:
    """What a backend translates: only ``! & | X WX U R F G`` over the leaves remain."""
    return unroll_bounded(desugar(f))


__all__ = ["desugar", "desugar_all", "unroll_bounded"]
