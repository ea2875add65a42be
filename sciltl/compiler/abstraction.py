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
from sciltl.compiler.check.predicates import ActionPred, BConst, BeliefPred, band, bor

# A name the user gave (a predicate, or a def's parameter standing for one) is kept as the
# proposition's name. Both backends accept any string here: MONA sees p<i> (mona._name), the native
# backend indices, Storm its own labels (verify.storm.label_names).
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\([^()]*\))?\Z")   # also a call: found(2)


@dataclass(frozen=True)
class Abstraction:
    formula: ltl.Formula                      # over Prop/Const leaves
    props: tuple[str, ...]                    # in order of first appearance
    preds: tuple[BeliefPred | ActionPred, ...]   # props[i] stands for preds[i]

    def legend(self) -> dict[str, str]:
        """Each proposition with the predicate text it stands for."""
        return {p: q.text for p, q in zip(self.props, self.preds)}


def _belief(f: ltl.Formula) -> BeliefPred:
    """The belief predicate of a temporal-free NNF subformula."""
    match f:
        case ltl.Atom():
            return f.pred
        case ltl.Const():
            return BeliefPred(BConst(f.value), "true" if f.value else "false")
        case ltl.Not():  # only above atoms in NNF
            return _belief(f.arg).negate()
        case ltl.And() | ltl.Or():
            a, b = _belief(f.left), _belief(f.right)
            tree = band(a.tree, b.tree) if isinstance(f, ltl.And) else bor(a.tree, b.tree)
            return BeliefPred(tree, ltl.to_text(f))
        case ltl.Prop():
            raise TypeError(f"already abstracted: proposition {f.name!r}")
    if isinstance(f, ltl.NODES):
        raise TypeError(f"not temporal-free: {type(f).__name__}")
    raise ltl.unknown_node(f)


def _user_names(f: ltl.Formula) -> set[str]:
    """The names of the predicates the formula's atoms were written as (``foundA``, ``!foundA``)."""
    out = set()
    for g in ltl.walk(f):
        if isinstance(g, ltl.Atom):
            t = g.pred.text[1:] if g.pred.text.startswith("!") else g.pred.text
            if _IDENT.match(t):
                out.add(t)
    return out


def _has_action(f: ltl.Formula) -> bool:
    """Whether a ``did(...)`` atom occurs in ``f``."""
    return any(isinstance(g, ltl.Atom) and isinstance(g.pred, ActionPred) for g in ltl.walk(f))


def abstract(nnf: ltl.Formula) -> Abstraction:
    """Replace maximal temporal-free subformulas of an NNF formula by propositions.

    A proposition that is exactly one named predicate (or its negation) is named after it;
    the others are ``p1``, ``p2``, ... by position, skipping every name the user gave, so
    names stay unique and a generated one never reads as a predicate of the spec."""
    props: list[str] = []
    preds: list[BeliefPred | ActionPred] = []
    by_tree: dict = {}
    reserved = _user_names(nnf)
    used: set[str] = set()

    def name_for(pred: BeliefPred | ActionPred) -> str:
        if _IDENT.match(pred.text) and pred.text not in used:
            used.add(pred.text)
            return pred.text
        k = len(props) + 1
        while f"p{k}" in used or f"p{k}" in reserved:
            k += 1
        used.add(f"p{k}")
        return f"p{k}"

    def go(f: ltl.Formula) -> ltl.Formula:
        if isinstance(f, ltl.Atom) and isinstance(f.pred, ActionPred):
            # did(a) is its own proposition: its truth comes from the action, not the belief,
            # so it is never merged into a belief proposition (SEMANTICS §6).
            key = ("did", f.pred.actions)
            if key not in by_tree:
                name = f.pred.text if f.pred.text not in used else name_for(f.pred)
                used.add(name)
                by_tree[key] = name
                props.append(name)
                preds.append(f.pred)
            return ltl.Prop(by_tree[key], span=f.span)
        if ltl.is_temporal_free(f) and not _has_action(f):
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
