"""Belief predicates: boolean combinations of linear atoms ``p·b ⋈ c`` (SEMANTICS §4).

They are built by the checker against a model's states (``p`` is a vector over them) and kept
in negation-free form: the negation of an atom is an atom, so ``negate`` applies De Morgan all the
way down. Values are immutable and hashable, so equal predicates can share one proposition.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

_FLIP = {">": "<=", ">=": "<", "<": ">=", "<=": ">"}


@dataclass(frozen=True)
class LinAtom:
    """``sum_k coef[k] * b[idx[k]]  op  c`` (sparse; ``idx`` sorted, no zero coefficients)."""

    idx: tuple[int, ...]
    coef: tuple[float, ...]
    op: str
    c: float

    def negate(self) -> "LinAtom":
        return LinAtom(self.idx, self.coef, _FLIP[self.op], self.c)

    @property
    def n_atoms(self) -> int:
        return 1


@dataclass(frozen=True)
class ExtAtom:
    """``max``/``min`` over the states ``idx`` of ``b[s]``, compared with ``c``.

    ``any s: b[s] > c`` is ``max > c``; it stands for one linear atom per state of ``idx``."""

    kind: str              # 'max' | 'min'
    idx: tuple[int, ...]
    op: str
    c: float

    def negate(self) -> "ExtAtom":
        return ExtAtom(self.kind, self.idx, _FLIP[self.op], self.c)

    @property
    def n_atoms(self) -> int:
        return len(self.idx)


@dataclass(frozen=True)
class BConst:
    value: bool

    def negate(self) -> "BConst":
        return BConst(not self.value)

    @property
    def n_atoms(self) -> int:
        return 0


@dataclass(frozen=True)
class BAnd:
    args: tuple["BTree", ...]

    def negate(self) -> "BOr":
        return BOr(tuple(a.negate() for a in self.args))

    @property
    def n_atoms(self) -> int:
        return sum(a.n_atoms for a in self.args)


@dataclass(frozen=True)
class BOr:
    args: tuple["BTree", ...]

    def negate(self) -> "BAnd":
        return BAnd(tuple(a.negate() for a in self.args))

    @property
    def n_atoms(self) -> int:
        return sum(a.n_atoms for a in self.args)


BTree = Union[LinAtom, ExtAtom, BConst, BAnd, BOr]


def band(*args: BTree) -> BTree:
    """Conjunction, flattened, with constants absorbed."""
    out: list[BTree] = []
    for a in args:
        if isinstance(a, BConst):
            if not a.value:
                return BConst(False)
            continue
        out.extend(a.args if isinstance(a, BAnd) else (a,))
    if not out:
        return BConst(True)
    return out[0] if len(out) == 1 else BAnd(tuple(out))


def bor(*args: BTree) -> BTree:
    """Disjunction, flattened, with constants absorbed."""
    out: list[BTree] = []
    for a in args:
        if isinstance(a, BConst):
            if a.value:
                return BConst(True)
            continue
        out.extend(a.args if isinstance(a, BOr) else (a,))
    if not out:
        return BConst(False)
    return out[0] if len(out) == 1 else BOr(tuple(out))


@dataclass(frozen=True)
class BeliefPred:
    """A belief predicate with the text to show for it (a predicate's name, or source text).

    Equality is by ``tree`` only, so ``located`` and the same predicate written inline agree."""

    tree: BTree
    text: str = field(compare=False)

    def negate(self) -> "BeliefPred":
        t = self.text
        neg = t[1:] if t.startswith("!") and _is_simple(t[1:]) else (
            "!" + t if _is_simple(t) else f"!({t})")
        return BeliefPred(self.tree.negate(), neg)

    @property
    def n_atoms(self) -> int:
        return self.tree.n_atoms

    def __str__(self) -> str:
        return self.text


def _is_simple(text: str) -> bool:
    return text.replace("_", "").isalnum() or (text.startswith("(") and text.endswith(")")
                                               and text.count("(") == 1)


def atoms_of(t: BTree) -> list[Union[LinAtom, ExtAtom]]:
    """The atoms of a tree, left to right."""
    if isinstance(t, (LinAtom, ExtAtom)):
        return [t]
    if isinstance(t, (BAnd, BOr)):
        return [a for x in t.args for a in atoms_of(x)]
    if isinstance(t, BConst):
        return []
    raise TypeError(f"not a belief predicate: {type(t).__name__}")


@dataclass(frozen=True)
class ActionPred:
    """``did(a)``: true in the letter of a step that took one of ``actions`` (indices into the
    model's actions), false at step 0, where no action has been taken (SEMANTICS §6).

    It has no ``negate``: ``!did(a)`` is not ``did`` of the other actions (they differ at step
    0), so NNF keeps the negation above it as a literal."""

    actions: tuple[int, ...]
    text: str = field(compare=False)

    @property
    def n_atoms(self) -> int:
        return 0

    def __str__(self) -> str:
        return self.text
