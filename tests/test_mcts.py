"""MCTS on the product belief MDP: convergence to hand-known and exactly computed values,
reproducibility, tree growth and reuse, availability, the online controller."""
from __future__ import annotations

import numpy as np
import pytest

from drone_fixture import dense_model, drone, tiger
from sciltl.core.dfa import DFA
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief, observation_probs
from sciltl.runtime.controller import Controller
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.core.labels import ExtremeAtom, Labeling, LinearAtom
from sciltl.runtime.mcts.engine import MCTSEngine
from sciltl.runtime.product import ProductState, initial_state, step


def eventually_dfa() -> DFA:
    """``F p`` over one proposition: q0 waits, q1 accepts (no trap)."""
    return DFA(props=("p",), delta=np.array([[0, 1], [1, 1]], dtype=np.int32), init=0,
               accepting=np.array([False, True]), trap=-1)


def gamble():
    """States s0, goal, dead; fully observed. 'risky': goal or dead, 1/2 each. 'safe': goal
    with 0.3, else stay. Objective ``F P(goal) >= 1``. With d actions left the optimum is
    W_1 = 0.5 (risky), W_d = max(0.5, 0.3 + 0.7 W_{d-1}): at d_max = 2, Q(safe) = 0.65 >
    Q(risky) = 0.5; at d_max = 1, risky (0.5) beats safe (0.3)."""
    T = np.zeros((2, 3, 3))
    T[0, 0] = [0, 0.5, 0.5]
    T[1, 0] = [0.7, 0.3, 0]
    T[:, 1, 1] = 1
    T[:, 2, 2] = 1
    O = np.broadcast_to(np.eye(3), (2, 3, 3)).copy()
    m = dense_model(T, O, np.array([1.0, 0, 0]), "gamble", ("risky", "safe"))
    lab = Labeling([LinearAtom(np.array([1]), np.ones(1), ">=", 1.0)], [("atom", 0)], ["goal"])
    return m, lab, eventually_dfa()


def tiger_locate():
    """Tiger (listen accuracy 0.85, or an uninformative 'wait'); ``F ‖b‖∞ > 0.9``. Two
    agreeing listens are needed: at d_max = 2, Q(listen) = 0.85² + 0.15² = 0.745, Q(wait) = 0."""
    m = tiger()
    lab = Labeling([ExtremeAtom("max", np.arange(2), ">", 0.9)], [("atom", 0)], ["located"])
    return m, lab, eventually_dfa()


def exact_q(model, cl, dfa, x: ProductState, depth: int) -> np.ndarray:
    """Optimal finite-horizon action values by exhaustive expansion of the belief tree."""
    def value(y: ProductState, d: int) -> float:
        if y.status == "accepted":
            return 1.0
        if y.status == "violated" or d == 0:
            return 0.0
        return float(qs(y, d).max())

    def qs(y: ProductState, d: int) -> np.ndarray:
        out = np.zeros(model.n_actions)
        for a in range(model.n_actions):
            probs = observation_probs(model, y.belief, a)
            out[a] = sum(p * value(step(model, cl, dfa, y, a, o), d - 1)
                         for o, p in enumerate(probs) if p > 0)
        return out

    return qs(x, depth)


def search(model, lab, dfa, sims, depth, seed=0, **kw):
    cl = compile_labeling(lab, model.n_states)
    x = initial_state(model, cl, dfa)
    eng = MCTSEngine(model, cl, dfa, depth=depth, seed=seed, **kw)
    eng.reset(x.belief, x.q)
    a = eng.search(sims)
    return eng, a


def test_gamble_hand_values():
    m, lab, d = gamble()
    cl = compile_labeling(lab, 3)
    x = initial_state(m, cl, d)
    assert exact_q(m, cl, d, x, 1) == pytest.approx([0.5, 0.3])
    assert exact_q(m, cl, d, x, 2) == pytest.approx([0.5, 0.65])
    assert exact_q(m, cl, d, x, 3) == pytest.approx([0.5, 0.755])


@pytest.mark.parametrize("depth,best,value", [(1, 0, 0.5), (2, 1, 0.65), (3, 1, 0.755)])
def test_gamble_converges_to_the_optimum(depth, best, value):
    errs = []
    for sims in (300, 30000):
        eng, a = search(*gamble(), sims=sims, depth=depth, seed=3)
        errs.append(abs(eng.root_value - value))
    assert a == best
    assert errs[-1] < 0.015
    assert eng.action_counts()[best] > 0.8 * 30000


def test_tiger_locate_hand_value_and_convergence():
    m, lab, d = tiger_locate()
    cl = compile_labeling(lab, 2)
    assert exact_q(m, cl, d, initial_state(m, cl, d), 2) == pytest.approx([0.745, 0.0])
    eng, a = search(m, lab, d, sims=20000, depth=2, seed=1)
    assert a == 0 and eng.root_value == pytest.approx(0.745, abs=0.015)


@pytest.mark.parametrize("depth", [3, 4])
def test_tiger_locate_matches_exhaustive_dp(depth):
    m, lab, d = tiger_locate()
    cl = compile_labeling(lab, 2)
    q = exact_q(m, cl, d, initial_state(m, cl, d), depth)
    eng, a = search(m, lab, d, sims=40000, depth=depth, seed=5)
    assert a == int(np.argmax(q))
    assert eng.root_value == pytest.approx(q.max(), abs=0.02)


def test_same_seed_same_tree_and_growth_does_not_matter():
    m, lab, d = drone(4)
    e1, a1 = search(m, lab, d, sims=3000, depth=20, seed=11)
    e2, a2 = search(m, lab, d, sims=3000, depth=20, seed=11, capacity=16)   # grows many times
    assert a1 == a2
    assert np.array_equal(e1.action_counts(), e2.action_counts())
    assert np.array_equal(e1.action_values(), e2.action_values(), equal_nan=True)
    assert e1.n_nodes == e2.n_nodes == 3001
    e3, _ = search(m, lab, d, sims=3000, depth=20, seed=12)
    assert not np.array_equal(e1.action_values(), e3.action_values(), equal_nan=True)


def test_greedy_rollout_is_reproducible_and_looks_one_step_ahead():
    m, lab, d = drone(4)
    e1, a1 = search(m, lab, d, sims=1000, depth=20, seed=2, rollout="greedy")
    e2, a2 = search(m, lab, d, sims=1000, depth=20, seed=2, rollout="greedy")
    assert a1 == a2 and np.array_equal(e1.action_values(), e2.action_values(), equal_nan=True)
    # Drone at (3,2), target surely at (1,1), DFA in q1 (located, not yet landed): one step
    # left. The greedy rollout predicts that N lands (accepting) and takes it; uniform picks
    # N one time in five.
    N = 4
    s = ((N - 1) * N + (N - 2)) * N * N + 1 * N + 1
    b = SparseBelief(np.array([s]), np.array([1.0]))
    cl = compile_labeling(lab, m.n_states)
    greedy = MCTSEngine(m, cl, d, seed=0, rollout="greedy", greedy_eps=0.0)
    uniform = MCTSEngine(m, cl, d, seed=0, rollout="uniform")
    assert greedy.rollout_mean(b, 1, s, steps=1, n=2000) == 1.0
    assert uniform.rollout_mean(b, 1, s, steps=1, n=4000) == pytest.approx(0.2, abs=0.03)
    # In q0 (not located) the same step lands before locating: the trap. Greedy avoids it.
    assert greedy.rollout_mean(b, 0, s, steps=1, n=500) == 0.0
    mixed = MCTSEngine(m, cl, d, seed=0, rollout="greedy", greedy_eps=0.5)
    assert mixed.rollout_mean(b, 1, s, steps=1, n=4000) == pytest.approx(0.6, abs=0.03)


def test_unavailable_actions_are_never_tried():
    T = np.stack([np.eye(2), np.eye(2)])
    O = np.ones((2, 2, 1))
    avail = np.array([[True, True], [True, False]])     # a1 unavailable in state 1
    m = dense_model(T, O, np.array([0.5, 0.5]), available=avail)
    lab = Labeling([LinearAtom(np.array([0]), np.ones(1), ">", 2.0)], [("atom", 0)], ["never"])
    eng, a = search(m, lab, eventually_dfa(), sims=200, depth=3)
    assert a == 0 and eng.action_counts()[1] == 0
    assert np.isnan(eng.action_values()[1])


def test_controller_runs_reuses_and_checks_observations():
    m, lab, d = drone(4)
    ctl = Controller(m, lab, d, sims=500, depth=20, reuse=True, seed=4)
    assert ctl.status == "running" and ctl.q == 0 and not ctl.done
    a = ctl.act()
    assert 0 <= a < 5 and 0.0 <= ctl.value <= 1.0
    probs = observation_probs(m, ctl.belief, a)
    o = int(np.argmax(probs))
    ctl.observe(m.actions[a], m.observations[o])
    assert ctl.steps == 1
    assert ctl.engine.action_counts().sum() > 0      # the subtree under (a, o) was kept
    with pytest.raises(SciltlError, match="unknown action"):
        ctl.observe("jump", "None")


def test_controller_reuse_off_and_on_are_both_deterministic():
    m, lab, d = drone(4)
    runs = []
    for reuse in (False, True, True):
        ctl = Controller(m, lab, d, sims=300, depth=15, reuse=reuse, seed=9)
        acts = []
        for _ in range(4):
            a = ctl.act()
            acts.append((a, ctl.value))
            ctl.observe(a, int(np.argmax(observation_probs(m, ctl.belief, a))))
            if ctl.done:
                break
        runs.append(acts)
    assert runs[1] == runs[2]


def test_impossible_observation_names_it_in_controller():
    m = tiger(accuracy=1.0)             # a perfect ear: O(listen) = [[1, 0], [0, 1]]
    lab = Labeling([ExtremeAtom("max", np.arange(2), ">", 1.5)], [("atom", 0)], ["never"])
    ctl = Controller(m, lab, eventually_dfa(), sims=50, depth=3, seed=0)
    ctl.observe("listen", "hear-left")
    with pytest.raises(SciltlError, match="'hear-right' is impossible after action 'listen'"):
        ctl.observe("listen", "hear-right")


def test_controller_stops_at_acceptance():
    m, lab, d = gamble()
    ctl = Controller(m, lab, d, sims=200, depth=3, seed=0)
    ctl.observe("safe", "o1")          # reached the goal
    assert ctl.status == "accepted" and ctl.done
    with pytest.raises(SciltlError, match="already stopped"):
        ctl.act()


def test_package_face_is_the_engine_module():
    import sciltl.runtime.mcts as pkg
    from sciltl.runtime.mcts import engine

    assert pkg.MCTSEngine is engine.MCTSEngine is MCTSEngine
    assert pkg.compiled_update is engine.compiled_update
    assert pkg.compiled_letter is engine.compiled_letter
    assert np.array_equal(pkg.seed_state(5), engine.seed_state(5))
