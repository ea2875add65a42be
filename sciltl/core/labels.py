"""Belief labels as plain data: the atoms over a model's states and the propositions over atoms.

The compiler lowers each abstract proposition of a spec into this form against a compiled model;
the runtime evaluates it on beliefs. Nothing here refers to the AST.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

from sciltl.core.model import Model

DEFAULT_EPS = 1e-9


@dataclass
class LinearAtom:
    """``p·b op c`` with ``p`` sparse: ``p[idx[k]] = coef[k]``, zero elsewhere."""

    idx: np.ndarray    # int64
    coef: np.ndarray   # float64
    op: str            # one of > >= < <=
    c: float
    text: str = ""


@dataclass
class ExtremeAtom:
    """``max_{s in idx} b[s] op c`` (kind 'max') or ``min_{s in idx} b[s] op c`` (kind 'min').

    This is how ``any s: b[s] > c`` (a disjunction of one atom per state) stays one evaluation."""

    kind: str          # 'max' or 'min'
    idx: np.ndarray    # int64, the states quantified over
    op: str
    c: float
    text: str = ""
    n_atoms: int = 0   # how many linear atoms it stands for


AtomT = Union[LinearAtom, ExtremeAtom]
# A proposition over atoms: ('atom', i) | ('const', bool) | ('not', e) | ('and', (e, ...))
# | ('or', (e, ...)).
PropExpr = tuple


@dataclass
class Labeling:
    """The propositions of a spec as atoms over a model's states (SEMANTICS §4)."""

    atoms: list[AtomT]
    props: list[PropExpr]          # in the order of the DFA's props
    prop_names: list[str]
    prop_texts: list[str] = field(default_factory=list)
    eps: float = DEFAULT_EPS
    # did(...) propositions: prop index -> the actions (indices) whose step makes it true. Their
    # ``props`` entry is ``('const', False)``: the belief alone never makes them true.
    did: dict[int, tuple[int, ...]] = field(default_factory=dict)

    @property
    def has_did(self) -> bool:
        """Whether some proposition speaks of the action just taken."""
        return bool(self.did)


def atom_text(atom: AtomT, model: Model, shown: int = 6) -> str:
    """An atom as readable text over the model's state names: ``0.6 b[s1] - 0.4 b[s0] > 0``,
    ``max b[16 states] > 0.9``."""
    def name(s: int) -> str:
        row = model.values[s]
        vals = [str(model.domains[v][int(k)]) for v, k in enumerate(row)]
        return vals[0] if len(vals) == 1 else "(" + ", ".join(vals) + ")"
    if isinstance(atom, ExtremeAtom):
        idx = list(np.asarray(atom.idx).tolist())
        inner = ", ".join(name(s) for s in idx) if len(idx) <= shown else f"{len(idx)} states"
        return f"{atom.kind} b[{inner}] {atom.op} {atom.c:g}"
    terms = []
    for s, c in zip(np.asarray(atom.idx).tolist(), np.asarray(atom.coef).tolist()):
        sign = "-" if c < 0 else "+"
        mag = "" if abs(c) == 1 else f"{abs(c):g} "
        terms.append((sign, f"{mag}b[{name(s)}]"))
    if len(terms) > shown:
        return f"p·b over {len(terms)} states {atom.op} {atom.c:g}"
    text = " ".join(f"{sg} {t}" for sg, t in terms).lstrip("+ ")
    if text.startswith("- "):
        text = "-" + text[2:]
    return f"{text} {atom.op} {atom.c:g}"


def holds(op: str, value: float | np.ndarray, c: float,
          eps: float = DEFAULT_EPS) -> bool | np.ndarray:
    """SEMANTICS §4: non-strict comparisons get ``eps`` of slack, strict ones need ``eps`` margin.

    ``value`` may be a number or an array (then the result is a boolean array of its shape);
    this is the one implementation of the rule outside the compiled MCTS kernels. Raises
    ``ValueError`` for an unknown ``op``."""
    if op == ">=":
        return value >= c - eps
    if op == ">":
        return value > c + eps
    if op == "<=":
        return value <= c + eps
    if op == "<":
        return value < c - eps
    raise ValueError(f"unknown comparison {op!r}")
