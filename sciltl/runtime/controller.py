"""The online controller: MCTS decisions on the product belief MDP, fed real observations.

    ctl = Controller(model, labeling, dfa, sims=2000, depth=20, seed=0)
    while not ctl.done:
        a = ctl.act()                       # action index; ctl.model.actions[a] is its name
        o = environment.step(a)             # an observation index or name
        ctl.observe(a, o)                   # exact belief update, DFA step
    ctl.status                              # 'accepted' or 'violated' (product.Outcome)

The numba engine (``sciltl.runtime.mcts.engine``) is imported on first use, so importing this module
stays cheap for commands that never plan.
"""
from __future__ import annotations

import numpy as np

from sciltl.core import display
from sciltl.core.dfa import DFA
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief, _action_index, _obs_index
from sciltl.runtime.labeling_eval import CompiledLabeling, compile_labeling
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.product import (RUNNING, Outcome, ProductState, check_compatible,
                                    initial_state, step)


class Controller:
    """Plans with MCTS from the current product state ``(b_t, q_t)`` and tracks it online."""

    def __init__(self, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                 sims: int = 2000, depth: int = 20, c: float = 1.0, rollout: str = "uniform",
                 reuse: bool = False, seed: int = 0, time_budget: float | None = None,
                 greedy_eps: float = 0.25) -> None:
        # numba compiles on import: only when a controller is really made, not at start-up.
        from sciltl.runtime.mcts import engine as mcts

        self.model = model
        self.cl = labeling if isinstance(labeling, CompiledLabeling) \
            else compile_labeling(labeling, model.n_states)
        self.dfa = dfa
        check_compatible(model, self.cl, dfa)
        self.settings = MCTSSettings(sims=sims, depth=depth, c=c, rollout=rollout, reuse=reuse,
                                     time_budget=time_budget, greedy_eps=greedy_eps)
        self.engine = mcts.MCTSEngine(model, self.cl, dfa, depth=depth, c=c, rollout=rollout,
                                      seed=seed, greedy_eps=greedy_eps,
                                      capacity=max(1024, 2 * sims + 16))
        self._x: ProductState = initial_state(model, self.cl, dfa)
        self.engine.reset(self._x.belief, self._x.q)
        self.steps = 0
        self.history: list[tuple[int, int]] = []
        self._value = 0.0
        self._searched = False

    @classmethod
    def from_settings(cls, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                      settings: MCTSSettings, seed: int = 0) -> "Controller":
        """A controller with the search settings ``settings``."""
        s = settings
        return cls(model, labeling, dfa, sims=s.sims, depth=s.depth, c=s.c, rollout=s.rollout,
                   reuse=s.reuse, seed=seed, time_budget=s.time_budget, greedy_eps=s.greedy_eps)

    # -- state -----------------------------------------------------------------------------
    @property
    def belief(self) -> SparseBelief:
        """The current exact belief ``b_t`` (on its support)."""
        return self._x.belief

    @property
    def q(self) -> int:
        """The current DFA state ``q_t`` (it has read ``L(b_0) … L(b_t)``)."""
        return self._x.q

    @property
    def status(self) -> Outcome:
        """'running', 'accepted' (objective met) or 'violated' (the DFA's trap: it can no
        longer be met). ``stuck`` and ``timeout`` are for the loop that drives the controller:
        ``act`` raises ``SciltlError`` when no action is available."""
        return self._x.status

    @property
    def done(self) -> bool:
        """Whether the run has stopped (accepted or violated)."""
        return self._x.status != RUNNING

    @property
    def value(self) -> float:
        """The root estimate ``max_a V̂(h, a)`` of the last search (0 before any)."""
        return self._value

    def action_values(self) -> np.ndarray:
        """The root's action value estimates of the last search."""
        return self.engine.action_values()

    def action_counts(self) -> np.ndarray:
        """The root's visit counts per action of the last search."""
        return self.engine.action_counts()

    # -- acting ----------------------------------------------------------------------------
    def act(self) -> int:
        """Search from the current product state; return the chosen action's index."""
        if self.done:
            raise SciltlError(f"the run has already stopped ({self.status}); no action to choose")
        s = self.settings
        a = self.engine.search(sims=None if s.time_budget is not None else s.sims,
                               time_budget=s.time_budget)
        if a < 0:
            raise SciltlError("no action is available in every state the belief allows "
                              "(the model marks them all unavailable somewhere in its support)")
        self._value = self.engine.root_value
        self._searched = True
        return a

    def act_name(self) -> str:
        """``act``, as the action's name."""
        return self.model.actions[self.act()]

    def observe(self, action: int | str, observation: int | str) -> Outcome:
        """Advance the belief and the DFA by a real ``(action, observation)``; returns the
        status. An observation impossible under the model raises ``SciltlError`` naming it."""
        if self.done:
            raise SciltlError(f"the run has already stopped ({self.status}); "
                              "no further observation can be taken")
        a = _action_index(self.model, action)
        o = _obs_index(self.model, observation)
        self._x = step(self.model, self.cl, self.dfa, self._x, a, o)
        self.steps += 1
        self.history.append((a, o))
        if not self.done:
            self.engine.advance(a, o, self._x.belief, self._x.q, self.settings.reuse)
        return self.status

    # -- display -----------------------------------------------------------------------------
    def summary_rows(self) -> list[tuple[str, str]]:
        """The rows of the short summary: the search settings, where the run is (step, status,
        DFA state), the belief's most likely states and the last actions and observations."""
        m, st = self.model, self.settings
        search = (f"time budget {st.time_budget:g} s" if st.time_budget is not None
                  else f"sims={st.sims}")
        rows = [("search", f"{search}, depth={st.depth}, c={st.c:g}, rollout={st.rollout}"),
                ("step", str(self.steps)),
                ("status", str(self.status)), ("DFA state", str(self.q))]
        b = self.belief
        top = np.argsort(-b.p, kind="stable")[:3]
        rows.append(("belief", f"{display.plural(int(b.idx.size), 'state')} in its support; "
                     + ", ".join(f"{m.state_name(int(b.idx[k]))}: {b.p[k]:.3f}" for k in top)))
        if self._searched:
            rows.append(("last search", f"root value {self.value:.3f}"))
        if self.history:
            rows.append(("history", display.names(
                (f"{m.actions[a]}/{m.observations[o]}" for a, o in self.history[-8:]),
                limit=8) + (" (the last 8)" if len(self.history) > 8 else "")))
        return rows

    def _title(self) -> str:
        return (f"Controller for {self.model.name!r} "
                f"(DFA of {display.plural(self.dfa.n_states, 'state')})")

    def __repr__(self) -> str:
        return display.text(self._title(), self.summary_rows())

    def _repr_html_(self) -> str:
        return display.to_html(self._title(), self.summary_rows())
