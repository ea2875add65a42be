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
    """A finite POMDP: factored states, CSR transitions per action, dense observations."""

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
    O: np.ndarray                             # float64 (A, S, Z): O[a, s', o]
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
        rows = [("variables", "; ".join(f"{', '.join(ns)} : {d}" for ns, d in groups)),
                ("actions", display.names(self.actions)),
                ("observations", display.names(self.observations)),
                ("initial", f"{display.plural(support, 'state')} with positive probability"),
                ("transitions", f"{nnz} nonzero entries over {self.n_actions} actions")]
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
