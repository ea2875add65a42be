"""The product of the belief MDP with the objective's DFA (SEMANTICS §7), and the words for how
a run stands.

A product state is ``(b_t, q_t)`` with ``q_t = δ*(q_init, L(b_0) … L(b_t))``: the DFA state
already includes the label of the current belief. The run is won at the first ``t`` with
``q_t`` accepting and lost once ``q_t`` is the rejecting trap; in both cases it stops there.

``Outcome`` is the one vocabulary of a run, wherever it is written (the controller's status,
episodes, ``synth`` and ``solve`` JSON, run folders, tables): ``running`` while in flight, then
``accepted`` (the DFA accepts), ``violated`` (the DFA's trap: the spec can no longer hold),
``stuck`` (no action is available in every state of the belief) or ``timeout`` (the run's step
budget ran out). The product itself only ever reaches the first three; ``stuck`` and
``timeout`` are decided by whoever drives the run. Members are ``str``s, so JSON holds the plain
words and they compare equal to them.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.model import Model
from sciltl.runtime.belief import SparseBelief, _action_index, initial_belief, update
from sciltl.runtime.labeling_eval import CompiledLabeling, action_letter, letter


class Outcome(enum.StrEnum):
    """How a run stands; see the module docstring."""

    RUNNING = "running"
    ACCEPTED = "accepted"
    VIOLATED = "violated"
    STUCK = "stuck"
    TIMEOUT = "timeout"


RUNNING, ACCEPTED, VIOLATED, STUCK, TIMEOUT = (Outcome.RUNNING, Outcome.ACCEPTED,
                                               Outcome.VIOLATED, Outcome.STUCK, Outcome.TIMEOUT)
# How a finished run ended, in the order tables list them.
OUTCOMES = (ACCEPTED, VIOLATED, STUCK, TIMEOUT)
# Words written before the vocabulary was one: episodes said ``success``, the product ``trap``.
LEGACY_OUTCOMES = {"success": ACCEPTED, "trap": VIOLATED}


def outcome_of(word: str) -> Outcome:
    """The ``Outcome`` a written word stands for, legacy words included; ``ValueError`` for any
    other word."""
    legacy = LEGACY_OUTCOMES.get(word)
    if legacy is not None:
        return legacy
    try:
        return Outcome(word)
    except ValueError:
        raise ValueError(f"unknown run outcome {word!r} (expected one of "
                         f"{', '.join(Outcome)})") from None


@dataclass
class ProductState:
    """A product state ``(b_t, q_t)`` with its status and the letter that led to ``q_t``."""

    belief: SparseBelief
    q: int
    status: Outcome  # RUNNING | ACCEPTED | VIOLATED
    letter: int      # L(belief), the letter that led to q


def status_of(dfa: DFA, q: int) -> Outcome:
    """``accepted`` at an accepting state, ``violated`` at the trap, else ``running``."""
    if bool(dfa.accepting[q]):
        return ACCEPTED
    if q == dfa.trap:
        return VIOLATED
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
    # The letter of this step: the new belief's propositions, and did(a) for the action taken.
    m = letter(cl, b) | action_letter(cl, _action_index(model, a))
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
