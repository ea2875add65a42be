"""Propositional abstraction (SEMANTICS §6.1): each maximal temporal-free subformula of the NNF
becomes one proposition, so the DFA's alphabet stays small however many atoms a predicate has.

Equal subformulas share a proposition, and so do a subformula and its negation (the second
becomes the negated proposition). The map from each proposition back to its belief predicate is
kept: the runtime evaluates it on beliefs.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from sciltl.core import ltl
from sciltl.compiler.check.predicates import BConst, BeliefPred, band, bor

_IDENT = re.compile(r"[a-z][a-z0-9_]*\Z")


@dataclass(frozen=True)
class Abstraction:
    formula: ltl.Formula                      # over Prop/Const leaves
    props: tuple[str, ...]                    # in order of first appearance
    preds: tuple[BeliefPred, ...]             # props[i] stands for preds[i]

    def legend(self) -> dict[str, str]:
        return {p: q.text for p, q in zip(self.props, self.preds)}


def _belief(f: ltl.Formula) -> BeliefPred:
    """The belief predicate of a temporal-free NNF subformula."""
    if isinstance(f, ltl.Atom):
        return f.pred
    if isinstance(f, ltl.Const):
        return BeliefPred(BConst(f.value), "true" if f.value else "false")
    if isinstance(f, ltl.Not):  # only above atoms in NNF
        return _belief(f.arg).negate()
    if isinstance(f, (ltl.And, ltl.Or)):
        a, b = _belief(f.left), _belief(f.right)
        tree = band(a.tree, b.tree) if isinstance(f, ltl.And) else bor(a.tree, b.tree)
        return BeliefPred(tree, ltl.to_text(f))
    raise TypeError(f"not temporal-free: {type(f).__name__}")


def abstract(nnf: ltl.Formula) -> Abstraction:
    """Replace maximal temporal-free subformulas of an NNF formula by propositions."""
    props: list[str] = []
    preds: list[BeliefPred] = []
    by_tree: dict = {}
    used: set[str] = set()

    def name_for(pred: BeliefPred) -> str:
        base = pred.text if _IDENT.match(pred.text) else None
        if base is not None and base not in used:
            used.add(base)
            return base
        k = len(props) + 1
        while f"p{k}" in used:
            k += 1
        used.add(f"p{k}")
        return f"p{k}"

    def go(f: ltl.Formula) -> ltl.Formula:
        if ltl.is_temporal_free(f):
            pred = _belief(f)
            if isinstance(pred.tree, BConst):
                return ltl.Const(pred.tree.value, span=f.span)
            if pred.tree in by_tree:
                return ltl.Prop(by_tree[pred.tree], span=f.span)
            neg = pred.tree.negate()
            if neg in by_tree:
                return ltl.Not(ltl.Prop(by_tree[neg], span=f.span), span=f.span)
            if pred.text.startswith("!") and _IDENT.match(pred.text[1:]):
                # Name the proposition after the predicate the user wrote, and negate it here.
                pos = BeliefPred(neg, pred.text[1:])
                name = name_for(pos)
                by_tree[neg] = name
                props.append(name)
                preds.append(pos)
                return ltl.Not(ltl.Prop(name, span=f.span), span=f.span)
            name = name_for(pred)
            by_tree[pred.tree] = name
            props.append(name)
            preds.append(pred)
            return ltl.Prop(name, span=f.span)
        return ltl.rebuild(f, tuple(go(c) for c in f.children()))

    out = go(nnf)
    return Abstraction(out, tuple(props), tuple(preds))
