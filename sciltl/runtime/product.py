"""The product of the belief MDP with the objective's DFA (SEMANTICS §7).

A product state is ``(b_t, q_t)`` with ``q_t = δ*(q_init, L(b_0) … L(b_t))``: the DFA state
already includes the label of the current belief. The run is won at the first ``t`` with
``q_t`` accepting and lost once ``q_t`` is the rejecting trap; in both cases it stops there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.runtime.belief import SparseBelief, initial_belief, update
from sciltl.runtime.labeling_eval import CompiledLabeling, letter
from sciltl.core.model import Model

RUNNING, ACCEPTED, TRAP = "running", "accepted", "trap"


@dataclass
class ProductState:
    belief: SparseBelief
    q: int
    status: str      # RUNNING | ACCEPTED | TRAP
    letter: int      # L(belief), the letter that led to q


def status_of(dfa: DFA, q: int) -> str:
    if bool(dfa.accepting[q]):
        return ACCEPTED
    if q == dfa.trap:
        return TRAP
    return RUNNING


def check_compatible(model: Model, cl: CompiledLabeling, dfa: DFA) -> None:
    """Shapes of the three parts agree (a mismatch is a bug of whoever built them)."""
    if cl.n_states != model.n_states:
        raise ValueError(f"labeling compiled for {cl.n_states} states, model has {model.n_states}")
    if dfa.delta.shape[1] != 1 << cl.n_props:
        raise ValueError(f"DFA has {dfa.delta.shape[1]} letters, labeling has {cl.n_props} "
                         f"propositions ({1 << cl.n_props} letters)")


def initial_state(model: Model, cl: CompiledLabeling, dfa: DFA) -> ProductState:
    """``(b_0, δ(q_init, L(b_0)))``."""
    b0 = initial_belief(model)
    m = letter(cl, b0)
    q = int(dfa.delta[dfa.init, m])
    return ProductState(b0, q, status_of(dfa, q), m)


def step(model: Model, cl: CompiledLabeling, dfa: DFA, x: ProductState,
         a: int | str, o: int | str) -> ProductState:
    """The product successor after action ``a`` and observation ``o``.

    Raises ``SciltlError`` for an impossible observation (see ``belief.update``) and
    ``ValueError`` when ``x`` has already stopped."""
    if x.status != RUNNING:
        raise ValueError(f"the run has already stopped ({x.status})")
    b = update(model, x.belief, a, o)
    m = letter(cl, b)
    q = int(dfa.delta[x.q, m])
    return ProductState(b, q, status_of(dfa, q), m)


def dfa_distance(dfa: DFA) -> np.ndarray:
    """Letters needed from each DFA state to reach acceptance (``Q+1`` where unreachable)."""
    Q = dfa.n_states
    dist = np.full(Q, Q + 1, dtype=np.int32)
    dist[np.asarray(dfa.accepting, dtype=bool)] = 0
    changed = True
    while changed:   # Bellman-Ford on a graph with at most Q·2^P edges: tiny
        changed = False
        for q in range(Q):
            best = int(dist[dfa.delta[q]].min()) + 1
            if best < dist[q]:
                dist[q] = best
                changed = True
    return dist
