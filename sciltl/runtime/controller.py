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

from typing import TYPE_CHECKING, Any

import numpy as np

from sciltl.core import display
from sciltl.core.dfa import DFA
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief, _action_index, _obs_index
from sciltl.runtime.labeling_eval import CompiledLabeling, compile_labeling
from sciltl.runtime.limits import EVERY_STEP, MAX_THREADS, MCTSSettings
from sciltl.runtime.product import (RUNNING, Outcome, ProductState, check_compatible,
                                    initial_state, step)

if TYPE_CHECKING:
    from sciltl.runtime.mcts.engine import InitHook, MCTSEngine


class Controller:
    """Plans with MCTS from the current product state ``(b_t, q_t)`` and tracks it online."""

    def __init__(self, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                 sims: int = 2000, depth: int = 20, c: float = 1.0, rollout: str = "uniform",
                 reuse: bool = False, seed: int = 0, time_budget: float | None = None,
                 greedy_eps: float = 0.25, init: "str | InitHook" = "none", n_init: int = 2,
                 horizon_depth: bool = False, horizon: int | None = None,
                 lookahead_eps: float = 0.0, lookahead_steps: int = EVERY_STEP,
                 threads: int = 1, backup_lambda: float = 1.0) -> None:
        """``init``: the node initialisation (``MCTSEngine``'s: 'none', 'lookahead' or a
        callable on ``(belief, q)``); ``horizon``: the steps the run may take, so that with
        ``horizon_depth`` the search at step t looks at most ``horizon - t`` actions ahead;
        ``threads``: trees searched at once per decision, merged at the root
        (``mcts.parallel``; 1 is the one-tree search, bit for bit); ``backup_lambda``: the
        backup's weight of the sampled return (``MCTSEngine``'s; 1 is Algorithm 1's mean)."""
        # numba compiles on import: only when a controller is really made, not at start-up.
        from sciltl.runtime.mcts import engine as mcts
        from sciltl.runtime.mcts.parallel import ParallelEngine

        if not 1 <= int(threads) <= MAX_THREADS:
            raise SciltlError(f"threads must be 1..{MAX_THREADS}, not {threads}")

        self.model = model
        self.cl = labeling if isinstance(labeling, CompiledLabeling) \
            else compile_labeling(labeling, model.n_states)
        self.dfa = dfa
        check_compatible(model, self.cl, dfa)
        self.settings = MCTSSettings(sims=sims, depth=depth, c=c, rollout=rollout, reuse=reuse,
                                     time_budget=time_budget, greedy_eps=greedy_eps,
                                     init=init if isinstance(init, str) else "hook",
                                     n_init=n_init, horizon_depth=horizon_depth,
                                     lookahead_eps=lookahead_eps,
                                     lookahead_steps=lookahead_steps, threads=int(threads),
                                     backup_lambda=float(backup_lambda))
        self.horizon = horizon
        # Each tree holds its share of the simulations.
        opts: dict[str, Any] = dict(
            depth=depth, c=c, rollout=rollout, seed=seed, greedy_eps=greedy_eps,
            capacity=max(1024, 2 * (sims // int(threads)) + 16), init=init, n_init=n_init,
            lookahead_eps=lookahead_eps, lookahead_steps=lookahead_steps,
            backup_lambda=backup_lambda)
        self.engine: "MCTSEngine | ParallelEngine" = (
            mcts.MCTSEngine(model, self.cl, dfa, **opts) if threads == 1
            else ParallelEngine(model, self.cl, dfa, threads=int(threads), **opts))
        self._x: ProductState = initial_state(model, self.cl, dfa)
        self.steps = 0
        self.engine.reset(self._x.belief, self._x.q, self.search_depth)
        self.history: list[tuple[int, int]] = []
        self._value = 0.0
        self._searched = False

    @classmethod
    def from_settings(cls, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                      settings: MCTSSettings, seed: int = 0,
                      horizon: int | None = None) -> "Controller":
        """A controller with the search settings ``settings`` (for a run of ``horizon``
        steps, when known)."""
        s = settings
        return cls(model, labeling, dfa, sims=s.sims, depth=s.depth, c=s.c, rollout=s.rollout,
                   reuse=s.reuse, seed=seed, time_budget=s.time_budget, greedy_eps=s.greedy_eps,
                   init=s.init, n_init=s.n_init, horizon_depth=s.horizon_depth,
                   horizon=horizon, lookahead_eps=s.lookahead_eps,
                   lookahead_steps=s.lookahead_steps, threads=s.threads,
                   backup_lambda=s.backup_lambda)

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

    def root_stats(self) -> dict:
        """The last search's root: visits and values per action, root value, simulations and
        those that reached acceptance (``MCTSEngine.root_stats``)."""
        return self.engine.root_stats()

    @property
    def search_depth(self) -> int:
        """How far the next search looks: ``depth``, or less near the horizon."""
        d = self.settings.depth
        if self.settings.horizon_depth and self.horizon is not None:
            d = min(d, max(1, self.horizon - self.steps))
        return d

    # -- acting ----------------------------------------------------------------------------
    def act(self) -> int:
        """Search from the current product state; return the chosen action's index."""
        if self.done:
            raise SciltlError(f"the run has already stopped ({self.status}); no action to choose")
        s = self.settings
        a = self.engine.search(sims=None if s.time_budget is not None else s.sims,
                               time_budget=s.time_budget, dmax=self.search_depth)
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
            self.engine.advance(a, o, self._x.belief, self._x.q, self.settings.reuse,
                                self.search_depth)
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


def decision_flags(root: dict) -> tuple[bool, bool]:
    """``(blind, unseparated)`` for one decision's root statistics (``root_stats``): blind when
    no simulation reached acceptance; unseparated when the chosen action's estimate is within
    two standard errors of the runner-up's (each ``sqrt((v(1-v) + 1/n) / n)`` over its ``n``
    real visits; the ``1/n`` keeps a value of 0 or 1 from few visits from looking certain).
    A decision whose every simulation reached acceptance is not unseparated: its actions tie
    at 1 and more simulations cannot separate them (it flagged 892 of the drone's 894
    decisions once its search accepted everywhere)."""
    blind = int(root.get("accepting_sims", 1)) == 0
    if int(root.get("sims", 0)) > 0 and int(root.get("accepting_sims", 0)) == int(root["sims"]):
        return blind, False
    tried = [(v, n) for v, n in zip(root["values"], root["visits"]) if v is not None and n > 0]
    if len(tried) < 2:
        return blind, False
    tried.sort(reverse=True)
    (v1, n1), (v2, n2) = tried[0], tried[1]
    se = ((v1 * (1 - v1) + 1 / n1) / n1 + (v2 * (1 - v2) + 1 / n2) / n2) ** 0.5
    return blind, v1 - v2 < 2 * se


def search_warnings(roots: list[dict]) -> list[str]:
    """What to tell the user about a list of decisions' root statistics: how many were blind
    or unseparated, and what to raise (empty when none were)."""
    if not roots:
        return []
    flags = [decision_flags(r) for r in roots]
    n = len(roots)
    blind = sum(b for b, _ in flags)
    close = sum(u and not b for b, u in flags)   # a blind decision is reported as such
    out = []
    if blind:
        out.append(f"{blind} of {n} decisions ({100 * blind / n:.0f}%) were taken with no "
                   "simulation reaching acceptance: the search was blind there; raise --sims "
                   "or --depth (or use --rollout lookahead --init lookahead2, the defaults)")
    if close:
        out.append(f"{close} of {n} decisions ({100 * close / n:.0f}%) chose an action whose "
                   "estimate is within two standard errors of the runner-up's; raise --sims "
                   "(or --time-budget) to separate them")
    return out

