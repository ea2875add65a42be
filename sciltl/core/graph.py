"""Graph searches shared by the DFA's and the model's code (core data, no imports above it)."""
from __future__ import annotations

import numpy as np


def row_entries(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the entries of the CSR rows ``rows`` are, row after row (``indptr[r]`` to
    ``indptr[r + 1]`` for each ``r``, concatenated), and each row's length: one gather, no
    Python loop."""
    starts = indptr[rows]
    lens = indptr[rows + 1] - starts
    return np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(int(lens.sum())), lens


def by_target(src: np.ndarray, dst: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges ``src[k] -> dst[k]`` of a graph of ``n`` nodes grouped by target: ``(pred,
    ptr)``, the sources of the edges into node ``v`` being ``pred[ptr[v]:ptr[v + 1]]``. One
    sort, which serves any number of ``steps_back`` searches over the same graph."""
    order = np.argsort(dst, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=ptr[1:])
    return np.asarray(src)[order], ptr


def steps_back(grouped: tuple[np.ndarray, np.ndarray], target: np.ndarray) -> np.ndarray:
    """Per node of the graph ``grouped`` (``by_target``'s), the fewest edges from it to a node
    of ``target`` (bool (n,)); -1 where none leads there.

    A backward BFS: each level reads only the edges into the nodes it reached last, in one
    gather (a pass over every edge per level cost F[<=10000]'s chain ten thousand passes)."""
    pred, ptr = grouped
    d = np.full(len(ptr) - 1, -1, dtype=np.int64)
    frontier = np.flatnonzero(target)
    d[frontier] = 0
    k = 0
    while frontier.size:
        k += 1
        at, _ = row_entries(ptr, frontier)
        cand = np.unique(pred[at])
        frontier = cand[d[cand] < 0]
        d[frontier] = k
    return d
