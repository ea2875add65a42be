"""Several cores for one decision: root-parallel search, shared-nothing trees merged at the root.

``ParallelEngine(threads=N)`` holds ``N`` ``MCTSEngine`` trees of the same product MDP, each
with its own generator (thread 0 the engine's own seed, thread ``i`` a seed derived from
``(seed, i)``), its own scratch arrays and its own tree; only the read-only model, labeling,
DFA and heuristic arrays are shared. A decision's simulations are split between the trees
(``sims // N`` each, the first ``sims % N`` one more), every tree searches in its own Python
thread (``kernels._search`` releases the GIL: ``nogil=True``; so does its ahead-of-time build,
``aot_build``), and the root statistics are merged: per root action the visits add up and
the values are the visit-weighted mean of the trees' values (the mean return over all the
simulations that tried it). The choice is
``MCTSEngine.best_action``'s rule on the merged root.

Why root parallelism: the trees share nothing while they search, so there is no lock, no
atomic update and no false sharing in the hot loop, and each tree's result is a pure function
of its seed and its share of the simulations: the decision is reproducible for a given ``N``
(not across different ``N``). Tree parallelism (one tree, several threads) would need atomic
visit counts and virtual loss on every node and gives up reproducibility. What root
parallelism costs: the trees repeat each other's shallow work (each expands the root's
children itself), so ``N`` trees of ``sims / N`` simulations are a little less deep than one
of ``sims``; docs/performance.md measures the throughput and the drone's success rate.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.labeling_eval import CompiledLabeling
from sciltl.runtime.limits import MAX_THREADS
from sciltl.runtime.mcts.engine import MCTSEngine


def thread_seed(seed: int, index: int) -> int:
    """The seed of tree ``index`` of a search seeded ``seed``: ``seed`` itself for tree 0 (so
    one thread is today's search), a splitmix64 mix of both for the others."""
    if index == 0:
        return int(seed)
    mask = (1 << 64) - 1
    z = (int(seed) * 0x9E3779B97F4A7C15 + (index + 1) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


def split(total: int, parts: int) -> list[int]:
    """``total`` simulations over ``parts`` trees: ``total // parts`` each, the first
    ``total % parts`` one more."""
    q, r = divmod(int(total), int(parts))
    return [q + (i < r) for i in range(parts)]


def merge_roots(counts: list[np.ndarray], values: list[np.ndarray],
                priors: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The merged root of several trees: per action the summed visits (pseudo-visits of a
    prior included, as each tree's running mean includes them), the visit-weighted mean value
    and the summed pseudo-visits. An action no tree visited keeps value 0."""
    N = np.sum(counts, axis=0)
    W = np.sum([n * v for n, v in zip(counts, values)], axis=0)
    V = np.divide(W, N, out=np.zeros(N.shape), where=N > 0)
    return N.astype(np.int64), V, np.sum(priors, axis=0).astype(np.int64)


class ParallelEngine:
    """``MCTSEngine``'s interface over ``threads`` trees searched at once (module docstring).
    ``threads=1`` is not this class: the controller then uses ``MCTSEngine`` itself."""

    def __init__(self, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                 threads: int = 2, seed: int = 0, **kw: Any) -> None:
        """``kw``: ``MCTSEngine``'s settings, the same for every tree."""
        if not 1 <= int(threads) <= MAX_THREADS:
            raise ValueError(f"threads must be 1..{MAX_THREADS}")
        self.threads = int(threads)
        first = MCTSEngine(model, labeling, dfa, seed=thread_seed(seed, 0), **kw)
        self.engines = [first] + [
            MCTSEngine(model, first.cl, dfa, seed=thread_seed(seed, i), shared=first, **kw)
            for i in range(1, self.threads)]
        self._pool = ThreadPoolExecutor(max_workers=self.threads,
                                        thread_name_prefix="sciltl-search")
        self.A = first.A
        self.total_sims = 0
        self.last_sims = 0
        self.last_wins = 0

    def close(self) -> None:
        """Stop the worker threads (also at garbage collection)."""
        self._pool.shutdown(wait=False)

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    # -- the trees -------------------------------------------------------------------------
    def reset(self, belief: SparseBelief, q: int, dmax: int | None = None) -> None:
        """Fresh trees at the product state ``(belief, q)`` (``MCTSEngine.reset``)."""
        for e in self.engines:
            e.reset(belief, q, dmax)

    def advance(self, a: int, o: int, belief: SparseBelief, q: int, reuse: bool,
                dmax: int | None = None) -> bool:
        """Move every tree's root (``MCTSEngine.advance``); whether all kept a subtree."""
        kept = [e.advance(a, o, belief, q, reuse, dmax) for e in self.engines]
        return all(kept)

    # -- search ----------------------------------------------------------------------------
    def search(self, sims: int | None = 2000, time_budget: float | None = None,
               dmax: int | None = None) -> int:
        """``MCTSEngine.search`` with the simulations split over the trees (or each tree given
        the whole time budget), all searching at once; returns the merged root's choice."""
        if sims is None and time_budget is None:
            raise ValueError("give a number of simulations or a time budget")
        shares = split(sims, self.threads) if sims is not None else [None] * self.threads
        futures = [self._pool.submit(e.search, n, time_budget, dmax)
                   for e, n in zip(self.engines, shares) if n is None or n > 0]
        for f in futures:
            f.result()
        self.last_sims = sum(e.last_sims for e in self.engines)
        self.last_wins = sum(e.last_wins for e in self.engines)
        self.total_sims += self.last_sims
        return self.best_action()

    def _merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        es = self.engines
        return merge_roots([e._tree.act_N[:self.A] for e in es],
                           [e._tree.act_V[:self.A] for e in es], [e.prior_counts() for e in es])

    # -- results ---------------------------------------------------------------------------
    @property
    def root_status(self) -> int:
        """The root's ``ST_*`` code (the same in every tree)."""
        return self.engines[0].root_status

    @property
    def n_nodes(self) -> int:
        """Nodes in all the trees."""
        return sum(e.n_nodes for e in self.engines)

    @property
    def tree_nbytes(self) -> int:
        """Bytes held by all the trees' arrays."""
        return sum(e.tree_nbytes for e in self.engines)

    def prior_counts(self) -> np.ndarray:
        """The pseudo-visits the merged root's actions started with."""
        return self._merged()[2]

    def action_counts(self) -> np.ndarray:
        """``N(root, a)`` per action, summed over the trees."""
        return self._merged()[0]

    def action_values(self) -> np.ndarray:
        """The merged ``V̂(root, a)`` (nan for actions never tried or not allowed)."""
        N, V, _ = self._merged()
        v = V.copy()
        v[(N == 0) | (self.engines[0]._tree.act_ok[:self.A] == 0)] = np.nan
        return v

    def best_action(self) -> int:
        """``MCTSEngine.best_action``'s rule on the merged root."""
        N, V, P = self._merged()
        return MCTSEngine._best(N - P, V, self.engines[0]._tree.act_ok[:self.A] == 1,
                                self.engines[0].tie_values)

    @property
    def root_value(self) -> float:
        """The merged estimate of the chosen action (0 before any search)."""
        N, V, P = self._merged()
        a = self.best_action()
        if a < 0 or N[a] - P[a] <= 0:
            return 0.0
        return float(V[a])

    def root_stats(self) -> dict:
        """``MCTSEngine.root_stats`` of the merged root."""
        N, V, P = self._merged()
        return MCTSEngine._stats(N - P, V, self.engines[0]._tree.act_ok[:self.A] == 1,
                                 self.root_value, self.last_sims, self.last_wins)
