"""The co-safe fragment check (SEMANTICS §5).

A formula is co-safe iff its NNF uses only ``& | X U F`` (and bounded ``F[<=k]``) above possibly
negated atoms. Each violation is reported at the user's construct that produced it, with one
sentence saying why it is rejected.
"""
from __future__ import annotations

from sciltl.core.ltl import Always, Formula, Not, Release, WeakNext, WeakUntil, to_text, walk
from sciltl.compiler.passes.nnf import to_nnf

_WHY = "its satisfaction can never be seen on a finite prefix, so no finite run proves it"
_NAMES = {Always: "G (always)", Release: "R (release)", WeakUntil: "W (weak until)"}


def cosafe_violations(f: Formula, leaf=None) -> list[tuple[Formula, str]]:
    """The nodes that break the co-safe fragment, each with its message; empty when co-safe.

    The node returned carries the span to point at: the ``G``/``R``/``W`` the user wrote, or the
    negation that turned ``F``/``U`` into one. ``leaf`` prints atom payloads in messages."""
    origins: dict[int, Formula] = {}
    nnf = to_nnf(f, origins)
    out: list[tuple[Formula, str]] = []
    for g in walk(nnf):
        if isinstance(g, WeakNext):
            out.append((g, "weak next `WX` is not part of sc-iLTL: it holds on a path that ends, "
                           "and belief paths never end; write `X`"))
            continue
        if not isinstance(g, (Always, Release, WeakUntil)):
            continue
        name = _NAMES[type(g)]
        src = origins.get(id(g))
        if src is None:
            msg = f"{name} is not co-safe: {_WHY}"
        elif isinstance(src, Not):
            msg = (f"`{to_text(src, leaf)}` is `{to_text(g, leaf)}`, and {name} is not co-safe: "
                   f"{_WHY}")
        else:
            msg = (f"under a negation, `{to_text(src, leaf)}` becomes `{to_text(g, leaf)}`, and "
                   f"{name} is not co-safe: {_WHY}")
        out.append((g, msg))
    return out
