"""Closed-loop runs: MCTS decides, the model plays the environment, statistics over many runs.

A run draws the hidden state from ``s_init``, then repeats: the controller searches and acts,
the model samples ``s' ~ T(s, a, ·)`` and ``o ~ O(a, s', ·)``, the controller updates its
exact belief and DFA state. It ends in one of ``OUTCOMES`` (``sciltl.runtime.product``):
``accepted`` (acceptance), ``violated`` (the DFA's trap), ``stuck`` (no action allowed in every
state of the belief) or ``timeout`` (``horizon`` actions).

Run ``i`` of an experiment with seed ``seed`` takes its random streams from
``SeedSequence(seed, spawn_key=(i, 0))`` (environment) and ``(i, 1)`` (MCTS), so runs are
independent of each other and of how they are spread over processes: ``jobs=N`` or a Dask
cluster gives the same results as ``jobs=1``.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import Generic, TypeVar, overload

import numpy as np

from sciltl.core import display
from sciltl.core.dfa import DFA
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.controller import Controller
from sciltl.runtime.labeling_eval import CompiledLabeling, compile_labeling
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.product import OUTCOMES, STUCK, TIMEOUT, Outcome

__all__ = ["OUTCOMES", "EpisodeResult", "run_episode", "warm_up"]

# The type of a run's ``index``: ``int`` for run ``i`` of an experiment (what ``iter_episodes``
# yields and a run folder holds), ``None`` for a run of its own.
IndexT = TypeVar("IndexT", bound=int | None, covariant=True)


@dataclass
class EpisodeResult(Generic[IndexT]):
    """One closed-loop run: how it ended and what happened at every step. ``index`` is the
    run's number in its experiment, None for a ``run_episode`` without one."""

    seed: int
    index: IndexT
    outcome: Outcome                # one of OUTCOMES
    steps: int                      # actions taken
    actions: list[int] = field(default_factory=list)
    observations: list[int] = field(default_factory=list)
    states: list[int] = field(default_factory=list)        # hidden states s_0 … s_steps
    binf: list[float] = field(default_factory=list)        # ‖b_t‖∞ for t = 0 … steps
    decision_times: list[float] = field(default_factory=list)   # seconds per act()
    values: list[float] = field(default_factory=list)      # root estimate at each decision
    sims: list[int] = field(default_factory=list)          # simulations at each decision
    # the root at each decision: visits and values per action, root value, simulations and
    # those that reached acceptance (Controller.root_stats)
    roots: list[dict] = field(default_factory=list)

    def as_dict(self) -> dict:
        """The run as plain data (the outcome is a ``str``)."""
        return asdict(self)

    def __repr__(self) -> str:
        """How the run went, in a few lines (the per-step lists and search roots left out)."""
        run = "a run" if self.index is None else f"run {self.index}"
        rows = [("actions", display.names(self.actions, limit=12)),
                ("observations", display.names(self.observations, limit=12))]
        if self.binf:
            rows.append(("max belief", f"{self.binf[0]:.3f} at the start, "
                                       f"{self.binf[-1]:.3f} at the end"))
        if self.decision_times:
            mean = 1e3 * sum(self.decision_times) / len(self.decision_times)
            rows.append(("time per decision", f"{mean:.2f} ms mean"))
        return display.text(f"EpisodeResult: {run}, {self.outcome} after "
                            f"{display.plural(self.steps, 'step')} (seed {self.seed})", rows)


def _streams(seed: int, index: int | None) -> tuple[np.random.Generator, int]:
    key = () if index is None else (int(index),)
    env = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key + (0,)))
    planner = int(np.random.SeedSequence(seed, spawn_key=key + (1,))
                  .generate_state(1, np.uint64)[0])
    return env, planner


def _sample_next(model: Model, rng: np.random.Generator, s: int, a: int) -> tuple[int, int]:
    lo, hi = int(model.T_indptr[a][s]), int(model.T_indptr[a][s + 1])
    probs = model.T_probs[a][lo:hi]
    k = int(rng.choice(hi - lo, p=probs / probs.sum()))
    s2 = int(model.T_indices[a][lo + k])
    # The row laid out over all Z observations, as the dense table held it: the same draw
    # bit for bit (Z floats a step, not A·S·Z).
    ix, p = model.obs_row(a, s2)
    row = np.zeros(model.n_obs)
    row[ix] = p
    o = int(rng.choice(row.shape[0], p=row / row.sum()))
    return s2, o


@overload
def run_episode(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                settings: MCTSSettings | None = ..., seed: int = ..., horizon: int = ...,
                index: None = ...) -> EpisodeResult[None]: ...
@overload
def run_episode(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                settings: MCTSSettings | None = ..., seed: int = ..., horizon: int = ..., *,
                index: int) -> EpisodeResult[int]: ...
@overload
def run_episode(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                settings: MCTSSettings | None = ..., seed: int = ..., horizon: int = ...,
                index: int | None = ...) -> EpisodeResult[int | None]: ...
def run_episode(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                settings: MCTSSettings | None = None, seed: int = 0, horizon: int = 100,
                index: int | None = None) -> EpisodeResult[int | None]:
    """One closed-loop run (see the module docstring); ``index`` selects run ``i`` of an
    experiment's seed."""
    settings = settings or MCTSSettings()
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    env, planner_seed = _streams(seed, index)
    s = int(env.choice(model.n_states, p=model.init / model.init.sum()))
    ctl = Controller.from_settings(model, cl, dfa, settings, seed=planner_seed, horizon=horizon)
    res = EpisodeResult(seed=int(seed), index=index, outcome=TIMEOUT, steps=0,
                        states=[s], binf=[ctl.belief.max_prob()])
    for _ in range(horizon):
        if ctl.done:
            break
        t0 = time.perf_counter()
        try:
            a = ctl.act()
        except SciltlError:
            res.outcome = STUCK
            return res
        res.decision_times.append(time.perf_counter() - t0)
        res.values.append(ctl.value)
        res.sims.append(ctl.engine.last_sims)
        res.roots.append(ctl.root_stats())
        s, o = _sample_next(model, env, s, a)
        ctl.observe(a, o)
        res.actions.append(a)
        res.observations.append(o)
        res.states.append(s)
        res.binf.append(ctl.belief.max_prob())
        res.steps += 1
    if ctl.done:
        res.outcome = ctl.status         # accepted or violated
    return res


def warm_up(model: Model, cl: CompiledLabeling, dfa: DFA, settings: MCTSSettings) -> None:
    """Compile (or load from numba's cache) the search code before any decision is timed;
    forked workers inherit it. Draws from a generator of its own: no run's result changes."""
    ctl = Controller.from_settings(model, cl, dfa, replace(settings, sims=1, time_budget=None,
                                                           reuse=False), seed=0)
    if not ctl.done:
        try:
            ctl.act()
        except SciltlError:
            pass   # a stuck prior belief: run_episode reports it
