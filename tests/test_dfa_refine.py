"""The fast paths of DFA minimization against the plain algorithm they replace.

``_refine`` groups states by a row hash, verified, in slices of letters; ``canonical_order``
looks only where a row changes target. Both must give exactly what the plain versions give:
a whole-row ``np.unique`` and a BFS over every letter."""
from __future__ import annotations

import numpy as np
import pytest

from sciltl.core import dfa as D


def _plain_refine(block: np.ndarray, d: np.ndarray) -> np.ndarray:
    sig = np.concatenate([block[:, None], block[d]], axis=1)
    return np.unique(sig, axis=0, return_inverse=True)[1].ravel()


def _plain_order(delta: np.ndarray, init: int) -> list[int]:
    order, seen, i = [init], {init}, 0
    while i < len(order):
        for t in delta[order[i]].tolist():
            if t not in seen:
                seen.add(t)
                order.append(t)
        i += 1
    return order


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal as equivalence relations (group ids may differ)."""
    pairs = set(zip(a.tolist(), b.tolist()))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


def _random_dfa(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = int(rng.integers(1, 40))
    letters = 1 << int(rng.integers(0, 6))
    # Few distinct targets per row, in runs, as in automata over wide alphabets; some rows
    # fully random.
    delta = rng.integers(0, n, size=(n, letters))
    for s in range(n):
        if rng.random() < 0.6:
            delta[s] = np.repeat(rng.integers(0, n, size=4), -(-letters // 4))[:letters]
    block = rng.integers(0, 3, size=n)
    return delta, block


@pytest.mark.parametrize("weights", ["random", "colliding"])
@pytest.mark.parametrize("slice_entries", [1 << 23, 7])
def test_refine_matches_the_plain_round(monkeypatch, weights, slice_entries):
    monkeypatch.setattr(D, "_REFINE_ENTRIES", slice_entries)
    if weights == "colliding":
        # Every row hashes alike: the verification must catch it and group exactly.
        monkeypatch.setattr(D, "_hash_weights", lambda n: np.zeros(n, dtype=np.uint64))
    rng = np.random.default_rng(7)
    for _ in range(300):
        delta, block = _random_dfa(rng)
        got = D._refine(block, delta, None)
        assert _same_partition(got, _plain_refine(block, delta))


def test_canonical_order_matches_a_bfs_over_every_letter():
    rng = np.random.default_rng(11)
    for _ in range(300):
        delta, _ = _random_dfa(rng)
        init = int(rng.integers(0, delta.shape[0]))
        assert D.canonical_order(delta, init).tolist() == _plain_order(delta, init)


def test_minimized_is_unchanged_by_slicing_and_collisions(monkeypatch):
    rng = np.random.default_rng(3)
    cases = [_random_dfa(rng) for _ in range(100)]
    ref = [D.minimize_arrays(d, b % 2 == 0, 0) for d, b in cases]
    monkeypatch.setattr(D, "_REFINE_ENTRIES", 5)
    monkeypatch.setattr(D, "_hash_weights", lambda n: np.ones(n, dtype=np.uint64))
    for (d, b), (rd, ra) in zip(cases, ref):
        gd, ga = D.minimize_arrays(d, b % 2 == 0, 0)
        assert np.array_equal(gd, rd) and np.array_equal(ga, ra)
