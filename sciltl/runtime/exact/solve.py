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

    import sciltl
    r = sciltl.solve_file("examples/tiger.sciltl", spec="mission", horizon=10)
    r.value, r.best_action_names, r.nodes, r.root_status

``root_status`` is ``running`` when the search had to act, else what the initial belief decides
alone: ``accepted``, ``violated`` (the trap), ``stuck`` (no action available) or
``beyond_horizon`` (acceptance is farther in the DFA than the horizon; the solver's own case, see
``sciltl.runtime.exact.policy``).
"""
from __future__ import annotations

import os
import sys
import time

try:
    import resource
except ImportError:       # not on Windows; /proc is read first anyway
    resource = None  # type: ignore[assignment]
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sciltl.core import display
from sciltl.core.dfa import DFA
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief, Successors, successors
from sciltl.runtime.exact.policy import (BEYOND_HORIZON, FIXED, FIXED_VALUES, TIE_TOL, Layer,
                                         Policy)
from sciltl.runtime.labeling_eval import (CompiledLabeling, action_letter, batch_letters,
                                          compile_labeling, letter)
from sciltl.runtime.product import (ACCEPTED, RUNNING, STUCK, VIOLATED, check_compatible,
                                    dfa_distance)

__all__ = ["BEYOND_HORIZON", "BeliefGraph", "Policy", "SolveResult", "TIE_TOL", "belief_key",
           "parse_horizon", "solve"]

DEFAULT_PRECISION = 1e-10
DEFAULT_MAX_NODES = 1_000_000
DEFAULT_MAX_MEMORY = 4 << 30     # bytes the solver may add to the process (``--max-memory``)


def _rss() -> int:
    """The process's resident memory in bytes (Linux ``/proc``; elsewhere its peak so far)."""
    try:
        with open("/proc/self/statm", "rb") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        if resource is None:      # neither /proc nor getrusage: no measure, no cap
            return 0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return int(peak) * (1 if sys.platform == "darwin" else 1024)


def estimate_bytes_per_node(model: Model) -> int:
    """A rough upper estimate of what one product node costs the solver: its belief (support
    entries, the interned key, Python objects) and its edges (at most one per action and
    observation, 32 bytes each with the choices)."""
    support = max(1, int(np.count_nonzero(model.init)))
    return 600 + 40 * support + 40 * model.n_actions * model.n_obs


class MemoryGuard:
    """Stops the solver with a ``SciltlError`` once it has grown the process by more than
    ``limit`` bytes (checked every few thousand new nodes: reading the size is a system call)."""

    EVERY = 4096

    def __init__(self, limit: int | None) -> None:
        self.limit = limit
        self.base = _rss() if limit is not None else 0
        self.count = 0

    def tick(self) -> None:
        """Count one new node; check the memory every ``EVERY`` nodes."""
        if self.limit is None:
            return
        self.count += 1
        if self.count % self.EVERY == 0:
            self.check()

    def check(self) -> None:
        """Raise if the process has grown past the limit."""
        if self.limit is None:
            return
        grown = _rss() - self.base
        if grown > self.limit:
            raise SciltlError(f"the exact solver stopped at {self.count:,} product nodes: it "
                              f"used {grown / 2**20:,.0f} MiB, more than --max-memory "
                              f"{self.limit / 2**20:,.0f} MiB; use a smaller --horizon or raise "
                              f"--max-memory")
ROUND_DIGITS = 12         # beliefs equal after rounding to 1e-12 are merged
# Edge targets that are not nodes, before ``_finish`` turns them into the ``FIXED`` slots.
_LEAF = {status: -1 - k for k, (status, _) in enumerate(FIXED)}


def belief_key(idx: np.ndarray, p: np.ndarray, digits: int = ROUND_DIGITS) -> tuple[bytes, bytes]:
    """A hashable key for a belief: its support and its probabilities rounded to ``10**-digits``.

    Two beliefs with the same key differ by less than ``10**-digits`` in every state, so merging
    them is sound up to that rounding (the label of a belief right at an atom's threshold could
    differ, but the tolerance of ``holds`` already blurs thresholds by 1e-9)."""
    scale = 10.0 ** digits
    return idx.astype(np.int64).tobytes(), np.rint(p * scale).astype(np.int64).tobytes()


@dataclass
class Children(Successors):
    """``belief.successors`` of a batch under one action, with the letter of every child."""

    letter: np.ndarray   # L(child)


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
        """Every successor belief of the batch ``flat`` under action ``a``, with its letter."""
        ptr, idx, p = flat
        ch = successors(self.model, ptr, idx, p, a)
        # did(a) propositions hold in the letter of every child reached by taking a.
        lets = batch_letters(self.cl, ch.ptr, ch.idx, ch.p) | action_letter(self.cl, a)
        return Children(**vars(ch), letter=lets)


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
        self.memory = MemoryGuard(None)

    def expand(self, bids: np.ndarray, qs: np.ndarray, steps_left: int | None,
               index: dict[int, int], new_bid: list[int], new_q: list[int],
               max_nodes: int, nodes_before: int, what: str) -> tuple:
        """Choices and edges of nodes ``(bids[i], qs[i])``; successors with ``steps_left``
        steps (None: unbounded) are looked up in ``index`` (key ``bid * Q + q``) and, when new,
        appended to ``new_bid/new_q``. Returns the arrays of ``Layer`` in (node, action) order."""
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
                won = acc[kq]
                lost = kq == self.trap
                far = dist[kq] > horizon_left
                tgt = np.full(E, _LEAF[BEYOND_HORIZON], dtype=np.int64)
                tgt[lost] = _LEAF[VIOLATED]
                tgt[won] = _LEAF[ACCEPTED]
                need = np.flatnonzero(~won & ~lost & ~far)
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
                            self.memory.tick()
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


def _finish(layer: Layer, n_next: int) -> None:
    """Resolve the leaf targets to the ``FIXED`` slots after the next layer's ``n_next`` nodes."""
    t = layer.edge_tgt
    leaf = t < 0
    t[leaf] = n_next - 1 - t[leaf]
    n = layer.bid.shape[0]
    layer.choice_ptr = np.searchsorted(layer.choice_node, np.arange(n + 1))
    layer.edge_ptr = np.searchsorted(layer.edge_choice, np.arange(layer.choice_node.size + 1))


def _backup(layer: Layer, next_values: np.ndarray) -> None:
    """One Bellman backup: choice values by expectation, node values by max (0 when stuck)."""
    ext = np.concatenate([next_values, FIXED_VALUES])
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
    root_status: str = RUNNING          # see the module docstring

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

    def _title(self) -> str:
        within = "with no horizon" if self.horizon is None else \
            f"within {display.plural(self.horizon, 'step')}"
        return f"SolveResult: V* = {self.value:.6g} {within}"

    def summary_rows(self) -> list[tuple[str, str]]:
        """The rows of the short summary: the best first actions, each action's value, the
        size of the search and its time (the policy tree is left out)."""
        acts = self.policy.model.actions
        rows = [("best first action", display.names(acts[a] for a in self.best_actions)
                 or "(none)"),
                ("action values", display.names(f"{acts[a]}: {v:.6g}"
                                                for a, v in self.action_values.items())),
                ("explored", f"{self.nodes} product nodes, {self.beliefs} beliefs"
                             + (f", {self.iterations} sweeps" if self.iterations else "")),
                ("time", f"{self.seconds:.2f} s")]
        if self.root_status != RUNNING:
            rows.append(("initial state", f"already {self.root_status}"))
        return rows

    def __repr__(self) -> str:
        return display.text(self._title(), self.summary_rows())

    def _repr_html_(self) -> str:
        return display.to_html(self._title(), self.summary_rows())


def _root(model: Model, graph: BeliefGraph, dfa: DFA) -> tuple[int, int]:
    b0 = SparseBelief.from_dense(model.init)
    bid = graph.intern(b0.idx, b0.p)
    return bid, int(dfa.delta[dfa.init, graph.letters[bid]])


def _trivial(model: Model, graph: BeliefGraph, dfa: DFA, bid: int, q0: int,
             horizon: int | None, status: str, t0: float) -> SolveResult:
    """``b_0`` decides the run alone: ``status`` is accepted, violated or beyond_horizon."""
    value = 1.0 if status == ACCEPTED else 0.0
    pol = Policy(model, graph, dfa, [], value, q0, bid, horizon, status)
    return SolveResult(value, [], 0, pol, horizon, len(graph), {}, time.perf_counter() - t0, 0,
                       status)


def solve(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA, horizon: int | None,
          precision: float = DEFAULT_PRECISION, max_nodes: int = DEFAULT_MAX_NODES,
          digits: int = ROUND_DIGITS, max_iterations: int = 10_000_000,
          max_memory: int | None = None) -> SolveResult:
    """The optimal probability of satisfying the DFA's objective within ``horizon`` actions
    (``None``: unbounded), from the model's initial belief. See the module docstring.

    Raises ``SciltlError`` when more than ``max_nodes`` product nodes would be needed, or when
    the solver grows the process by more than ``max_memory`` bytes (None: no cap)."""
    t0 = time.perf_counter()
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    check_compatible(model, cl, dfa)
    if horizon is not None and horizon < 0:
        raise SciltlError(f"the horizon must be at least 0 (got {horizon})")
    graph = BeliefGraph(model, cl, digits)
    ex = _Expander(graph, dfa)
    ex.memory = MemoryGuard(max_memory)
    bid0, q0 = _root(model, graph, dfa)
    if ex.accepting[q0]:
        return _trivial(model, graph, dfa, bid0, q0, horizon, ACCEPTED, t0)
    if q0 == ex.trap:
        return _trivial(model, graph, dfa, bid0, q0, horizon, VIOLATED, t0)
    if ex.dist[q0] > (ex.Q if horizon is None else horizon):
        # Acceptance is farther in the DFA than the horizon: worth 0, nothing to expand.
        return _trivial(model, graph, dfa, bid0, q0, horizon, BEYOND_HORIZON, t0)
    if horizon is None:
        return _solve_inf(model, graph, dfa, ex, bid0, q0, precision, max_nodes,
                          max_iterations, t0)
    return _solve_finite(model, graph, dfa, ex, bid0, q0, horizon, max_nodes, t0)


def _root_result(model: Model, graph: BeliefGraph, dfa: DFA, layers: list[Layer],
                 nodes: int, horizon: int | None, t0: float, iterations: int,
                 progress: np.ndarray | None = None) -> SolveResult:
    L = layers[0]
    value = float(L.value[0])
    lo, hi = int(L.choice_ptr[0]), int(L.choice_ptr[1])
    avals = {int(L.choice_action[c]): float(L.choice_value[c]) for c in range(lo, hi)}
    best = [a for a, v in avals.items() if v >= value - TIE_TOL] if avals else []
    status = RUNNING if avals else STUCK      # no action available in b_0's support
    pol = Policy(model, graph, dfa, layers, value, int(L.q[0]), int(L.bid[0]), horizon,
                 status, progress)
    return SolveResult(value, best, nodes, pol, horizon, len(graph), avals,
                       time.perf_counter() - t0, iterations, status)


def _solve_finite(model: Model, graph: BeliefGraph, dfa: DFA, ex: _Expander, bid0: int,
                  q0: int, horizon: int, max_nodes: int, t0: float) -> SolveResult:
    what = ("the reachable product beliefs exceed {n} nodes within the horizon; "
            f"use a smaller --horizon than {horizon} or raise --max-nodes")
    layers = [Layer(np.array([bid0], np.int64), np.array([q0], np.int64))]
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
        layers.append(Layer(np.asarray(nb, np.int64), np.asarray(nq, np.int64)))
        nodes += len(nb)
    else:
        # No break: t reached the horizon and the last layer built was not expanded. Its nodes
        # have no steps left (their successors are all fixed): without choices, worth 0.
        last = layers[-1]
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
    L = Layer(np.asarray(nb, np.int64), np.asarray(nq, np.int64))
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


def _progress_choices(L: Layer, n: int) -> np.ndarray:
    """Per node, an optimal choice that also gets closer to acceptance.

    With ties, a greedy choice can cycle among nodes of equal value without ever winning; rank
    nodes by how many optimal steps acceptance is away (backwards from it, over optimal choices
    with an edge into a ranked node) and choose such a choice. Nodes worth 0 take their first."""
    rank = np.full(n + len(FIXED), -1, np.int64)
    rank[n - 1 - _LEAF[ACCEPTED]] = 0          # the accepted slot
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
    for i in np.flatnonzero((best < 0) & positive).tolist():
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
        if not t.isascii():     # int() would read '٣' and '３' as 3
            raise ValueError(t)
        d = int(t)
    except ValueError:
        raise SciltlError(f"--horizon must be a number of steps (ASCII digits) or `inf` "
                          f"(got {text!r})") from None
    if d < 0:
        raise SciltlError(f"--horizon must be at least 0 (got {d})")
    return d


