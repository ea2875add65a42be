"""Exact belief updates (SEMANTICS §3), on the belief's support.

A belief is held as its support: the states with positive probability and their probabilities.
Every operation here costs in proportion to the support and its successors, never to the number
of states, so a 65,536-state model whose belief lives on 256 states costs like 256 states.

``successors`` is the one numpy implementation of the update: every child of a batch of beliefs
under one action (the exact solver expands whole layers with it). ``update``, ``predict`` and
``observation_probs`` are it for one belief, and a belief gets the same bits alone as in a batch.
The closed-loop controller uses ``update``; the MCTS engine has its own compiled copy
(``sciltl.runtime.mcts``) that tests pin to ``update`` and to the dense reference
``sciltl.testing.dense.update_dense``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sciltl.core.graph import row_entries
from sciltl.core.model import Model
from sciltl.errors import SciltlError


@dataclass
class SparseBelief:
    """A distribution over states as its support: ``p[k]`` is the probability of ``idx[k]``."""

    idx: np.ndarray   # int64, distinct states, ascending
    p: np.ndarray     # float64, > 0, sums to 1

    @classmethod
    def from_dense(cls, b: np.ndarray) -> "SparseBelief":
        """The support of a dense distribution."""
        b = np.asarray(b, dtype=np.float64)
        idx = np.flatnonzero(b > 0.0)
        return cls(idx.astype(np.int64), b[idx].copy())

    def to_dense(self, n_states: int) -> np.ndarray:
        """The distribution as a dense vector over ``n_states`` states."""
        out = np.zeros(n_states, dtype=np.float64)
        out[self.idx] = self.p
        return out

    @property
    def support_size(self) -> int:
        """The number of states with positive probability."""
        return int(self.idx.shape[0])

    def max_prob(self) -> float:
        """``‖b‖∞``."""
        return float(self.p.max()) if self.p.size else 0.0

    def prob(self, s: int) -> float:
        """``b(s)``."""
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


@dataclass
class Successors:
    """The successors of a batch of beliefs under one action: one child per (belief,
    observation) of positive probability, in order of belief then observation. Child ``c`` is
    ``idx[ptr[c]:ptr[c+1]]`` (ascending states), ``p[same]``."""

    parent: np.ndarray   # int64: position of the parent in the batch
    obs: np.ndarray      # int64
    prob: np.ndarray     # P(o | b, a)
    ptr: np.ndarray      # int64 (children + 1)
    idx: np.ndarray      # int64
    p: np.ndarray

    def __len__(self) -> int:
        return int(self.parent.shape[0])


def _predict_pairs(model: Model, ptr: np.ndarray, idx: np.ndarray, p: np.ndarray,
                   a: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``Σ_s b(s) T(s, a, ·)`` for a batch of beliefs (layout as in ``Successors``): the
    (belief, next state) pairs of positive mass, sorted by belief then state, as
    ``(belief, state, mass)``.

    Gathers the CSR rows of the support only; duplicates are summed after a sort of the
    successors, so the cost is that of the successors, not of the state space."""
    S = model.n_states
    K = ptr.shape[0] - 1
    # Every successor entry of every support state.
    offs, lens = row_entries(model.T_indptr[a], idx)
    if offs.size == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy(), np.zeros(0)
    ent_k = np.repeat(np.arange(K, dtype=np.int64), np.diff(ptr))
    key = np.repeat(ent_k, lens) * S + model.T_indices[a][offs].astype(np.int64)
    w = np.repeat(p, lens) * model.T_probs[a][offs]
    ukey, inv = np.unique(key, return_inverse=True)
    # bincount adds in input order: a belief's masses have the same bits alone or in a batch.
    mass = np.bincount(inv.ravel(), weights=w, minlength=ukey.size)
    keep = mass > 0.0
    ukey, mass = ukey[keep], mass[keep]
    pk = ukey // S
    return pk, ukey - pk * S, mass


def _segment_sums(x: np.ndarray, first: np.ndarray) -> np.ndarray:
    """``x[..., first[k]:first[k+1]].sum(axis=-1)`` for every segment ``k`` (the last runs to
    the end), bit for bit what ``np.sum`` gives on each segment alone.

    ``np.add.reduceat`` alone does not: it starts from a segment's first element and adds the
    pairwise sum of the rest, where ``np.sum`` takes the pairwise sum of the whole segment, and
    the two can differ in the last bit. With a 0 put before each segment, ``reduceat`` starts
    from that 0 and adds the pairwise sum of the segment, which is ``np.sum``'s result exactly
    (``tests/test_belief.py`` checks this on segments up to 40,000 long)."""
    n = x.shape[-1]
    K = first.shape[0]
    pos = first + np.arange(K)
    padded = np.zeros(x.shape[:-1] + (n + K,))
    gap = np.ones(n + K, dtype=bool)
    gap[pos] = False
    padded[..., gap] = x
    return np.add.reduceat(padded, pos, axis=-1)


def successors(model: Model, ptr: np.ndarray, idx: np.ndarray, p: np.ndarray,
               a: int) -> Successors:
    """Every exact successor (SEMANTICS §3) of a batch of beliefs under action ``a``: the one
    implementation of the belief update; ``update`` is it for one belief and one observation.

    Belief ``k`` of the batch is ``idx[ptr[k]:ptr[k+1]]`` (ascending states), ``p[same]``.
    Child ``(k, o)`` is the predicted mass times ``O(a, ·, o)``, normalised by its sum over the
    predicted support of ``k`` (zeros included, in state order, as ``np.sum`` adds them: a
    belief gets the same bits alone as in a batch)."""
    Z = model.n_obs
    K = ptr.shape[0] - 1
    pk, ps, mass = _predict_pairs(model, ptr, idx, p, a)
    if pk.size == 0:
        z = np.zeros(0, np.int64)
        return Successors(z, z.copy(), np.zeros(0), np.zeros(1, np.int64), z.copy(),
                          np.zeros(0))
    r, o, v = _joint(model, ps, mass, a)             # by pair (belief, s'), then o
    if r.size == 0:
        z = np.zeros(0, np.int64)
        return Successors(z, z.copy(), np.zeros(0), np.zeros(1, np.int64), z.copy(),
                          np.zeros(0))
    ck = pk[r] * Z + o
    order = np.argsort(ck, kind="stable")            # by child; states stay ascending
    r, o, v, ck = r[order], o[order], v[order], ck[order]
    cfirst = np.flatnonzero(np.r_[True, ck[1:] != ck[:-1]]) if ck.size else np.zeros(0, np.int64)
    cptr = np.append(cfirst, ck.size).astype(np.int64)
    uck = ck[cfirst]
    parent, obs = uck // Z, uck % Z
    # The normaliser of child (k, o) is np.sum of the column of O(a, ·, o)-weighted masses over
    # all of k's predicted states, zeros included: laid out densely per child (its belief's
    # pairs long, not Z), it is summed exactly as the dense column was.
    first = np.searchsorted(pk, np.arange(K))        # each belief's first pair
    npairs = np.searchsorted(pk, np.arange(K), side="right") - first
    width = npairs[parent]
    rows = np.zeros(width.size, np.int64)
    np.cumsum(width[:-1], out=rows[1:])
    flat = np.zeros(int(width.sum()))
    g = np.repeat(np.arange(uck.size), np.diff(cptr))
    flat[rows[g] + r - first[pk[r]]] = v
    prob = _segment_sums(flat, rows)
    cp = v / np.repeat(prob, np.diff(cptr))
    return Successors(parent, obs, prob, cptr, ps[r], cp)


def _joint(model: Model, ps: np.ndarray, mass: np.ndarray,
           a: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P(s', o | b, a)`` of every predicted pair and observation with a non-zero product, as
    ``(pair, o, mass · O(a, s', o))``, by pair then ``o``: the CSR rows of the predicted states
    only."""
    offs, lens = row_entries(model.O_indptr[a], ps)
    r = np.repeat(np.arange(ps.size, dtype=np.int64), lens)
    v = mass[r] * model.O_probs[a][offs]
    keep = v != 0.0          # a product that underflows is no child, as in the dense table
    return r[keep], model.O_indices[a][offs][keep].astype(np.int64), v[keep]


def _one(b: SparseBelief) -> np.ndarray:
    return np.array([0, b.idx.shape[0]], dtype=np.int64)


def predict(model: Model, b: SparseBelief, a: int) -> SparseBelief:
    """``Σ_s b(s) T(s, a, ·)``: the distribution of the next state before observing."""
    _, ps, mass = _predict_pairs(model, _one(b), b.idx, b.p, a)
    return SparseBelief(ps, mass)


def observation_probs(model: Model, b: SparseBelief, a: int | str) -> np.ndarray:
    """``P(o | b, a)`` for every observation ``o``, shape (Z,): the normalisers of
    ``successors``, 0 for the impossible observations."""
    ai = _action_index(model, a)
    ch = successors(model, _one(b), b.idx, b.p, ai)
    out = np.zeros(model.n_obs)
    out[ch.obs] = ch.prob
    return out


def update(model: Model, b: SparseBelief, a: int | str, o: int | str) -> SparseBelief:
    """The exact posterior after action ``a`` and observation ``o`` (SEMANTICS §3): the child
    ``o`` of ``successors`` for this one belief.

    Raises ``SciltlError`` naming the action when it is not available in every state of the
    support, and naming the observation when it has probability 0 under ``(b, a)``: a real
    observation that the model says cannot happen means the model or the input is wrong."""
    ai = _action_index(model, a)
    oi = _obs_index(model, o)
    if model.available is not None and not np.asarray(model.available)[ai, b.idx].all():
        # Said first: an unavailable action has no successors, so every observation after it
        # would look impossible, which blames the wrong input.
        allowed = ", ".join(model.actions[i] for i in allowed_actions(model, b)) or "none"
        raise SciltlError(
            f"action {model.actions[ai]!r} is not available in the current belief (its "
            f"`requires` is false in a state the belief gives positive probability); "
            f"available: {allowed}")
    ch = successors(model, _one(b), b.idx, b.p, ai)
    k = np.flatnonzero(ch.obs == oi)
    if k.size == 0:
        raise SciltlError(
            f"observation {model.observations[oi]!r} is impossible after action "
            f"{model.actions[ai]!r} from the current belief (probability 0 under the model)")
    lo, hi = int(ch.ptr[k[0]]), int(ch.ptr[k[0] + 1])
    return SparseBelief(ch.idx[lo:hi], ch.p[lo:hi])


def allowed_actions(model: Model, b: SparseBelief) -> np.ndarray:
    """The actions available in every state of the support (all, when the model lists none)."""
    if model.available is None:
        return np.arange(model.n_actions)
    ok = np.asarray(model.available)[:, b.idx].all(axis=1)
    return np.flatnonzero(ok)
