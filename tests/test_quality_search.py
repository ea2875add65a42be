"""The spec-guided search (docs/quality.md): the node-initialisation hook, the lookahead
prior and rollout, horizon-aware depth, root statistics and the warnings built on them."""
from __future__ import annotations

from pathlib import Path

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


@pytest.mark.parametrize("init", ["lookahead", "hook"])
def test_a_kept_root_counts_its_pseudo_visits_apart(init):
    """After ``advance(reuse=True)`` the kept root's visits are the simulations that went
    through it, before and after the move, whether its pseudo-visits came from the built-in
    prior or a Python hook (they are ``act_N - act_n`` however they were set)."""
    m, cl, dfa = _locate()
    helper = _engine(m, cl, dfa)

    def hook(b, q):
        return helper.lookahead(b, q), np.full(m.n_actions, 3)

    eng = _engine(m, cl, dfa, init=hook if init == "hook" else init, n_init=3)
    a = eng.search(400)
    child = eng._find_child(0, a, 0)
    assert child >= 0
    before = int(eng._tree.node_N[child])      # simulations through the child, priors in
    t = eng._tree
    k = slice(child * m.n_actions, (child + 1) * m.n_actions)
    pseudo = (t.act_N[k] - t.act_n[k]).tolist()
    real = t.act_n[k].tolist()
    assert sum(real) > 0 and all(p in (0, 3) for p in pseudo) and sum(pseudo) > 0
    o = int(t.node_obs[child])
    x = initial_state(m, cl, dfa)
    b_child = x.belief         # the belief is not read when the subtree is kept
    assert eng.advance(a, o, b_child, int(t.node_q[child]), reuse=True)
    assert eng.prior_counts().tolist() == pseudo
    assert eng.root_stats()["visits"] == real
    assert before >= sum(real)
    eng.search(100)
    assert sum(eng.root_stats()["visits"]) == sum(real) + 100
    assert eng.prior_counts().tolist() == pseudo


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
    # close estimates are flagged, unless every simulation accepted (nothing to separate)
    close = {"visits": [30, 30], "values": [0.95, 0.9], "value": 0.95, "sims": 60,
             "accepting_sims": 56}
    assert decision_flags(close) == (False, True)
    assert decision_flags({**close, "values": [1.0, 1.0], "accepting_sims": 60}) == (False,
                                                                                   False)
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


def test_the_first_guided_rollout_step_reads_the_prior_it_was_given():
    """With lookahead rollouts the new node's prior is the rollout's first guided step, read
    once: a Python hook (which recomputes it) still gives the built-in tree bit for bit."""
    m, cl, dfa = _locate()
    kw = dict(rollout="lookahead", lookahead_steps=3, n_init=3)
    builtin = _engine(m, cl, dfa, init="lookahead", **kw)
    helper = _engine(m, cl, dfa)
    hooked = _engine(m, cl, dfa, init=lambda b, q: (helper.lookahead(b, q),
                                                    np.full(m.n_actions, 3)), **kw)
    assert builtin.search(300) == hooked.search(300)
    assert _tree(builtin) == _tree(hooked)


def _two_step_reference(eng, m, cl, dfa, b, q):
    """The two-step value from the reference belief update and labeling, one step of the
    compiled one-step lookahead at each posterior."""
    from sciltl.runtime.belief import observation_probs
    from sciltl.runtime.product import ProductState, step
    out = np.zeros(m.n_actions)
    for a in range(m.n_actions):
        po = observation_probs(m, b, a)
        tot = 0.0
        for o in np.nonzero(po > 0)[0]:
            x = step(m, cl, dfa, ProductState(b, q, "running", 0), a, int(o))
            if dfa.accepting[x.q]:
                v = 1.0
            elif x.q == dfa.trap:
                v = 0.0
            else:
                v = float(eng.lookahead(x.belief, x.q).max())
            tot += po[o] * v
        out[a] = tot / po.sum()
    return out


@pytest.mark.parametrize("problem", ["tiger", "diagnose"])
def test_two_step_lookahead_matches_its_reference(problem):
    from pathlib import Path

    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    if problem == "tiger":
        m, cl, dfa = _locate()
    else:
        spec = compile_file(Path(__file__).parents[1] / "bench" / "problems" / "diagnose.sciltl")
        m, dfa = spec.program.model, spec.dfa
        cl = compile_labeling(lower(spec.abstraction), m.n_states)
    eng = _engine(m, cl, dfa)
    x = initial_state(m, cl, dfa)
    got = eng.lookahead(x.belief, x.q, steps=2)
    assert np.allclose(got, _two_step_reference(eng, m, cl, dfa, x.belief, x.q), atol=1e-12)
    # the root of an init="lookahead2" search starts from it, the other nodes from one step
    e2 = _engine(m, cl, dfa, init="lookahead2", n_init=4)
    assert np.allclose(e2._tree.act_V[:m.n_actions], got)
    assert e2.prior_counts().tolist() == [4] * m.n_actions
    if problem == "diagnose":
        # test first, treat after: two steps ahead a test is worth more than any treatment
        tests = [m.actions.index(a) for a in ("blood", "scan")]
        treats = [m.actions.index(a) for a in ("treat_a", "treat_b", "treat_c")]
        assert min(got[tests]) > max(got[treats])
    with pytest.raises(ValueError, match="steps"):
        eng.lookahead(x.belief, x.q, steps=3)


def test_a_quantifier_over_a_variable_is_a_marginal_max():
    """``any f: P(fault == f) > c`` is a max over the marginal of ``fault``: its atoms are
    measured on the log scale from 1/k, which makes the even split the best first probe."""
    from pathlib import Path

    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.mcts.engine import heur_arrays, marginal_max_groups
    spec = compile_file(Path(__file__).parents[1] / "bench" / "problems" / "probe.sciltl")
    m = spec.program.model
    cl = compile_labeling(lower(spec.abstraction), m.n_states)
    groups = marginal_max_groups(cl)
    assert [len(g) for g in groups] == [12]
    h = heur_arrays(cl, spec.dfa)
    assert h.atom_log[groups[0]].all() and np.allclose(h.atom_lo[groups[0]], 1 / 12)
    eng = MCTSEngine(m, cl, spec.dfa)
    x = initial_state(m, cl, spec.dfa)
    la = eng.lookahead(x.belief, x.q)
    probes = la[[m.actions.index(f"p{k}") for k in range(1, 12)]]
    assert probes.argmax() == 5 and np.all(np.diff(probes[:6]) > 0)   # p6, the middle


def test_marginal_groups_need_one_threshold_and_disjoint_sets():
    from sciltl.core.labels import LinearAtom
    from sciltl.runtime.mcts.engine import marginal_max_groups
    m = tiger()

    def at(states, op=">", c=0.9):
        return LinearAtom(np.array(states, np.int64), np.ones(len(states)), op, c)

    def groups(atoms, prog):
        lab = Labeling(atoms, [prog], ["p"])
        return marginal_max_groups(compile_labeling(lab, m.n_states))
    two = [at([0]), at([1])]
    assert groups(two, ("or", (("atom", 0), ("atom", 1)))) == [[0, 1]]
    assert groups(two, ("and", (("atom", 0), ("atom", 1)))) == []
    other = [at([0]), at([1], c=0.8)]
    assert groups(other, ("or", (("atom", 0), ("atom", 1)))) == []
    overlap = [at([0, 1]), at([1])]
    assert groups(overlap, ("or", (("atom", 0), ("atom", 1)))) == []
    below = [at([0], "<"), at([1], "<")]
    assert groups(below, ("or", (("atom", 0), ("atom", 1)))) == []


def test_reach_potentials_count_steps_and_keep_to_their_budget(monkeypatch):
    """On a chain 0 → 1 → … → S-1 (one action, a step right, the last state stays), the
    potential of ``P(s = k) > c`` is 0.9^(k - s) left of k and 0 right of it (nothing leads
    back); atoms past REACH_MAX_ENTRIES get none (checked before their rows are built)."""
    import sciltl.runtime.mcts.engine as engine
    from drone_fixture import dense_model
    from sciltl.core.labels import LinearAtom
    S = 8
    T = np.zeros((1, S, S))
    for s in range(S):
        T[0, s, min(s + 1, S - 1)] = 1.0
    m = dense_model(T, np.ones((1, S, 1)), np.eye(S)[0])
    atoms = [LinearAtom(np.array([k], np.int64), np.ones(1), ">", 0.9) for k in range(S)]
    lab = Labeling(atoms, [("and", tuple(("atom", k) for k in range(S)))], ["p"])
    cl = compile_labeling(lab, S)
    rows, W, closed = engine.reach_potentials(m, cl, set())
    assert rows[0] == -1 and closed[0]         # nothing leads into state 0
    assert not closed[1:].any()
    k = 5
    assert np.allclose(W[rows[k]], [0.9 ** (k - s) if s <= k else 0.0 for s in range(S)])
    monkeypatch.setattr(engine, "REACH_MAX_ENTRIES", 3 * S)
    rows, W, _ = engine.reach_potentials(m, cl, set())
    assert W.shape == (3, S) and (rows >= 0).sum() == 3
    monkeypatch.setattr(engine, "REACH_MAX_EDGES", 2 * S)   # two searches' worth of edges:
    rows, W, _ = engine.reach_potentials(m, cl, set())          # atom 0's (no row) and atom 1's
    assert W.shape == (1, S) and rows.tolist() == [-1, 0] + [-1] * (S - 2)


def test_exact_ties_go_to_the_step_that_makes_progress():
    """A line 0 → 3 with `stay` first and `right`; `F P(s = 3) >= 1`. From state 2 every
    guided simulation accepts through both actions (their estimates are exactly 1), so the
    search cannot tell them apart; the lower index would stay put until the horizon. The
    tie goes to the larger one-step lookahead: `right`, which lands now. Algorithm 1 keeps
    its rule (more visits, then the lower index)."""
    from drone_fixture import dense_model
    from sciltl.core.labels import LinearAtom
    S = 4
    T = np.zeros((2, S, S))
    for s in range(S):
        T[0, s, s] = 1.0
        T[1, s, min(s + 1, S - 1)] = 1.0
    m = dense_model(T, np.ones((2, S, 1)), np.eye(S)[2], actions=("stay", "right"))
    lab = Labeling([LinearAtom(np.array([3], np.int64), np.ones(1), ">=", 1.0)],
                   [("atom", 0)], ["goal"])
    cl = compile_labeling(lab, S)
    dfa = DFA(props=("goal",), delta=np.array([[0, 1], [1, 1]], dtype=np.int32), init=0,
              accepting=np.array([False, True]), trap=-1)
    eng = _engine(m, cl, dfa, rollout="lookahead", init="lookahead2")
    a = eng.search(200)
    st = eng.root_stats()
    assert st["values"] == [1.0, 1.0] and st["accepting_sims"] == 200
    assert m.actions[a] == "right"
    # without the tie-break the rule would stay put (more visits, then the lower index)
    assert MCTSEngine._best(np.array(st["visits"]), np.array(st["values"]),
                            np.ones(2, bool)) == 0
    tie = eng.tie_values()
    assert tie[1] == 1.0 and tie[0] < 1.0
    plain = _engine(m, cl, dfa, rollout="uniform")
    assert plain.tie_values() is None


def test_a_guided_step_without_progress_steps_at_random(monkeypatch):
    """twotargets without its sensing potentials: a searcher that has looked at its cell and
    found it empty gains almost nothing by looking again (a move, exactly nothing), so the
    greedy lookahead step kept looking where it stood. Below ``PROGRESS_TOL`` of expected
    progress the step is random: from the prior, rollouts reach acceptance more often (7.0%
    -> 12.7% when it was measured), and with the rule turned off the rollouts are the old
    ones. With the potentials, a move toward a cell still to be looked at is progress."""
    import sciltl.runtime.mcts.engine as engine
    c, m, cl = _twotargets()
    x = initial_state(m, cl, c.dfa)

    def share(tol: float, sense: float = 0.0) -> float:
        monkeypatch.setattr(engine, "PROGRESS_TOL", tol)
        monkeypatch.setattr(engine, "SENSE_WEIGHT", sense)
        e = MCTSEngine(m, cl, c.dfa, rollout="lookahead", seed=3)
        rng = np.random.default_rng(0)
        states = rng.choice(x.belief.idx, size=200, p=x.belief.p)
        return float(np.mean([e.rollout_mean(x.belief, x.q, int(s), 8, n=10) for s in states]))

    tol, sense = engine.PROGRESS_TOL, engine.SENSE_WEIGHT
    on, off = share(tol), share(-np.inf)
    assert on > off + 0.03, (on, off)
    assert share(-np.inf) == off    # seeded: the same rollouts again
    # With the sensing potentials the guidance itself moves on to the next cell: the
    # rollouts reach acceptance about as often as the exact optimum does (V*_8 = 0.612)
    assert share(tol, sense) > 0.55


def _twotargets():
    from pathlib import Path

    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    path = Path(__file__).resolve().parents[1] / "bench" / "problems" / "twotargets.sciltl"
    if not path.exists():
        pytest.skip("bench/problems is not in this tree (an sdist)")
    c = compile_file(str(path))
    m = c.program.model
    return c, m, compile_labeling(lower(c.abstraction), m.n_states)


def test_sensing_potentials_lead_to_where_a_target_can_be_confirmed():
    """twotargets: ``P(ta == k) > 0.9`` can only become true by looking at cell k (nothing
    moves the target, and a look elsewhere that finds nothing confirms no cell). Its sensing
    potential is 0.9^|pos - k| on the states where ta == k, 0 elsewhere; on tiger, where
    listening tells the doors apart from anywhere, there is none (it would order nothing)."""
    import sciltl.runtime.mcts.engine as engine
    c, m, cl = _twotargets()
    h = engine.heur_arrays(cl, c.dfa, m)
    pos, ta, tb = (m.values[:, m.var_names.index(v)] for v in ("pos", "ta", "tb"))
    a_atoms = [i for i in range(cl.n_atoms) if h.sense[i] > 0]
    assert len(a_atoms) == 6                         # three cells for A, three for B
    rows = {tuple(h.W[h.reach[i]]) for i in a_atoms}
    for k in range(3):      # A in cell k; B in cell 3 + k (values index their domains)
        for var, cell in ((ta, k), (tb, 3 + k)):
            want = np.where(var == k, engine.REACH_GAMMA ** np.abs(pos - cell), 0.0)
            assert tuple(want) in rows
    mt, clt, dfat = _locate()
    assert not (engine.heur_arrays(clt, dfat, mt).sense > 0).any()


def test_potentials_count_only_what_the_steps_left_can_use():
    """twotargets, seven steps in: A found in cell 1, cells 3 then... B not seen in cell 3,
    two steps left. The exact solver says move right and look (0.429); looking at cell 3
    again is worth 0.047. With two steps left the guided lookahead prefers `right` (cell 4
    can still be looked at), with eight it may look again; and the guided rollouts from
    there reach the exact optimum."""
    from sciltl.api import solve_spec
    from sciltl.runtime.product import step
    c, m, cl = _twotargets()
    A, O = m.actions.index, m.observations.index
    hist = [("look", "empty"), ("left", "moved"), ("look", "seen"), ("right", "moved"),
            ("right", "moved"), ("look", "empty")]
    x = initial_state(m, cl, c.dfa)
    for a, o in hist:
        x = step(m, cl, c.dfa, x, A(a), O(o))
    q_star = solve_spec(c, 8).policy.action_values([(A(a), O(o)) for a, o in hist])
    assert q_star[A("right")] == pytest.approx(3 / 7, abs=1e-9)
    e = MCTSEngine(m, cl, c.dfa, depth=8, rollout="lookahead", init="lookahead2", seed=0)
    assert int(np.argmax(e.lookahead(x.belief, x.q, dmax=2))) == A("right")
    assert int(np.argmax(e.lookahead(x.belief, x.q, dmax=8))) == A("look")
    runs = 2000
    got = sum(float(p) * e.rollout_mean(x.belief, x.q, int(s), 2, n=runs)
              for s, p in zip(x.belief.idx, x.belief.p))
    assert abs(got - q_star[A("right")]) < 4 * np.sqrt(0.25 / runs), got


def test_sensing_potentials_keep_to_their_budget(monkeypatch):
    """The work of the sensing potentials (per atom its set and variables, per new set a
    pass over the observations and the edges) is checked against REACH_MAX_EDGES before it is
    spent: with room for less than one atom there are none, with the default all six."""
    import sciltl.runtime.mcts.engine as engine
    c, m, cl = _twotargets()
    atoms = list(range(cl.n_atoms))
    rows, W = engine.sense_potentials(m, cl, atoms)
    assert (rows >= 0).sum() == 6 and W.shape == (6, m.n_states)
    monkeypatch.setattr(engine, "REACH_MAX_EDGES", m.n_states)
    rows, W = engine.sense_potentials(m, cl, atoms)
    assert (rows < 0).all() and W.shape == (0, m.n_states)
    monkeypatch.setattr(engine, "REACH_MAX_ENTRIES", 2 * m.n_states)   # two rows' worth
    monkeypatch.setattr(engine, "REACH_MAX_EDGES", 1 << 24)
    rows, W = engine.sense_potentials(m, cl, atoms)
    assert (rows >= 0).sum() == 2 and W.shape == (2, m.n_states)
    monkeypatch.setattr(engine, "SENSE_WEIGHT", 0.0)                   # off: none at all
    assert (engine.sense_potentials(m, cl, atoms)[0] < 0).all()


def test_a_set_that_can_be_entered_gets_no_sensing_potential_unless_grouped():
    """States 0 → 1 → 2 (`go`); `look` tells state 2 from the others. ``P(s ∈ {1, 2}) > 0.9``
    can be confirmed from state 2 only, one step from state 1: its sensing row would be
    (0, 0.9, 1). But its set can be entered (from 0), so unless it is a marginal group's
    member (which the reach potentials pass over) it is left to the reach potentials, even
    when their budget gave it none."""
    import sciltl.runtime.mcts.engine as engine
    from drone_fixture import dense_model
    from sciltl.core.labels import LinearAtom
    T = np.zeros((2, 3, 3))
    T[0] = [[0, 1, 0], [0, 0, 1], [0, 0, 1]]           # go
    T[1] = np.eye(3)                                    # look
    O = np.zeros((2, 3, 2))
    O[0, :, 0] = 1.0
    O[1] = [[1, 0], [1, 0], [0, 1]]
    m = dense_model(T, O, np.array([1.0, 0.0, 0.0]))
    lab = Labeling([LinearAtom(np.array([1, 2], np.int64), np.ones(2), ">", 0.9)],
                   [("atom", 0)], ["p"])
    cl = compile_labeling(lab, 3)
    rows, W = engine.sense_potentials(m, cl, [0])
    assert np.allclose(W[rows[0]], [0.0, engine.REACH_GAMMA, 1.0])
    rows, W = engine.sense_potentials(m, cl, [0], closed=frozenset([0]))
    assert rows[0] == -1 and W.shape == (0, 3)


def test_reuse_is_on_in_the_defaults_and_off_in_algorithm_1():
    import argparse

    from sciltl.cli.common import add_planner, settings_of
    assert MCTSSettings().reuse and not MCTSSettings.paper().reuse
    p = argparse.ArgumentParser()
    add_planner(p)
    paper = ["--rollout", "uniform", "--init", "none"]
    assert settings_of(p.parse_args([])).reuse
    assert not settings_of(p.parse_args(["--no-reuse"])).reuse
    assert not settings_of(p.parse_args(paper)).reuse
    assert settings_of(p.parse_args(paper + ["--reuse"])).reuse
    assert settings_of(p.parse_args(paper)) == MCTSSettings.paper()


def _kept_move(eng: MCTSEngine) -> tuple:
    """What ``advance`` needs to keep the most visited child of the root's chosen action: the
    action, the child's observation, its belief and DFA state."""
    t = eng._tree
    a = eng.best_action()
    best, v = -1, int(t.act_child[a])
    while v >= 0:
        if best < 0 or int(t.node_N[v]) > int(t.node_N[best]):
            best = v
        v = int(t.node_sib[v])
    return a, int(t.node_obs[best]), eng.node_belief(best), int(t.node_q[best])


def test_a_kept_subtree_never_carries_the_tree_past_its_limit(monkeypatch):
    """check_limits holds ``sims + 1`` to MAX_TREE_NODES; a subtree kept from the last step
    must not add to it: a search that would pass the limit starts from a fresh root. A time
    budget keeps the subtree while it leaves at least half the cap to fill."""
    import sciltl.runtime.mcts.engine as eng_mod
    m, cl, dfa = _locate()
    for budget in (None, 0.01):
        for fits in (True, False):
            eng = _engine(m, cl, dfa, init="lookahead", n_init=3)
            eng.search(300)
            assert eng.advance(*_kept_move(eng), reuse=True)
            kept = eng.n_nodes
            assert kept > 1
            b0 = eng.node_belief(0)
            cap = (kept + 300 if fits else kept + 299) if budget is None \
                else (2 * kept if fits else 2 * kept - 2)
            monkeypatch.setattr(eng_mod, "MAX_TREE_NODES", cap)
            eng.search(300 if budget is None else None, time_budget=budget)
            visits = sum(eng.root_stats()["visits"])
            assert eng.n_nodes <= cap
            if fits:
                assert visits > eng.last_sims > 0           # the kept simulations count too
            else:
                assert visits == eng.last_sims > 0          # the same root, searched afresh
                assert np.array_equal(eng.node_belief(0).p, b0.p)


def test_the_names_of_rollouts_and_inits_are_the_engines():
    from sciltl.runtime.limits import INIT_NAMES, ROLLOUT_NAMES
    from sciltl.runtime.mcts.engine import INITS, ROLLOUTS
    assert set(ROLLOUT_NAMES) == set(ROLLOUTS) and set(INIT_NAMES) == set(INITS)


def test_the_python_controller_reads_options_as_synth_does():
    import sciltl
    tiger_spec = sciltl.compile_file(str(Path(__file__).parents[1] / "examples" / "tiger.sciltl"))
    paper = sciltl.controller(tiger_spec, sims=50, rollout="uniform", init="none")
    assert paper.settings == MCTSSettings.paper(sims=50)
    assert sciltl.controller(tiger_spec, sims=50).settings == MCTSSettings(sims=50)
    with pytest.raises(TypeError, match="unknown search settings: simz"):
        sciltl.controller(tiger_spec, simz=50)
