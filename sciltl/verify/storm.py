"""A bridge to Storm (``stormpy``, the optional ``verify`` extra): an outside oracle.

A fully observable POMDP (every observation pins the state down) has point-mass beliefs only,
so each belief predicate becomes a set of states: those ``s`` whose point belief ``δ_s``
satisfies it, computed here with the project's own labeling evaluation (general: any atom, not
only ``P(...) >= 1``). The spec's abstract formula is then ordinary co-safe LTL over those state
labels, and Storm's ``Pmax=? [φ]`` on the MDP must equal ``solve(..., horizon=None)``; for plain
reachability, Storm's bounded ``Pmax=? [F<=k "a"]`` must equal ``solve(..., horizon=k)``.

Storm builds its own automaton from the formula text (``ltl_formula``), so the comparison checks
the DFA construction, the product semantics and the value iteration together. The MDP goes to
Storm through stormpy's sparse-matrix builder (``to_storm``); ``prism_program`` writes the same
MDP as PRISM text, for reading or for the ``storm`` command line.

Only ``import stormpy`` happens lazily, so the rest of this module works without it.
"""
from __future__ import annotations

import re
from typing import Any

import numpy as np

from sciltl.compiler.passes.desugar import desugar_all
from sciltl.core import ltl
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.labeling_eval import CompiledLabeling, compile_labeling, prop_truths
from sciltl.core.labels import Labeling
from sciltl.core.model import Model

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_RESERVED = {"init", "deadlock"}   # labels Storm defines itself


def have_stormpy() -> bool:
    """Whether ``stormpy`` can be imported."""
    try:
        import stormpy  # noqa: F401
    except ImportError:
        return False
    return True


def is_fully_observable(model: Model) -> bool:
    """Every observation that an action can produce identifies the state reached."""
    for a in range(model.n_actions):
        # An observation in two rows (states) of action a's observation table is ambiguous.
        seen = model.O_indices[a][model.O_probs[a] > 0.0]
        if seen.size and np.bincount(seen, minlength=model.n_obs).max() > 1:
            return False
    return True


def point_init(model: Model) -> int:
    """The initial state, when the prior belief is a point; ``SciltlError`` otherwise."""
    nz = np.flatnonzero(model.init > 0.0)
    if nz.size != 1:
        raise SciltlError(f"the initial belief of {model.name} is spread over {nz.size} states; "
                          "the Storm bridge needs a single initial state")
    return int(nz[0])


def label_names(prop_names: list[str]) -> list[str]:
    """Storm label names for the propositions (their own names where Storm allows them)."""
    out = []
    for i, n in enumerate(prop_names):
        out.append(n if _IDENT.match(n) and n not in _RESERVED else f"prop{i}_")
    return out


def point_labels(model: Model, labeling: Labeling | CompiledLabeling) -> np.ndarray:
    """``(S, P)`` bool: proposition ``i`` holds on the point belief of state ``s``."""
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    out = np.zeros((model.n_states, cl.n_props), dtype=bool)
    for s in range(model.n_states):
        out[s] = prop_truths(cl, SparseBelief(np.array([s], np.int64), np.array([1.0])))
    return out


def _check(model: Model) -> np.ndarray:
    """The availability matrix, after checking that the MDP view is faithful."""
    if not is_fully_observable(model):
        raise SciltlError(f"model {model.name} is not fully observable (some observation is "
                          "possible in two states): its beliefs are not states")
    avail = np.ones((model.n_actions, model.n_states), bool) if model.available is None \
        else np.asarray(model.available, bool)
    stuck = np.flatnonzero(~avail.any(axis=0))
    if stuck.size:
        # Our semantics stops a run there (value 0); an MDP would need a deadlock fix that
        # changes what the path reads afterwards, so refuse rather than differ.
        raise SciltlError(f"state {model.state_name(int(stuck[0]))} has no available action")
    return avail


def to_storm(model: Model, labels: np.ndarray, names: list[str]) -> Any:
    """A stormpy sparse MDP: the model's states and available actions, and one state label
    per proposition (``labels[:, i]``, named ``names[i]``); ``init`` is the initial state."""
    from stormpy.datastructures import SparseMatrixBuilder
    from stormpy.models import SparseMdp, SparseModelComponents, StateLabeling

    avail = _check(model)
    s0 = point_init(model)
    # Dimensions forced: otherwise the builder takes the largest column seen, and a state that
    # no transition enters would shrink the matrix below the labeling.
    n_rows = int(avail.sum())
    b = SparseMatrixBuilder(rows=n_rows, columns=model.n_states, entries=0,
                            force_dimensions=True, has_custom_row_grouping=True,
                            row_groups=model.n_states)
    row = 0
    for s in range(model.n_states):
        b.new_row_group(row)
        for a in range(model.n_actions):
            if not avail[a, s]:
                continue
            lo, hi = int(model.T_indptr[a][s]), int(model.T_indptr[a][s + 1])
            succ = np.asarray(model.T_indices[a][lo:hi], dtype=np.int64)
            pr = np.asarray(model.T_probs[a][lo:hi], dtype=np.float64)
            # The builder wants ascending columns, each once.
            u, inv = np.unique(succ, return_inverse=True)
            w = np.bincount(inv.ravel(), weights=pr, minlength=u.size)
            for j, x in zip(u, w):
                if x > 0.0:
                    b.add_next_value(row, int(j), float(x))
            row += 1
    matrix = b.build()
    lab = StateLabeling(model.n_states)
    lab.add_label("init")
    lab.add_label_to_state("init", s0)
    for i, n in enumerate(names):
        lab.add_label(n)
        for s in np.flatnonzero(labels[:, i]).tolist():
            lab.add_label_to_state(n, s)
    return SparseMdp(SparseModelComponents(transition_matrix=matrix, state_labeling=lab))


_STORM_UNARY = {ltl.Not: "!", ltl.Next: "X ", ltl.Eventually: "F "}
_STORM_BINARY = {ltl.And: "&", ltl.Or: "|", ltl.Until: "U"}


def ltl_formula(f: ltl.Formula, names: dict[str, str]) -> str:
    """An abstract (Prop-leaved) co-safe formula in Storm's PRISM-style LTL, fully
    parenthesised (Storm parses ``X "a" & "b"`` as ``X ("a" & "b")``). Bounded operators are not
    allowed inside Storm's LTL formulas, so ``desugar_all`` writes them out as nested ``X`` first
    (and ``->``, ``<->``, ``W`` by the core operators); the text is printed with an explicit
    stack, as the unrolling is as deep as its bound."""
    out: list[str] = []
    stack: list[str | ltl.Formula] = [desugar_all(f)]
    while stack:
        g = stack.pop()
        if isinstance(g, str):
            out.append(g)
            continue
        match g:
            case ltl.Const():
                out.append("true" if g.value else "false")
            case ltl.Prop():
                out.append(f'"{names[g.name]}"')
            case ltl.Not() | ltl.Next() | ltl.Eventually():
                stack += [")", g.arg, _STORM_UNARY[type(g)] + "("]
            case ltl.And() | ltl.Or() | ltl.Until():
                stack += [")", g.right, f") {_STORM_BINARY[type(g)]} (", g.left, "("]
            case ltl.Atom() | ltl.WeakNext() | ltl.Always() | ltl.Release():
                raise SciltlError(f"the Storm bridge takes co-safe formulas over & | X U F "
                                  f"F[<=k] G[<=k] over propositions; got {type(g).__name__}")
            case _:
                raise ltl.unknown_node(g)
    return "".join(out)


def storm_check(mdp: Any, prop: str) -> float:
    """Storm's value of a PCTL/LTL property (e.g. ``Pmax=? [F "a"]``) at the initial state."""
    import stormpy

    props = stormpy.parse_properties(prop)
    r = stormpy.model_checking(mdp, props[0], only_initial_states=True)
    return float(r.get_value(int(mdp.initial_states[0])))


def storm_pmax(model: Model, labeling: Labeling | CompiledLabeling, formula: ltl.Formula,
               prop_names: list[str], bound: int | None = None) -> float:
    """Storm's ``Pmax=? [φ]`` for an abstract formula over ``prop_names`` (the DFA's props,
    in the labeling's order). With ``bound``, ``φ`` must be a single proposition ``a`` and the
    query is the bounded ``Pmax=? [F<=bound "a"]``."""
    labels = point_labels(model, labeling)
    names = label_names(list(prop_names))
    mdp = to_storm(model, labels, names)
    by = dict(zip(prop_names, names))
    if bound is None:
        if isinstance(formula, ltl.Const):   # Storm wants a path formula; the answer is plain
            return 1.0 if formula.value else 0.0
        return storm_check(mdp, f"Pmax=? [{ltl_formula(formula, by)}]")
    if not isinstance(formula, ltl.Prop):
        raise SciltlError("a bounded Storm query takes a single proposition")
    return storm_check(mdp, f'Pmax=? [F<={int(bound)} "{by[formula.name]}"]')


def prism_program(model: Model, labels: np.ndarray, names: list[str]) -> str:
    """The MDP as a PRISM program: one variable ``s`` (the state index), one command per
    available (state, action), and a ``label`` per proposition."""
    avail = _check(model)
    s0 = point_init(model)
    S = model.n_states
    acts = [a if _IDENT.match(a) else f"act{i}" for i, a in enumerate(model.actions)]
    shown = ", ".join(model.state_name(k) for k in range(min(S, 8))) + (", ..." if S > 8 else "")
    lines = ["mdp", "", f"// model {model.name}: state s is {shown}", "module m",
             f"  s : [0..{S - 1}] init {s0};"]
    for s in range(S):
        for a in range(model.n_actions):
            if not avail[a, s]:
                continue
            lo, hi = int(model.T_indptr[a][s]), int(model.T_indptr[a][s + 1])
            succ = np.asarray(model.T_indices[a][lo:hi])
            pr = np.asarray(model.T_probs[a][lo:hi])
            u, inv = np.unique(succ, return_inverse=True)
            w = np.bincount(inv.ravel(), weights=pr, minlength=u.size)
            upd = " + ".join(f"{float(x)!r}:(s'={int(j)})" for j, x in zip(u, w) if x > 0.0)
            lines.append(f"  [{acts[a]}] s={s} -> {upd};")
    lines.append("endmodule")
    lines.append("")
    for i, n in enumerate(names):
        states = np.flatnonzero(labels[:, i])
        expr = " | ".join(f"s={int(k)}" for k in states) if states.size else "false"
        lines.append(f'label "{n}" = {expr};')
    return "\n".join(lines) + "\n"
