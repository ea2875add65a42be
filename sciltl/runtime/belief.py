"""Exact belief updates (SEMANTICS §3), on the belief's support.

A belief is held as its support: the states with positive probability and their probabilities.
Every operation here costs in proportion to the support and its successors, never to the number
of states, so a 65,536-state model whose belief lives on 256 states costs like 256 states.
These are the numpy versions used by the online controller and by tests; the MCTS engine has its
own compiled copy (``sciltl.runtime.mcts.engine``) that tests check against this one and against the
dense reference ``update_dense``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sciltl.errors import SciltlError
from sciltl.core.model import Model


@dataclass
class SparseBelief:
    """A distribution over states as its support: ``p[k]`` is the probability of ``idx[k]``."""

    idx: np.ndarray   # int64, distinct states, ascending
    p: np.ndarray     # float64, > 0, sums to 1

    @classmethod
    def from_dense(cls, b: np.ndarray) -> "SparseBelief":
        b = np.asarray(b, dtype=np.float64)
        idx = np.flatnonzero(b > 0.0)
        return cls(idx.astype(np.int64), b[idx].copy())

    def to_dense(self, n_states: int) -> np.ndarray:
        out = np.zeros(n_states, dtype=np.float64)
        out[self.idx] = self.p
        return out

    @property
    def support_size(self) -> int:
        return int(self.idx.shape[0])

    def max_prob(self) -> float:
        """``‖b‖∞``."""
        return float(self.p.max()) if self.p.size else 0.0

    def prob(self, s: int) -> float:
        k = np.searchsorted(self.idx, s)
        return float(self.p[k]) if k < self.idx.size and self.idx[k] == s else 0.0


def initial_belief(model: Model) -> SparseBelief:
    """``b_0 = s_init``."""
    return SparseBelief.from_dense(model.init)


def _obs_index(model: Model, o: int | str) -> int:
    if isinstance(o, str):
        try:
            return model.observations.index(o)
        except ValueError:
            raise SciltlError(f"unknown observation {o!r}; the model's observations are "
                              f"{', '.join(model.observations)}") from None
    if not 0 <= int(o) < model.n_obs:
        raise SciltlError(f"observation index {o} out of range (the model has {model.n_obs})")
    return int(o)


def _action_index(model: Model, a: int | str) -> int:
    if isinstance(a, str):
        try:
            return model.actions.index(a)
        except ValueError:
            raise SciltlError(f"unknown action {a!r}; the model's actions are "
                              f"{', '.join(model.actions)}") from None
    if not 0 <= int(a) < model.n_actions:
        raise SciltlError(f"action index {a} out of range (the model has {model.n_actions})")
    return int(a)


def predict(model: Model, b: SparseBelief, a: int) -> SparseBelief:
    """``Σ_s b(s) T(s, a, ·)``: the distribution of the next state before observing.

    Gathers the CSR rows of the support only; duplicates are summed after a sort of the
    successors, so the cost is that of the successors, not of the state space."""
    indptr = model.T_indptr[a]
    starts = indptr[b.idx]
    lens = indptr[b.idx + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return SparseBelief(np.zeros(0, np.int64), np.zeros(0))
    # Positions of every successor entry of every support state, without a Python loop.
    offs = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(total)
    succ = model.T_indices[a][offs].astype(np.int64)
    w = np.repeat(b.p, lens) * model.T_probs[a][offs]
    uniq, inv = np.unique(succ, return_inverse=True)
    mass = np.bincount(inv, weights=w, minlength=uniq.size)
    keep = mass > 0.0
    return SparseBelief(uniq[keep], mass[keep])


def observation_probs(model: Model, b: SparseBelief, a: int | str) -> np.ndarray:
    """``P(o | b, a)`` for every observation ``o``, shape (Z,)."""
    ai = _action_index(model, a)
    pred = predict(model, b, ai)
    return pred.p @ model.O[ai, pred.idx, :]


def update(model: Model, b: SparseBelief, a: int | str, o: int | str) -> SparseBelief:
    """The exact posterior after action ``a`` and observation ``o`` (SEMANTICS §3).

    Raises ``SciltlError`` naming the observation when it has probability 0 under ``(b, a)``:
    a real observation that the model says cannot happen means the model or the input is wrong."""
    ai = _action_index(model, a)
    oi = _obs_index(model, o)
    pred = predict(model, b, ai)
    joint = pred.p * model.O[ai, pred.idx, oi]
    norm = float(joint.sum())
    if not norm > 0.0:
        raise SciltlError(
            f"observation {model.observations[oi]!r} is impossible after action "
            f"{model.actions[ai]!r} from the current belief (probability 0 under the model)")
    keep = joint > 0.0
    return SparseBelief(pred.idx[keep], joint[keep] / norm)


def allowed_actions(model: Model, b: SparseBelief) -> np.ndarray:
    """The actions available in every state of the support (all, when the model lists none)."""
    if model.available is None:
        return np.arange(model.n_actions)
    ok = np.asarray(model.available)[:, b.idx].all(axis=1)
    return np.flatnonzero(ok)
