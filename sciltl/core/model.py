"""A POMDP as arrays: what every loader produces and every solver reads.

States are records of finite-domain variables: ``values[s, v]`` is the index, into
``domains[v]``, of variable ``v``'s value in state ``s``. An explicit model (listed states, a
``.POMDP`` file) has one variable whose domain is the state names.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sciltl.core import display

ROW_TOL = 1e-9


@dataclass
class Model:
    """A finite POMDP: factored states; transitions and observations as CSR rows per action,
    so that storage follows the non-zeros, never ``A·S·S`` or ``A·S·Z``."""

    name: str
    var_names: tuple[str, ...]
    domains: tuple[tuple[Any, ...], ...]     # per variable: its values (ints or names)
    values: np.ndarray                        # int32 (S, V): index into domains[v]
    actions: tuple[str, ...]
    observations: tuple[str, ...]
    # Transitions, CSR per action: successors of s under a are
    # T_indices[a][T_indptr[a][s]:T_indptr[a][s+1]] with probabilities T_probs[a][same slice].
    T_indptr: np.ndarray                      # int64 (A, S+1)
    T_indices: list[np.ndarray]               # per action, int32
    T_probs: list[np.ndarray]                 # per action, float64
    # Observations, CSR per action in the same way: the observations o with O(a, s', o) > 0 are
    # O_indices[a][O_indptr[a][s']:O_indptr[a][s'+1]] (ascending), with O_probs[a][same slice].
    O_indptr: np.ndarray                      # int64 (A, S+1)
    O_indices: list[np.ndarray]               # per action, int32
    O_probs: list[np.ndarray]                 # per action, float64, > 0
    init: np.ndarray                          # float64 (S,)
    # available[a, s] is False where the model says explicitly that a is unavailable in s.
    available: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        """Number of states, S."""
        return int(self.values.shape[0])

    @property
    def n_actions(self) -> int:
        """Number of actions, A."""
        return len(self.actions)

    @property
    def n_obs(self) -> int:
        """Number of observations, Z."""
        return len(self.observations)

    @property
    def obs_nnz(self) -> int:
        """Stored observation probabilities, all actions together."""
        return sum(int(len(ix)) for ix in self.O_indices)

    def obs_row(self, a: int, s: int) -> tuple[np.ndarray, np.ndarray]:
        """``(observations, probabilities)`` of positive ``O(a, s, ·)``, observations
        ascending (views into the CSR)."""
        lo, hi = int(self.O_indptr[a][s]), int(self.O_indptr[a][s + 1])
        return self.O_indices[a][lo:hi], self.O_probs[a][lo:hi]

    def obs_prob(self, a: int, s: int, o: int) -> float:
        """``O(a, s, o)``."""
        ix, p = self.obs_row(a, s)
        k = int(np.searchsorted(ix, o))
        return float(p[k]) if k < ix.size and ix[k] == o else 0.0

    def state_name(self, s: int) -> str:
        """A readable name: the single variable's value, or ``(v1=.., v2=..)``."""
        vals = [self.domains[v][self.values[s, v]] for v in range(len(self.var_names))]
        if len(vals) == 1:
            return str(vals[0])
        return "(" + ", ".join(f"{n}={x}" for n, x in zip(self.var_names, vals)) + ")"

    # -- display -------------------------------------------------------------------------
    def summary_rows(self) -> list[tuple[str, str]]:
        """The rows of the short summary: variables, actions, observations, initial support,
        transitions."""
        groups: list[tuple[list[str], str]] = []
        for n, dom in zip(self.var_names, self.domains):
            d = display.domain(dom)
            if groups and groups[-1][1] == d:
                groups[-1][0].append(n)
            else:
                groups.append(([n], d))
        support = int((self.init > 0).sum())
        nnz = sum(int(len(ix)) for ix in self.T_indices)
        onz = self.obs_nnz
        rows = [("variables", "; ".join(f"{', '.join(ns)} : {d}" for ns, d in groups)),
                ("actions", display.names(self.actions)),
                ("observations", display.names(self.observations)),
                ("initial", f"{display.plural(support, 'state')} with positive probability"),
                ("transitions", f"{nnz} nonzero entries over {self.n_actions} actions"),
                ("observation table", f"{onz} nonzero entries")]
        if self.available is not None and not self.available.all():
            rows.append(("unavailable", f"{int((~self.available).sum())} (action, state) pairs"))
        return rows

    def _title(self) -> str:
        return (f"Model {self.name!r}: {display.plural(self.n_states, 'state')}, "
                f"{display.plural(self.n_actions, 'action')}, "
                f"{display.plural(self.n_obs, 'observation')}")

    def __repr__(self) -> str:
        return display.text(self._title(), self.summary_rows())

    def _repr_html_(self) -> str:
        return display.to_html(self._title(), self.summary_rows())


def csr_rows(n_actions: int, n_rows: int, a: np.ndarray, row: np.ndarray, col: np.ndarray,
             p: np.ndarray) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """CSR rows per action from the entries ``(a[k], row[k], col[k]) = p[k]``: ``(indptr
    (A, rows+1) int64, indices per action int32, probabilities per action float64)``.

    Zeros are dropped; within a row the columns come out ascending. An entry given twice is
    summed, in the order given (as ``np.add.at`` on a dense table would), so a reader that
    accumulates gets the bits a dense accumulation gave. Costs ``O(entries log entries)``:
    nothing here is dense in the columns."""
    a = np.asarray(a, np.int64)
    row = np.asarray(row, np.int64)
    col = np.asarray(col, np.int64)
    p = np.asarray(p, np.float64)
    key = (a * n_rows + row) * (int(col.max()) + 1 if col.size else 1) + col
    ukey, inv = np.unique(key, return_inverse=True)
    val = np.bincount(inv.ravel(), weights=p, minlength=ukey.size)
    keep = val != 0.0
    ukey, val = ukey[keep], val[keep]
    width = int(col.max()) + 1 if col.size else 1
    ar = ukey // width
    cols = (ukey - ar * width).astype(np.int32)
    ua = ar // n_rows
    counts = np.bincount(ar, minlength=n_actions * n_rows).reshape(n_actions, n_rows)
    indptr = np.zeros((n_actions, n_rows + 1), np.int64)
    np.cumsum(counts, axis=1, out=indptr[:, 1:])
    cut = np.searchsorted(ua, np.arange(n_actions + 1))
    return (indptr, [cols[cut[i]:cut[i + 1]] for i in range(n_actions)],
            [val[cut[i]:cut[i + 1]] for i in range(n_actions)])


def obs_from_dense(O: np.ndarray) -> dict[str, Any]:
    """The CSR observation fields of a ``Model`` from a dense ``(A, S, Z)`` table: for the
    small hand-made models of tests and examples; no reader builds the dense table."""
    O = np.asarray(O, np.float64)
    a, s, o = np.nonzero(O)
    indptr, idx, p = csr_rows(O.shape[0], O.shape[1], a, s, o, O[a, s, o])
    return {"O_indptr": indptr, "O_indices": idx, "O_probs": p}
