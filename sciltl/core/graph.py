"""Graph searches shared by the DFA's and the model's code (core data, no imports above it)."""
from __future__ import annotations

import numpy as np


def steps_back(src: np.ndarray, dst: np.ndarray, n: int, target: np.ndarray) -> np.ndarray:
    """Per node of a graph of ``n`` nodes with edges ``src[k] -> dst[k]``, the fewest edges
    from it to a node of ``target`` (bool (n,)); -1 where none leads there.

    A backward BFS over the edges grouped by target: each level reads only the edges into the
    nodes it reached last, in one gather (a pass over every edge per level cost F[<=10000]'s
    chain ten thousand passes)."""
    order = np.argsort(dst, kind="stable")
    pred = np.asarray(src)[order]                 # edge sources, grouped by target
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=ptr[1:])
    d = np.full(n, -1, dtype=np.int64)
    frontier = np.flatnonzero(target)
    d[frontier] = 0
    k = 0
    while frontier.size:
        k += 1
        starts = ptr[frontier]
        lens = ptr[frontier + 1] - starts
        at = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(int(lens.sum()))
        cand = np.unique(pred[at])
        frontier = cand[d[cand] < 0]
        d[frontier] = k
    return d
