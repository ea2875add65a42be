"""The search's backup (``backup_lambda``, MaxMCTS(λ)): Algorithm 1's mean of returns at 1,
the best simulated mean of the node below mixed in under 1 (docs/quality.md, eighth round)."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from drone_fixture import dense_model
from sciltl.cli.common import add_planner, settings_of
from sciltl.core.dfa import DFA
from sciltl.core.labels import LinearAtom, Labeling
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.mcts.engine import MCTSEngine
from sciltl.runtime.product import initial_state, step


def _fork():
    """States 0 (start), 1 (the fork), 2 (goal), 3 (lost), actions x and y, no observation:
    x leads 0 → 1 → 2, y leads anywhere to 3; 2 and 3 absorb. ``F P(s = 2) > 0.5``: from the
    start, x then x accepts surely, and everything else never does."""
    T = np.zeros((2, 4, 4))
    T[0] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    T[1, :, 3] = 1.0
    T[1, 2] = [0, 0, 1, 0]
    O = np.ones((2, 4, 1))
    m = dense_model(T, O, np.array([1.0, 0, 0, 0]), actions=("x", "y"))
    lab = Labeling([LinearAtom(np.array([2], np.int64), np.ones(1), ">", 0.5)],
                   [("atom", 0)], ["goal"])
    dfa = DFA(props=("goal",), delta=np.array([[0, 1], [1, 1]], dtype=np.int32), init=0,
              accepting=np.array([False, True]), trap=-1)
    return m, compile_labeling(lab, 4), dfa


def _searched(lam: float, sims: int = 200, **kw) -> MCTSEngine:
    m, cl, dfa = _fork()
    eng = MCTSEngine(m, cl, dfa, depth=2, c=1.0, seed=5, backup_lambda=lam, **kw)
    x = initial_state(m, cl, dfa)
    eng.reset(x.belief, x.q)
    eng.search(sims)
    return eng


def _fork_node(eng: MCTSEngine) -> int:
    child = eng._find_child(0, 0, 0)
    assert child > 0
    return child


@pytest.mark.parametrize("kw", [{}, dict(rollout="lookahead", init="lookahead")])
def test_the_max_backup_reads_what_the_best_plan_is_worth(kw):
    """Root action x is worth 1. Algorithm 1's mean counts every simulation that explored y
    at the fork (worth 0) against it; with λ = 0 each simulation through the fork passes up
    the fork's best simulated mean, which is 1 from the first time x was tried there, so
    only the simulations before that (at most the first two) can read less."""
    eng = _searched(0.0, **kw)
    t, fork, A = eng._tree, _fork_node(eng), 2
    n_x = int(t.act_n[0])
    assert n_x > 50
    assert float(t.act_R[fork * A + 0]) == 1.0 and float(t.act_R[fork * A + 1]) == 0.0
    assert float(t.act_R[0]) >= (n_x - 2) / n_x
    mean = _searched(1.0, **kw)
    tm, fm = mean._tree, _fork_node(mean)
    explored_y = int(tm.act_n[fm * A + 1])
    assert explored_y > 0
    # the mean: every return through x, of which those that took y at the fork were 0
    assert float(tm.act_R[0]) <= 1.0 - (explored_y - 1) / int(tm.act_n[0])


def test_a_mixed_backup_lies_between_the_mean_and_the_max():
    lo, mid, hi = (float(_searched(lam)._tree.act_R[0]) for lam in (1.0, 0.5, 0.0))
    assert lo < mid < hi


def test_the_simulated_statistics_leave_the_prior_out():
    """``act_N`` / ``act_V`` carry the prior's pseudo-visits (what UCB1 reads); ``act_n`` /
    ``act_R`` only the simulations, which is what the backup takes the best of."""
    eng = _searched(0.5, sims=100, rollout="lookahead", init="lookahead", n_init=10)
    t, n = eng._tree, eng.n_nodes * eng.A
    sims = t.act_n[:n].astype(np.int64)
    assert (t.act_N[:n] - sims >= 0).all()
    assert int(t.act_n[:2].sum()) == 100 and int(t.act_N[:2].sum()) == 120
    # a node's pseudo-visits are the same n_init for each of its allowed actions
    prior = (t.act_N[:n] - sims).reshape(-1, 2)
    assert set(prior.ravel().tolist()) <= {0, 10}


def test_a_kept_subtree_keeps_its_simulated_statistics():
    m, cl, dfa = _fork()
    eng = MCTSEngine(m, cl, dfa, depth=2, seed=5, backup_lambda=0.0)
    x = initial_state(m, cl, dfa)
    eng.reset(x.belief, x.q)
    eng.search(200)
    fork = _fork_node(eng)
    before = (eng._tree.act_n[fork * 2:fork * 2 + 2].tolist(),
              eng._tree.act_R[fork * 2:fork * 2 + 2].tolist())
    y = step(m, cl, dfa, x, 0, 0)
    assert eng.advance(0, 0, y.belief, y.q, reuse=True)
    assert (eng._tree.act_n[:2].tolist(), eng._tree.act_R[:2].tolist()) == before


def test_backup_lambda_is_checked_and_algorithm_1_keeps_the_mean():
    m, cl, dfa = _fork()
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="backup_lambda"):
            MCTSEngine(m, cl, dfa, backup_lambda=bad)
    assert MCTSSettings.paper().backup_lambda == 1.0
    assert MCTSSettings().backup_lambda == 0.5
    p = argparse.ArgumentParser()
    add_planner(p)
    base = ["--rollout", "uniform", "--init", "none"]
    assert settings_of(p.parse_args(base)).backup_lambda == 1.0
    assert settings_of(p.parse_args([])).backup_lambda == 0.5
    assert settings_of(p.parse_args(base + ["--backup-lambda", "0.25"])).backup_lambda == 0.25
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--backup-lambda", "2"])
    assert e.value.code == 2
