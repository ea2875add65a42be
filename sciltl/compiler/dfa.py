"""The DFA the compiler produces and the runtime consumes: plain arrays.

Contract (shared by both backends, the renderer and the runtime):
- ``props``: the proposition names, in order; letter ``m`` (0 <= m < 2**len(props)) is the set of
  propositions ``i`` with bit ``i`` of ``m`` set.
- ``delta[q, m]``: the successor of state ``q`` on letter ``m`` (complete: every entry is a state).
- ``init``: the initial state (state 0 after canonical numbering); ``accepting[q]``: whether ``q``
  accepts. Words are non-empty traces ``L(b_0) ... L(b_k)``; the initial state itself is never
  accepting (the empty trace is not a trace).
- ``trap``: the rejecting trap (no accepting state reachable), or -1 when there is none.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class DFA:
    props: tuple[str, ...]
    delta: np.ndarray          # int32, shape (n_states, 2**len(props))
    init: int
    accepting: np.ndarray      # bool, shape (n_states,)
    trap: int = -1

    @property
    def n_states(self) -> int:
        return int(self.delta.shape[0])

    @property
    def n_letters(self) -> int:
        return int(self.delta.shape[1])
