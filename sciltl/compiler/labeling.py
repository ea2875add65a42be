"""Lower a spec's propositions to the runtime's label arrays (``sciltl.core.labels``).

The abstraction maps each DFA proposition to a belief predicate; here each predicate becomes
atoms over state indices and a boolean expression over those atoms. Atoms shared between
propositions are evaluated once.
"""
from __future__ import annotations

import numpy as np

from sciltl.compiler.abstraction import Abstraction
from sciltl.compiler.check.predicates import (ActionPred, BAnd, BConst, BOr, BTree, ExtAtom,
                                              LinAtom)
from sciltl.core.labels import DEFAULT_EPS, ExtremeAtom, Labeling, LinearAtom, PropExpr


def lower(ab: Abstraction, eps: float = DEFAULT_EPS) -> Labeling:
    """The runtime labeling for an abstraction's propositions, in the DFA's order."""
    atoms: list = []
    index: dict = {}

    def atom_id(a: LinAtom | ExtAtom) -> int:
        if a in index:
            return index[a]
        rt: LinearAtom | ExtremeAtom
        if isinstance(a, LinAtom):
            rt = LinearAtom(np.asarray(a.idx, dtype=np.int64), np.asarray(a.coef, dtype=np.float64),
                            a.op, a.c)
        elif isinstance(a, ExtAtom):
            rt = ExtremeAtom(a.kind, np.asarray(a.idx, dtype=np.int64), a.op, a.c,
                             n_atoms=len(a.idx))
        else:
            raise TypeError(f"not a belief atom: {type(a).__name__}")
        index[a] = len(atoms)
        atoms.append(rt)
        return index[a]

    def expr(t: BTree) -> PropExpr:
        if isinstance(t, (LinAtom, ExtAtom)):
            return ("atom", atom_id(t))
        if isinstance(t, BConst):
            return ("const", t.value)
        if isinstance(t, BAnd):
            return ("and", tuple(expr(x) for x in t.args))
        if isinstance(t, BOr):
            return ("or", tuple(expr(x) for x in t.args))
        raise TypeError(f"not a belief predicate: {type(t).__name__}")

    # A did(...) proposition has no belief part (false from the belief alone); the runtime ORs
    # in its bit when the step took one of its actions.
    props = [("const", False) if isinstance(p, ActionPred) else expr(p.tree) for p in ab.preds]
    did = {i: p.actions for i, p in enumerate(ab.preds) if isinstance(p, ActionPred)}
    return Labeling(atoms, props, list(ab.props), [p.text for p in ab.preds], eps, did)
