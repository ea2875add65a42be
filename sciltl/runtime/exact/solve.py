"""The exact solver: the optimal probability of satisfying a spec, by expectimax over beliefs.

``V*_D(b_0)`` is the largest probability, over all policies that map action/observation
histories to actions, that the run is won (SEMANTICS §7: ``q_0 = δ(q_init, L(b_0))``, won at the
first ``k`` with ``q_k`` accepting, lost at the trap) with ``k <= D``: at most ``D`` actions. That
is exactly what the MCTS engine estimates with ``d_max = D`` (its return is 1 when acceptance
comes within ``d_max`` actions from the root). ``D = 0`` asks whether ``b_0`` alone wins.

The search unfolds the product belief MDP breadth first, one layer per step, and merges the
nodes of a layer that have the same belief (up to rounding, see ``belief_key``) and DFA state:
``(belief, q, steps left)`` identifies a node, as in a memoised expectimax, and the layers make
the backward pass a few vectorised numpy operations instead of a deep recursion. A node is not
expanded when its DFA state accepts (value 1), is the trap, or is farther from acceptance in the
DFA graph than the steps left (value 0: each step reads one letter). Where no action is
available in every state of the belief's support (the rule of ``belief.allowed_actions``) the
node is stuck and worth 0, as in the MCTS engine.

``horizon=None`` (``--horizon inf``) explores the reachable ``(belief, q)`` graph without a step
count and runs value iteration on it; that only terminates where the graph is finite (fully
observable models, observations that pin the state down), so a node cap turns an infinite graph
into a clear error.

    from sciltl.runtime.exact.solve import solve_file
    r = solve_file("examples/tiger.sciltl", spec="mission", horizon=10)
    r.value, r.best_action_names, r.nodes
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.labeling_eval import (
    KIND_LINEAR, KIND_MAX, KIND_MIN, OP_CODES, P_AND, P_ATOM, P_CONST, P_NOT, CompiledLabeling,
    compile_labeling, letter)
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.runtime.product import check_compatible, dfa_distance

TIE_TOL = 1e-9            # actions within this of the best are all reported optimal
DEFAULT_PRECISION = 1e-10
DEFAULT_MAX_NODES = 1_000_000
ROUND_DIGITS = 12         # beliefs equal after rounding to 1e-12 are merged
# Edge targets that are not nodes: they are resolved to fixed values.
_ZERO, _ONE = -1, -2


def belief_key(idx: np.ndarray, p: np.ndarray, digits: int = ROUND_DIGITS) -> tuple[bytes, bytes]:
    """A hashable key for a belief: its support and its probabilities rounded to ``10**-digits``.

    Two beliefs with the same key differ by less than ``10**-digits`` in every state, so merging
    them is sound up to that rounding (the label of a belief right at an atom's threshold could
    differ, but the tolerance of ``holds`` already blurs thresholds by 1e-9)."""
    scale = 10.0 ** digits
    return idx.astype(np.int64).tobytes(), np.rint(p * scale).astype(np.int64).tobytes()


def batch_letters(cl: CompiledLabeling, ptr: np.ndarray, idx: np.ndarray,
                  p: np.ndarray) -> np.ndarray:
    """The letters ``L(b)`` of many beliefs at once; belief ``c`` is
    ``idx[ptr[c]:ptr[c+1]], p[same]``. The same rules as ``labeling_eval.letter`` (which the
    tests check it against), vectorised over the beliefs instead of looping over them."""
    C = ptr.shape[0] - 1
    n_at = cl.n_atoms
    out = np.zeros(C, dtype=np.int64)
    if C == 0:
        return out
    vals = np.zeros((C, n_at))
    if n_at:
        ent_child = np.repeat(np.arange(C, dtype=np.int64), np.diff(ptr))
        starts = cl.inv_ptr[idx]
        lens = cl.inv_ptr[idx + 1] - starts
        total = int(lens.sum())
        offs = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(total)
        e_atom = cl.inv_atom[offs].astype(np.int64)
        key = np.repeat(ent_child, lens) * n_at + e_atom
        e_val = np.repeat(p, lens)
        kinds = cl.atom_kind
        flat = np.zeros(C * n_at)
        if np.any(kinds == KIND_LINEAR):
            flat = np.bincount(key, weights=e_val * cl.inv_coef[offs], minlength=C * n_at)
        if np.any(kinds == KIND_MAX):
            # Probabilities are positive, so starting from 0 also gives the 0 of the states of
            # the atom's set outside the support (and of an empty set).
            mx = np.zeros(C * n_at)
            np.maximum.at(mx, key, e_val)
            sel = np.tile(kinds == KIND_MAX, C)
            flat[sel] = mx[sel]
        if np.any(kinds == KIND_MIN):
            mn = np.full(C * n_at, np.inf)
            np.minimum.at(mn, key, e_val)
            cnt = np.bincount(key, minlength=C * n_at)
            size = np.tile(cl.atom_size, C)
            mn[(cnt < size) | (cnt == 0)] = 0.0   # a state of the set has probability 0
            sel = np.tile(kinds == KIND_MIN, C)
            flat[sel] = mn[sel]
        vals = flat.reshape(C, n_at)
    eps = cl.eps
    truth = np.empty((C, n_at), dtype=bool)
    for i in range(n_at):
        v, c, op = vals[:, i], float(cl.atom_c[i]), int(cl.atom_op[i])
        if op == OP_CODES[">"]:
            truth[:, i] = v > c + eps
        elif op == OP_CODES[">="]:
            truth[:, i] = v >= c - eps
        elif op == OP_CODES["<"]:
            truth[:, i] = v < c - eps
        else:
            truth[:, i] = v <= c + eps
    for pi in range(cl.n_props):
        stack: list[np.ndarray] = []
        for k in range(int(cl.prop_start[pi]), int(cl.prop_start[pi + 1])):
            o, arg = int(cl.prog_op[k]), int(cl.prog_arg[k])
            if o == P_ATOM:
                stack.append(truth[:, arg])
            elif o == P_CONST:
                stack.append(np.full(C, bool(arg)))
            elif o == P_NOT:
                stack.append(~stack.pop())
            else:
                args = stack[-arg:]
                del stack[-arg:]
                r = args[0].copy()
                for x in args[1:]:
                    r = (r & x) if o == P_AND else (r | x)
                stack.append(r)
        out |= stack[0].astype(np.int64) << pi
    return out


@dataclass
class Children:
    """The successors of a batch of beliefs under one action, one per (belief, observation) of
    positive probability, in order of belief then observation. Child ``c`` has its belief at
    ``idx[ptr[c]:ptr[c+1]]`` (ascending states), ``p[same]``."""

    parent: np.ndarray   # position of the parent in the batch
    obs: np.ndarray
    prob: np.ndarray     # P(o | b, a)
    letter: np.ndarray   # L(child)
    ptr: np.ndarray
    idx: np.ndarray
    p: np.ndarray


class BeliefGraph:
    """Interned beliefs and their successors: the reachable belief MDP, built on demand.

    Every distinct belief kept as a node (by ``belief_key``) gets an id, and its letter. The
    successors are computed for a whole batch of beliefs and one action at a time with flat
    numpy arrays (the CSR rows of every support state, then the joint with the observations),
    so the cost per belief is a few array elements, not a few Python calls."""

    def __init__(self, model: Model, cl: CompiledLabeling, digits: int = ROUND_DIGITS) -> None:
        self.model = model
        self.cl = cl
        self.digits = digits
        self.scale = 10.0 ** digits
        self._ids: dict[tuple[bytes, bytes], int] = {}
        self.idx: list[np.ndarray] = []
        self.p: list[np.ndarray] = []
        self.letters: list[int] = []
        self._avail = None if model.available is None else np.asarray(model.available, bool)
        self._O = [np.ascontiguousarray(model.O[a]) for a in range(model.n_actions)]
        self._Tidx = [np.asarray(x, dtype=np.int64) for x in model.T_indices]
        self._Tp = [np.asarray(x, dtype=np.float64) for x in model.T_probs]
        self._Tptr = np.asarray(model.T_indptr, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.idx)

    def intern(self, idx: np.ndarray, p: np.ndarray, letter_: int | None = None,
               key: tuple[bytes, bytes] | None = None) -> int:
        """The id of a belief (its ascending support and probabilities)."""
        if key is None:
            key = belief_key(idx, p, self.digits)
        bid = self._ids.get(key)
        if bid is not None:
            return bid
        bid = len(self.idx)
        self._ids[key] = bid
        self.idx.append(np.array(idx, dtype=np.int64))
        self.p.append(np.array(p, dtype=np.float64))
        self.letters.append(letter(self.cl, SparseBelief(self.idx[-1], self.p[-1]))
                            if letter_ is None else int(letter_))
        return bid

    def belief(self, bid: int) -> SparseBelief:
        return SparseBelief(self.idx[bid], self.p[bid])

    def flat(self, bids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The beliefs ``bids`` as one CSR triple ``(ptr, idx, p)``."""
        lens = np.fromiter((self.idx[b].size for b in bids), dtype=np.int64, count=len(bids))
        ptr = np.zeros(len(bids) + 1, dtype=np.int64)
        np.cumsum(lens, out=ptr[1:])
        if len(bids) == 0:
            return ptr, np.zeros(0, np.int64), np.zeros(0)
        return (ptr, np.concatenate([self.idx[b] for b in bids]),
                np.concatenate([self.p[b] for b in bids]))

    def allowed_mask(self, flat: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """``(K, A)``: whether each action is available in every state of each belief."""
        ptr, idx, _ = flat
        K, A = ptr.shape[0] - 1, self.model.n_actions
        if self._avail is None:
            return np.ones((K, A), dtype=bool)
        bad = ~self._avail[:, idx]                     # (A, entries)
        cnt = np.add.reduceat(bad.astype(np.int64), ptr[:-1], axis=1) if idx.size \
            else np.zeros((A, K), np.int64)
        cnt[:, np.diff(ptr) == 0] = 0
        return (cnt == 0).T

    def children(self, flat: tuple[np.ndarray, np.ndarray, np.ndarray], a: int) -> Children:
        """Every successor belief of the batch ``flat`` under action ``a``."""
        ptr, idx, p = flat
        m = self.model
        S, Z = m.n_states, m.n_obs
        K = ptr.shape[0] - 1
        ent_k = np.repeat(np.arange(K, dtype=np.int64), np.diff(ptr))
        tptr = self._Tptr[a]
        starts = tptr[idx]
        lens = tptr[idx + 1] - starts
        total = int(lens.sum())
        offs = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(total)
        # (belief, s') pairs with their predicted mass Σ_s b(s) T(s, a, s').
        key = np.repeat(ent_k, lens) * S + self._Tidx[a][offs]
        w = np.repeat(p, lens) * self._Tp[a][offs]
        ukey, inv = np.unique(key, return_inverse=True)
        mass = np.bincount(inv.ravel(), weights=w, minlength=ukey.size)
        pk = ukey // S
        ps = ukey - pk * S
        joint = mass[:, None] * self._O[a][ps]          # P(s', o | b, a) per pair
        r, o = np.nonzero(joint)                         # sorted by pair (belief, s'), then o
        ck = pk[r] * Z + o
        order = np.argsort(ck, kind="stable")            # by child; states stay ascending
        r, o, ck = r[order], o[order], ck[order]
        uck, first = np.unique(ck, return_index=True)
        cptr = np.append(first, ck.size).astype(np.int64)
        jw = joint[r, o]
        po = np.add.reduceat(jw, first) if jw.size else np.zeros(0)
        cp = jw / np.repeat(po, np.diff(cptr))
        cidx = ps[r]
        return Children(uck // Z, uck % Z, po, batch_letters(self.cl, cptr, cidx, cp), cptr,
                        cidx, cp)


@dataclass
class _Layer:
    """One step of the unfolded product: its nodes and, per node, its choices and their edges.

    Choices of a node are contiguous and by action; ``edge_tgt`` indexes the next layer's nodes
    (or is ``_ZERO``/``_ONE`` before ``_finish``, and the two slots past the last node after)."""

    bid: np.ndarray                 # per node: belief id
    q: np.ndarray                   # per node: DFA state
    choice_node: np.ndarray = None  # per choice
    choice_action: np.ndarray = None
    edge_choice: np.ndarray = None  # per edge
    edge_prob: np.ndarray = None
    edge_tgt: np.ndarray = None
    edge_obs: np.ndarray = None
    value: np.ndarray = None        # per node, after the backward pass
    choice_value: np.ndarray = None
    choice_ptr: np.ndarray = None   # per node: its choices are choice_ptr[i]:choice_ptr[i+1]
    edge_ptr: np.ndarray = None     # per choice: its edges are edge_ptr[c]:edge_ptr[c+1]


CHUNK_ENTRIES = 100_000   # belief entries per batch: bounds the temporary arrays


class _Expander:
    """Builds choices and edges for a list of product nodes, creating the successor nodes."""

    def __init__(self, graph: BeliefGraph, dfa: DFA) -> None:
        self.g = graph
        self.delta = np.asarray(dfa.delta, dtype=np.int64)
        self.accepting = np.asarray(dfa.accepting, dtype=bool)
        self.trap = int(dfa.trap)
        self.dist = dfa_distance(dfa).astype(np.int64)
        self.Q = dfa.n_states

    def expand(self, bids: np.ndarray, qs: np.ndarray, steps_left: int | None,
               index: dict[int, int], new_bid: list[int], new_q: list[int],
               max_nodes: int, nodes_before: int, what: str) -> tuple:
        """Choices and edges of nodes ``(bids[i], qs[i])``; successors with ``steps_left``
        steps (None: unbounded) are looked up in ``index`` (key ``bid * Q + q``) and, when new,
        appended to ``new_bid/new_q``. Returns the arrays of ``_Layer`` in (node, action) order."""
        g, delta, acc, dist, Q = self.g, self.delta, self.accepting, self.dist, self.Q
        A = g.model.n_actions
        horizon_left = Q + 1 if steps_left is None else steps_left   # dist is at most Q+1
        ub, node_k = np.unique(bids, return_inverse=True)
        node_k = node_k.ravel()
        sizes = np.fromiter((g.idx[b].size for b in ub), dtype=np.int64, count=ub.size)
        csum = np.cumsum(sizes)
        cols: list[list[np.ndarray]] = [[] for _ in range(6)]
        nchoice = 0
        k0 = 0
        while k0 < ub.size:
            # The largest run of beliefs from k0 that fits the chunk (at least one).
            base = csum[k0 - 1] if k0 else 0
            k1 = max(k0 + 1, int(np.searchsorted(csum, base + CHUNK_ENTRIES, side="right")))
            flat = g.flat(ub[k0:k1])
            allowed = g.allowed_mask(flat)
            nodes_in = np.flatnonzero((node_k >= k0) & (node_k < k1))
            for a in range(A):
                ns = nodes_in[allowed[node_k[nodes_in] - k0, a]]
                if ns.size == 0:
                    continue
                ch = g.children(flat, a)
                kl = node_k[ns] - k0
                cptr_k = np.searchsorted(ch.parent, np.arange(k1 - k0 + 1))
                cnt = cptr_k[kl + 1] - cptr_k[kl]
                E = int(cnt.sum())
                e_child = np.repeat(cptr_k[kl] - np.cumsum(cnt) + cnt, cnt) + np.arange(E)
                e_loc = np.repeat(np.arange(ns.size, dtype=np.int64), cnt)
                kq = delta[qs[ns][e_loc], ch.letter[e_child]]
                tgt = np.full(E, _ZERO, dtype=np.int64)
                won = acc[kq]
                tgt[won] = _ONE
                need = np.flatnonzero(~won & (kq != self.trap) & (dist[kq] <= horizon_left))
                if need.size:
                    rounded = np.rint(ch.p * g.scale).astype(np.int64)
                    child_bid: dict[int, int] = {}
                    cptr, cidx, cp, clet = ch.ptr, ch.idx, ch.p, ch.letter
                    for e in need.tolist():
                        c = int(e_child[e])
                        bid = child_bid.get(c)
                        if bid is None:
                            lo, hi = int(cptr[c]), int(cptr[c + 1])
                            bid = g.intern(cidx[lo:hi], cp[lo:hi], int(clet[c]),
                                           (cidx[lo:hi].tobytes(), rounded[lo:hi].tobytes()))
                            child_bid[c] = bid
                        nkey = bid * Q + int(kq[e])
                        t = index.get(nkey)
                        if t is None:
                            t = len(new_bid)
                            if nodes_before + t >= max_nodes:
                                raise SciltlError(what.format(n=max_nodes))
                            index[nkey] = t
                            new_bid.append(bid)
                            new_q.append(int(kq[e]))
                        tgt[e] = t
                cols[0].append(ns.astype(np.int64))
                cols[1].append(np.full(ns.size, a, dtype=np.int64))
                cols[2].append(e_loc + nchoice)
                cols[3].append(ch.prob[e_child])
                cols[4].append(tgt)
                cols[5].append(ch.obs[e_child])
                nchoice += ns.size
            k0 = k1
        if not cols[0]:
            z = np.zeros(0, np.int64)
            return z, z.copy(), z.copy(), np.zeros(0), z.copy(), z.copy()
        c_node, c_act, e_choice, e_prob, e_tgt, e_obs = [np.concatenate(c) for c in cols]
        # Group the choices by node (then action), and the edges by choice.
        order = np.lexsort((c_act, c_node))
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        e_choice = rank[e_choice]
        eo = np.argsort(e_choice, kind="stable")
        return (c_node[order], c_act[order], e_choice[eo], e_prob[eo], e_tgt[eo], e_obs[eo])


def _finish(layer: _Layer, n_next: int) -> None:
    """Resolve the fixed targets to the two slots after the next layer's ``n_next`` values."""
    t = layer.edge_tgt
    t[t == _ZERO] = n_next
    t[t == _ONE] = n_next + 1
    n = layer.bid.shape[0]
    layer.choice_ptr = np.searchsorted(layer.choice_node, np.arange(n + 1))
    layer.edge_ptr = np.searchsorted(layer.edge_choice, np.arange(layer.choice_node.size + 1))


def _backup(layer: _Layer, next_values: np.ndarray) -> None:
    """One Bellman backup: choice values by expectation, node values by max (0 when stuck)."""
    ext = np.concatenate([next_values, [0.0, 1.0]])
    nc = layer.choice_node.size
    cv = np.bincount(layer.edge_choice, weights=layer.edge_prob * ext[layer.edge_tgt],
                     minlength=nc)
    v = np.zeros(layer.bid.shape[0])
    np.maximum.at(v, layer.choice_node, cv)
    layer.choice_value = cv
    layer.value = np.minimum(v, 1.0)     # sums of probabilities may round a hair above 1


@dataclass
class SolveResult:
    """What ``solve`` found. ``horizon`` is None for the infinite horizon."""

    value: float
    best_actions: list[int]
    nodes: int                          # distinct product nodes expanded
    policy: "Policy"
    horizon: int | None
    beliefs: int = 0                    # distinct beliefs met
    action_values: dict[int, float] = field(default_factory=dict)   # Q(b_0, a), allowed a
    seconds: float = 0.0
    iterations: int = 0                 # value-iteration sweeps (infinite horizon)
    root_status: str = "running"        # 'accepted' / 'trap' when b_0 decides it alone

    @property
    def best_action_names(self) -> list[str]:
        return [self.policy.model.actions[a] for a in self.best_actions]

    def as_dict(self) -> dict[str, Any]:
        acts = self.policy.model.actions
        return {
            "value": self.value,
            "horizon": "inf" if self.horizon is None else self.horizon,
            "best_actions": [acts[a] for a in self.best_actions],
            "action_values": {acts[a]: v for a, v in self.action_values.items()},
            "nodes": self.nodes,
            "beliefs": self.beliefs,
            "iterations": self.iterations,
            "root_status": self.root_status,
            "seconds": self.seconds,
        }


class Policy:
    """The optimal policy the solver found, over action/observation histories.

    ``action(history)`` gives the optimal actions after a history of ``(action, observation)``
    pairs (indices); ``tree(depth)`` unfolds it as nested dicts, ``to_dot(depth)`` draws it.
    With a finite horizon the policy depends on the steps left; with the infinite horizon it is
    stationary on the ``(belief, q)`` graph and, among tied optimal actions, picks one that
    keeps making progress towards acceptance (a tie may otherwise loop forever)."""

    def __init__(self, model: Model, graph: BeliefGraph, dfa: DFA, layers: list[_Layer],
                 root_value: float, root_q: int, root_bid: int, horizon: int | None,
                 root_status: str, progress: np.ndarray | None = None) -> None:
        self.model = model
        self.graph = graph
        self.dfa = dfa
        self.layers = layers
        self.horizon = horizon
        self.root_value = root_value
        self.root_q = root_q
        self.root_bid = root_bid
        self.root_status = root_status
        self._progress = progress      # infinite horizon: the chosen choice per node

    # Node handles are (layer number, node index); the infinite horizon has one layer.
    def _layer_of(self, depth: int) -> int | None:
        if self.horizon is None:
            return 0
        return depth if depth < len(self.layers) else None

    def _best_choices(self, li: int, i: int) -> list[int]:
        L = self.layers[li]
        lo, hi = int(L.choice_ptr[i]), int(L.choice_ptr[i + 1])
        if lo == hi:
            return []
        cv = L.choice_value[lo:hi]
        best = float(cv.max())
        return [lo + k for k in range(hi - lo) if cv[k] >= best - TIE_TOL]

    def _chosen(self, li: int, i: int) -> int | None:
        if self._progress is not None:
            c = int(self._progress[i])
            return None if c < 0 else c
        best = self._best_choices(li, i)
        return best[0] if best else None

    def _child(self, li: int, c: int, o: int) -> tuple[str, int | None, float]:
        """Where observation ``o`` after choice ``c`` leads: (status, node index, prob)."""
        L = self.layers[li]
        lo, hi = int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])
        for e in range(lo, hi):
            if int(L.edge_obs[e]) == o:
                t = int(L.edge_tgt[e])
                n_next = self._n_next(li)
                if t == n_next:
                    return "stop", None, float(L.edge_prob[e])
                if t == n_next + 1:
                    return "accepted", None, float(L.edge_prob[e])
                return "running", t, float(L.edge_prob[e])
        raise SciltlError(f"observation {self.model.observations[o]!r} is impossible there")

    def _n_next(self, li: int) -> int:
        if self.horizon is None:
            return self.layers[0].bid.shape[0]
        return self.layers[li + 1].bid.shape[0] if li + 1 < len(self.layers) else 0

    def action(self, history: Sequence[tuple[int, int]] = ()) -> list[int]:
        """The optimal actions after ``history`` (empty when the run has stopped there)."""
        if self.root_status != "running":
            return []
        li, i = 0, 0
        for depth, (a, o) in enumerate(history):
            L = self.layers[li]
            cs = [c for c in range(int(L.choice_ptr[i]), int(L.choice_ptr[i + 1]))
                  if int(L.choice_action[c]) == int(a)]
            if not cs:
                raise SciltlError(f"action {self.model.actions[a]!r} is not available there")
            status, t, _ = self._child(li, cs[0], int(o))
            if t is None:
                return []
            nl = self._layer_of(depth + 1)
            if nl is None:
                return []
            li, i = nl, t
        return [int(self.layers[li].choice_action[c]) for c in self._best_choices(li, i)]

    def _node_dict(self, li: int | None, i: int | None, status: str, depth: int,
                   max_depth: int, beliefs: bool, budget: list[int]) -> dict[str, Any]:
        m = self.model
        if li is None:
            return {"status": status}
        L = self.layers[li]
        bid, q = int(L.bid[i]), int(L.q[i])
        d: dict[str, Any] = {"q": q, "value": float(L.value[i])}
        if beliefs:
            d["belief"] = {m.state_name(int(s)): float(pr)
                           for s, pr in zip(self.graph.idx[bid], self.graph.p[bid])}
        c = self._chosen(li, i)
        if c is None:
            d["status"] = "stuck"
            return d
        d["status"] = "running"
        d["action"] = m.actions[int(L.choice_action[c])]
        d["optimal"] = [m.actions[int(L.choice_action[k])] for k in self._best_choices(li, i)]
        if depth >= max_depth or budget[0] <= 0:
            d["truncated"] = True
            return d
        kids: dict[str, Any] = {}
        nl = self._layer_of(depth + 1)
        for e in range(int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])):
            budget[0] -= 1
            t = int(L.edge_tgt[e])
            n_next = self._n_next(li)
            o = m.observations[int(L.edge_obs[e])]
            if t == n_next:
                sub = {"status": "lost" if self.horizon is None or depth + 1 < self.horizon
                       else "horizon"}
            elif t == n_next + 1:
                sub = {"status": "accepted"}
            else:
                sub = self._node_dict(nl, t, "running", depth + 1, max_depth, beliefs, budget)
            sub["p"] = float(L.edge_prob[e])
            kids[o] = sub
        d["observations"] = kids
        return d

    def tree(self, max_depth: int | None = None, beliefs: bool = True,
             max_entries: int = 200_000) -> dict[str, Any]:
        """The policy unfolded over histories, to ``max_depth`` actions (default: the horizon,
        or 20 for the infinite one), as nested dicts: each node has its DFA state ``q``, value,
        belief, the chosen ``action``, all ``optimal`` ones and, per observation of positive
        probability, its probability ``p`` and the next node. ``max_entries`` bounds the size:
        nodes past it are marked ``truncated``."""
        if max_depth is None:
            max_depth = 20 if self.horizon is None else self.horizon
        head = {"horizon": "inf" if self.horizon is None else self.horizon,
                "value": self.root_value,
                "actions": list(self.model.actions), "observations": list(self.model.observations)}
        if self.root_status != "running":
            head["root"] = {"status": self.root_status, "q": self.root_q}
            return head
        head["root"] = self._node_dict(0, 0, "running", 0, max_depth, beliefs, [max_entries])
        return head

    def write_json(self, path: str, max_depth: int | None = None) -> None:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.tree(max_depth), fh, indent=1)
            fh.write("\n")

    def to_dot(self, depth: int = 3, top: int = 3) -> str:
        """Graphviz DOT of the first ``depth`` levels: belief nodes (value, DFA state, the
        ``top`` likeliest states), the chosen action, then one edge per observation."""
        m = self.model
        lines = ["digraph policy {", '  rankdir=TB; node [fontname="Helvetica", fontsize=10];',
                 '  edge [fontname="Helvetica", fontsize=9];']
        counter = [0]

        def new_id() -> str:
            counter[0] += 1
            return f"n{counter[0]}"

        def esc(s: str) -> str:
            return s.replace("\\", "\\\\").replace('"', '\\"')

        def leaf(status: str) -> str:
            nid = new_id()
            color = {"accepted": "palegreen", "stuck": "lightgrey"}.get(status, "mistyrose")
            lines.append(f'  {nid} [label="{status}", shape=ellipse, style=filled, '
                         f'fillcolor={color}];')
            return nid

        def node(li: int | None, i: int, d: int) -> str:
            L = self.layers[li]
            bid = int(L.bid[i])
            idx, p = self.graph.idx[bid], self.graph.p[bid]
            order = np.argsort(-p, kind="stable")[:top]
            bl = "\\n".join(f"{esc(m.state_name(int(idx[k])))}: {p[k]:.3f}" for k in order)
            more = "\\n…" if p.size > top else ""
            nid = new_id()
            lines.append(f'  {nid} [shape=box, label="V={float(L.value[i]):.4f}  q={int(L.q[i])}'
                         f'\\n{bl}{more}"];')
            c = self._chosen(li, i)
            if c is None:
                lines.append(f"  {nid} -> {leaf('stuck')};")
                return nid
            act = m.actions[int(L.choice_action[c])]
            if d >= depth:
                cut = new_id()
                lines.append(f'  {cut} [label="…", shape=plaintext];')
                lines.append(f'  {nid} -> {cut} [label="{esc(act)}"];')
                return nid
            aid = new_id()
            lines.append(f'  {aid} [label="{esc(act)}", shape=diamond, style=filled, '
                         f'fillcolor=lightblue];')
            lines.append(f"  {nid} -> {aid};")
            nl = self._layer_of(d + 1)
            n_next = self._n_next(li)
            for e in range(int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])):
                t = int(L.edge_tgt[e])
                if t == n_next:
                    kid = leaf("lost")
                elif t == n_next + 1:
                    kid = leaf("accepted")
                else:
                    kid = node(nl, t, d + 1)
                o = m.observations[int(L.edge_obs[e])]
                lines.append(f'  {aid} -> {kid} [label="{esc(o)} ({float(L.edge_prob[e]):.3f})"];')
            return nid

        if self.root_status != "running":
            leaf(self.root_status)
        else:
            node(0, 0, 0)
        lines.append("}")
        return "\n".join(lines) + "\n"


def _root(model: Model, graph: BeliefGraph, dfa: DFA) -> tuple[int, int]:
    b0 = SparseBelief.from_dense(model.init)
    bid = graph.intern(b0.idx, b0.p)
    return bid, int(dfa.delta[dfa.init, graph.letters[bid]])


def _trivial(model: Model, graph: BeliefGraph, dfa: DFA, bid: int, q0: int,
             horizon: int | None, status: str, t0: float) -> SolveResult:
    """``b_0`` decides the run alone (accepted or lost before any action)."""
    value = 1.0 if status == "accepted" else 0.0
    pol = Policy(model, graph, dfa, [], value, q0, bid, horizon, status)
    return SolveResult(value, [], 0, pol, horizon, len(graph), {}, time.perf_counter() - t0, 0,
                       status)


def solve(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA, horizon: int | None,
          precision: float = DEFAULT_PRECISION, max_nodes: int = DEFAULT_MAX_NODES,
          digits: int = ROUND_DIGITS, max_iterations: int = 10_000_000) -> SolveResult:
    """The optimal probability of satisfying the DFA's objective within ``horizon`` actions
    (``None``: unbounded), from the model's initial belief. See the module docstring.

    Raises ``SciltlError`` when more than ``max_nodes`` product nodes would be needed."""
    t0 = time.perf_counter()
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    check_compatible(model, cl, dfa)
    if horizon is not None and horizon < 0:
        raise SciltlError(f"the horizon must be at least 0 (got {horizon})")
    graph = BeliefGraph(model, cl, digits)
    ex = _Expander(graph, dfa)
    bid0, q0 = _root(model, graph, dfa)
    if ex.accepting[q0]:
        return _trivial(model, graph, dfa, bid0, q0, horizon, "accepted", t0)
    reach = ex.dist[q0] <= (ex.Q if horizon is None else horizon)
    if q0 == ex.trap or not reach:
        status = "trap" if q0 == ex.trap else "running"
        if status == "running":   # cannot reach acceptance in time: worth 0, nothing to expand
            pol = Policy(model, graph, dfa, [], 0.0, q0, bid0, horizon, "horizon")
            return SolveResult(0.0, [], 0, pol, horizon, len(graph), {},
                               time.perf_counter() - t0, 0, "horizon")
        return _trivial(model, graph, dfa, bid0, q0, horizon, status, t0)
    if horizon is None:
        return _solve_inf(model, graph, dfa, ex, bid0, q0, precision, max_nodes,
                          max_iterations, t0)
    return _solve_finite(model, graph, dfa, ex, bid0, q0, horizon, max_nodes, t0)


def _root_result(model: Model, graph: BeliefGraph, dfa: DFA, layers: list[_Layer],
                 nodes: int, horizon: int | None, t0: float, iterations: int,
                 progress: np.ndarray | None = None) -> SolveResult:
    L = layers[0]
    value = float(L.value[0])
    lo, hi = int(L.choice_ptr[0]), int(L.choice_ptr[1])
    avals = {int(L.choice_action[c]): float(L.choice_value[c]) for c in range(lo, hi)}
    best = [a for a, v in avals.items() if v >= value - TIE_TOL] if avals else []
    pol = Policy(model, graph, dfa, layers, value, int(L.q[0]), int(L.bid[0]), horizon,
                 "running", progress)
    return SolveResult(value, best, nodes, pol, horizon, len(graph), avals,
                       time.perf_counter() - t0, iterations, "running")


def _solve_finite(model: Model, graph: BeliefGraph, dfa: DFA, ex: _Expander, bid0: int,
                  q0: int, horizon: int, max_nodes: int, t0: float) -> SolveResult:
    what = ("the reachable product beliefs exceed {n} nodes within the horizon; "
            f"use a smaller --horizon than {horizon} or raise --max-nodes")
    layers = [_Layer(np.array([bid0], np.int64), np.array([q0], np.int64))]
    nodes = 1
    for t in range(horizon):
        L = layers[-1]
        index: dict[int, int] = {}
        nb: list[int] = []
        nq: list[int] = []
        (L.choice_node, L.choice_action, L.edge_choice, L.edge_prob, L.edge_tgt,
         L.edge_obs) = ex.expand(L.bid, L.q, horizon - t - 1, index, nb, nq, max_nodes, nodes,
                                 what)
        _finish(L, len(nb))
        if not nb:
            break
        layers.append(_Layer(np.asarray(nb, np.int64), np.asarray(nq, np.int64)))
        nodes += len(nb)
    # Nodes of the last layer built with steps left: none when t reached the horizon (their
    # successors are all fixed), so a layer without choices is worth 0 there.
    last = layers[-1]
    if last.choice_node is None:
        last.choice_node = last.choice_action = np.zeros(0, np.int64)
        last.edge_choice = last.edge_tgt = last.edge_obs = np.zeros(0, np.int64)
        last.edge_prob = np.zeros(0)
        _finish(last, 0)
    nxt = np.zeros(0)
    for L in reversed(layers):
        _backup(L, nxt)
        nxt = L.value
    return _root_result(model, graph, dfa, layers, nodes, horizon, t0, 0)


def _solve_inf(model: Model, graph: BeliefGraph, dfa: DFA, ex: _Expander, bid0: int, q0: int,
               precision: float, max_nodes: int, max_iterations: int, t0: float) -> SolveResult:
    what = ("the reachable product beliefs exceed {n} nodes: the graph may be infinite; "
            "use a finite --horizon")
    index: dict[int, int] = {bid0 * ex.Q + q0: 0}
    nb: list[int] = [bid0]
    nq: list[int] = [q0]
    parts = []
    done = 0
    # Breadth first, in batches: expanding a batch appends the new nodes it finds.
    while done < len(nb):
        hi = len(nb)
        batch_b = np.asarray(nb[done:hi], np.int64)
        batch_q = np.asarray(nq[done:hi], np.int64)
        cn, ca, ec, ep, et, eo = ex.expand(batch_b, batch_q, None, index, nb, nq, max_nodes, 0,
                                           what)
        parts.append((cn + done, ca, ec, ep, et, eo))
        done = hi
    L = _Layer(np.asarray(nb, np.int64), np.asarray(nq, np.int64))
    off = 0
    cols: list[list[np.ndarray]] = [[] for _ in range(6)]
    for cn, ca, ec, ep, et, eo in parts:
        for k, arr in enumerate((cn, ca, ec + off, ep, et, eo)):
            cols[k].append(arr)
        off += cn.size
    (L.choice_node, L.choice_action, L.edge_choice, L.edge_prob, L.edge_tgt,
     L.edge_obs) = [np.concatenate(c) for c in cols]
    n = L.bid.shape[0]
    _finish(L, n)
    # Value iteration from below: every sweep's values are lower bounds of V*, and they
    # increase to it; stop when no node moves by more than ``precision`` in a sweep.
    v = np.zeros(n)
    it = 0
    while True:
        _backup(L, v)
        it += 1
        change = float(np.max(np.abs(L.value - v))) if n else 0.0
        v = L.value
        if change <= precision or it >= max_iterations:
            break
    _backup(L, v)   # choice values consistent with the final node values
    progress = _progress_choices(L, n)
    return _root_result(model, graph, dfa, [L], n, None, t0, it, progress)


def _progress_choices(L: _Layer, n: int) -> np.ndarray:
    """Per node, an optimal choice that also gets closer to acceptance.

    With ties, a greedy choice can cycle among nodes of equal value without ever winning; rank
    nodes by how many optimal steps acceptance is away (backwards from it, over optimal choices
    with an edge into a ranked node) and choose such a choice. Nodes worth 0 take their first."""
    ext_n = n + 2
    rank = np.full(ext_n, -1, np.int64)
    rank[n + 1] = 0
    best = np.full(n, -1, np.int64)
    cv = L.choice_value
    opt = cv >= L.value[L.choice_node] - TIE_TOL
    positive = L.value > 0.0
    for i in range(n):
        lo, hi = int(L.choice_ptr[i]), int(L.choice_ptr[i + 1])
        if lo < hi and not positive[i]:
            best[i] = lo
    r = 0
    frontier = True
    while frontier:
        frontier = False
        ranked = rank[L.edge_tgt] == r
        cands = np.unique(L.edge_choice[ranked])
        cands = cands[opt[cands]]
        for c in cands:
            i = int(L.choice_node[c])
            if rank[i] < 0 and positive[i]:
                rank[i] = r + 1
                best[i] = int(c)
                frontier = True
        r += 1
    # Positive nodes left unranked only by rounding: any optimal choice.
    for i in np.flatnonzero((best < 0) & positive):
        lo, hi = int(L.choice_ptr[i]), int(L.choice_ptr[i + 1])
        ks = [c for c in range(lo, hi) if opt[c]]
        best[i] = ks[0] if ks else -1
    return best


def parse_horizon(text: str) -> int | None:
    """``inf`` (or ``infinite``) → None, else a non-negative integer; ``SciltlError`` otherwise."""
    t = str(text).strip().lower()
    if t in ("inf", "infinite", "infinity"):
        return None
    try:
        d = int(t)
    except ValueError:
        raise SciltlError(f"--horizon must be a number of steps or `inf` (got {text!r})") from None
    if d < 0:
        raise SciltlError(f"--horizon must be at least 0 (got {d})")
    return d


