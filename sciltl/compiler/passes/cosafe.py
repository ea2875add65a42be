"""The co-safe fragment check (SEMANTICS §5).

A formula is co-safe iff its NNF uses only ``& | X U F`` (and the bounded ``F[<=k]``, ``G[<=k]``)
above possibly negated atoms. Each violation is reported at the user's construct that produced
it, with one sentence saying why it is rejected.
"""
from __future__ import annotations

from typing import Any, Callable

from sciltl.core.ltl import (
    Always, Formula, Not, Or, Release, WeakNext, WeakUntil, fold, rebuild, to_text, walk)
from sciltl.compiler.passes.nnf import to_nnf

_WHY = "its satisfaction can never be seen on a finite prefix, so no finite run proves it"
_NAMES = {Always: "G (always)", Release: "R (release)"}
_W = "W (weak until)"


def _shown(f: Formula, origins: dict[int, Formula]) -> Formula:
    """``f`` for messages: a ``b R (a | b)`` that stands for the user's ``a W b`` shown as W."""

    def step(g: Formula, kids: tuple[Formula, ...]) -> Formula:
        if isinstance(g, Release) and isinstance(origins.get(id(g)), WeakUntil) \
                and isinstance(kids[1], Or):
            return WeakUntil(kids[1].left, kids[0], span=g.span)
        if all(k is c for k, c in zip(kids, g.children())):
            return g
        return rebuild(g, kids)

    return fold(f, step)


def cosafe_violations(f: Formula, leaf: Callable[[Any], str] | None = None
                      ) -> list[tuple[Formula, str]]:
    """The nodes that break the co-safe fragment, each with its message; empty when co-safe.

    The node returned carries the span to point at: the ``G``/``R``/``W`` the user wrote, or the
    negation that turned ``F``/``U`` into one. ``leaf`` prints atom payloads in messages."""
    origins: dict[int, Formula] = {}
    nnf = to_nnf(f, origins)
    out: list[tuple[Formula, str]] = []
    seen: set[int] = set()
    for g in walk(nnf):
        if id(g) in seen:   # a subformula that NNF shares (both sides of `<->`): report it once
            continue
        seen.add(id(g))
        if isinstance(g, WeakNext):
            out.append((g, "weak next `WX` is not part of sc-iLTL: it holds on a path that ends, "
                           "and belief paths never end; write `X`"))
            continue
        if not isinstance(g, (Always, Release)):
            continue
        src = origins.get(id(g))
        if isinstance(src, WeakUntil) and isinstance(g, Release):
            # The user's own `W`, desugared to `R`: name what they wrote.
            out.append((src, f"{_W} is not co-safe: {_WHY}"))
            continue
        name = _NAMES[type(g)]
        if src is None:
            msg = f"{name} is not co-safe: {_WHY}"
        else:
            shown = to_text(_shown(g, origins), leaf)
            if isinstance(src, Not):
                msg = f"`{to_text(src, leaf)}` is `{shown}`, and {name} is not co-safe: {_WHY}"
            else:
                msg = (f"under a negation, `{to_text(src, leaf)}` becomes `{shown}`, and "
                       f"{name} is not co-safe: {_WHY}")
        out.append((g, msg))
    return out
