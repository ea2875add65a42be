"""The spec-guided search (docs/quality.md): the node-initialisation hook, the lookahead
prior and rollout, horizon-aware depth, root statistics and the warnings built on them."""
from __future__ import annotations

import numpy as np
import pytest

from drone_fixture import tiger
from sciltl.core.dfa import DFA
from sciltl.core.labels import ExtremeAtom, Labeling
from sciltl.experiments.episodes import run_episode
from sciltl.experiments.executors import run_experiment
from sciltl.runtime.controller import Controller, decision_flags, search_warnings
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.mcts.engine import MCTSEngine
from sciltl.runtime.product import initial_state


def _locate():
    """Tiger with a 'wait'; ``F ‖b‖∞ > 0.9`` (as in test_mcts.tiger_locate)."""
    m = tiger()
    lab = Labeling([ExtremeAtom("max", np.arange(2), ">", 0.9)], [("atom", 0)], ["located"])
    dfa = DFA(props=("p",), delta=np.array([[0, 1], [1, 1]], dtype=np.int32), init=0,
              accepting=np.array([False, True]), trap=-1)
    return m, compile_labeling(lab, m.n_states), dfa


def _tree(eng: MCTSEngine) -> tuple:
    t = eng._tree
    n = eng.n_nodes
    A = eng.A
    return (t.node_q[:n].tolist(), t.node_N[:n].tolist(), t.act_N[:n * A].tolist(),
            t.act_V[:n * A].tolist())


def _engine(m, cl, dfa, seed=3, **kw):
    eng = MCTSEngine(m, cl, dfa, depth=6, seed=seed, **kw)
    x = initial_state(m, cl, dfa)
    eng.reset(x.belief, x.q)
    return eng


@pytest.mark.parametrize("kw", [dict(rollout="lookahead"), dict(init="lookahead"),
                                dict(rollout="lookahead", init="lookahead", lookahead_steps=2)])
def test_new_search_is_reproducible(kw):
    m, cl, dfa = _locate()
    a, b = _engine(m, cl, dfa, **kw), _engine(m, cl, dfa, **kw)
    assert a.search(500) == b.search(500)
    assert _tree(a) == _tree(b)
    c = _engine(m, cl, dfa, seed=4, **kw)
    c.search(500)
    assert _tree(c) != _tree(a)


def test_lookahead_prefers_the_informative_action():
    m, cl, dfa = _locate()
    eng = _engine(m, cl, dfa)
    x = initial_state(m, cl, dfa)
    la = eng.lookahead(x.belief, x.q)
    listen = m.actions.index("listen")
    assert la[listen] == la.max() and la[listen] > min(la)
    assert np.all((la >= 0) & (la <= 1))


def test_python_hook_gives_the_builtin_tree():
    """The hook runs after the simulation that made the node, the built-in prior inside it;
    neither draws random numbers, so the same prior gives the same tree bit for bit."""
    m, cl, dfa = _locate()
    builtin = _engine(m, cl, dfa, init="lookahead", n_init=3)
    helper = _engine(m, cl, dfa)
    calls = []

    def hook(b, q):
        calls.append(q)
        return helper.lookahead(b, q), np.full(m.n_actions, 3)

    hooked = _engine(m, cl, dfa, init=hook, n_init=3)
    assert builtin.search(300) == hooked.search(300)
    assert _tree(builtin) == _tree(hooked)
    assert len(calls) > 10
    assert hooked.root_stats()["visits"] == builtin.root_stats()["visits"]
    assert sum(builtin.root_stats()["visits"]) == 300   # pseudo-visits are not counted


def test_hook_returning_none_is_algorithm_1():
    m, cl, dfa = _locate()
    plain = _engine(m, cl, dfa)
    hooked = _engine(m, cl, dfa, init=lambda b, q: None)
    plain.search(200)
    hooked.search(200)
    assert _tree(plain) == _tree(hooked)


def test_bad_hook_and_settings_are_refused():
    m, cl, dfa = _locate()
    with pytest.raises(ValueError, match="values"):
        _engine(m, cl, dfa, init=lambda b, q: (np.zeros(1), np.zeros(1)))
    with pytest.raises(ValueError, match="initialisation"):
        MCTSEngine(m, cl, dfa, init="oracle")


def test_horizon_depth():
    m, cl, dfa = _locate()
    ctl = Controller.from_settings(m, cl, dfa, MCTSSettings(sims=50, depth=20), horizon=3)
    assert ctl.search_depth == 3
    a = ctl.act()
    ctl.observe(a, 0)
    assert ctl.search_depth == 2
    old = Controller.from_settings(m, cl, dfa, MCTSSettings.paper(sims=50), horizon=3)
    assert old.search_depth == 20


def test_root_stats_and_flags():
    m, cl, dfa = _locate()
    res = run_episode(m, cl, dfa, MCTSSettings(sims=200), seed=1, horizon=5)
    assert len(res.roots) == res.steps
    r = res.roots[0]
    assert sum(r["visits"]) == 200 and r["sims"] == 200
    assert 0 <= r["accepting_sims"] <= 200
    assert decision_flags({"visits": [10, 10], "values": [0.0, 0.0], "value": 0.0,
                           "accepting_sims": 0}) == (True, True)
    assert decision_flags({"visits": [900, 100], "values": [0.9, 0.1], "value": 0.9,
                           "accepting_sims": 800}) == (False, False)
    warn = search_warnings([{"visits": [5, 5], "values": [0.0, 0.0], "value": 0.0,
                             "accepting_sims": 0}])
    assert len(warn) == 1 and "blind" in warn[0] and "--sims" in warn[0]


def test_jobs_give_the_same_runs_with_the_new_defaults():
    m, cl, dfa = _locate()
    s = MCTSSettings(sims=100)
    one = run_experiment(m, cl, dfa, s, runs=4, seed=2, horizon=6, jobs=1)
    two = run_experiment(m, cl, dfa, s, runs=4, seed=2, horizon=6, jobs=2)
    key = [(r.outcome, r.actions, r.observations, r.values) for r in one.results]
    assert key == [(r.outcome, r.actions, r.observations, r.values) for r in two.results]
