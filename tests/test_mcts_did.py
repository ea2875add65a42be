"""The MCTS planner reads did(...): a step's letter is its belief's OR the bits of the action
taken (docs/semantics.md §6, "Actions in the letter"), in the tree, the rollouts, the one-step
lookahead and the controller, as the exact solver and ``product.step`` read it. Specs without
did(...) give the trees they gave before, bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sciltl.api import controller, solve_spec
from sciltl.compiler.frontend import compile_file, compile_text
from sciltl.compiler.labeling import lower
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.mcts.engine import MCTSEngine, labeling_arrays
from sciltl.runtime.product import initial_state
from sciltl.experiments.episodes import run_episode

from conftest import EXAMPLES

# x is a or b (1/2 each); `look` shows it, `sample` shows nothing and changes nothing. The spec
# forbids sampling before x is known. By hand, with d actions left: Q(look) = 1 (its successor
# is located), Q(sample) = 0 (did(sample) without `located`: the until fails there). A planner
# blind to did(...) sees `sample` as a step that changes nothing: Q(sample) = Q_{d-1}(look) = 1
# for d >= 2, a uniform rollout of 2 steps gets 3/4 instead of 1/2, and the greedy one picks
# `sample` half the time.
EARLY = """
pomdp early {
  var x : {a, b};
  action look { }
  action sample { }
  observations sa, sb, none;
  observe after look { when x == a => sa; otherwise => sb; }
  observe after sample { otherwise => none; }
}
pred located := P(x == a) > 0.9 | P(x == b) > 0.9;
spec careful := !did(sample) U located;
"""


def _early():
    c = compile_text(EARLY)
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    return c, m, cl, initial_state(m, cl, c.dfa)


def test_sampling_early_violates_in_the_tree_and_the_prior():
    c, m, cl, x = _early()
    look, sample = m.actions.index("look"), m.actions.index("sample")
    exact = solve_spec(c, horizon=2).action_values
    assert exact == {look: 1.0, sample: 0.0}
    for rollout, init in [("uniform", "none"), ("greedy", "none"), ("lookahead", "lookahead")]:
        e = MCTSEngine(m, cl, c.dfa, depth=2, rollout=rollout, init=init, seed=1)
        e.reset(x.belief, x.q)
        assert e.search(sims=200) == look
        v = e.action_values()
        # Every simulation through `sample` meets the trap at once, through `look` acceptance.
        assert (v[look], v[sample]) == (1.0, 0.0), (rollout, init)
    # The one-step lookahead reads did(sample) in the letter of sample's successor: the trap.
    np.testing.assert_array_equal(e.lookahead(x.belief, x.q)[[look, sample]], [1.0, 0.0])


@pytest.mark.parametrize("rollout, want", [("uniform", 0.5), ("greedy", 1.0)])
def test_rollouts_read_the_action_in_the_letter(rollout, want):
    c, m, cl, x = _early()
    e = MCTSEngine(m, cl, c.dfa, depth=2, rollout=rollout, greedy_eps=0.0, seed=3)
    n = 4000
    mean = e.rollout_mean(x.belief, x.q, int(x.belief.idx[0]), steps=2, n=n)
    # uniform: the first action decides (look accepts, sample violates), so 1/2; blind to
    # did it would be 3/4. Five standard errors (0.04) keep the seeded draw far from both.
    assert abs(mean - want) <= 5 * math.sqrt(want * (1 - want) / n)


def test_controller_steps_the_dfa_with_the_action():
    c, m, cl, x = _early()
    ctl = controller(c, seed=0, sims=100, depth=2)
    assert m.actions[ctl.act()] == "look"
    ctl.observe("sample", "none")          # the real step the planner advised against
    assert ctl.status == "violated" and ctl.q == c.dfa.trap


def test_did_bits_must_name_actions_of_the_model():
    _, m, cl, _ = _early()
    assert labeling_arrays(cl, m.n_actions).act_bits.tolist() == [0, 1]
    with pytest.raises(ValueError, match="names action 1"):
        labeling_arrays(cl, 1)


def _wilson(k: int, n: int, z: float = 2.576) -> tuple[float, float]:
    """The 99% Wilson score interval of ``k`` successes in ``n`` trials."""
    p = k / n
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return mid - half, mid + half


EXACT = [("clinic", None, 3, 11 / 30),   # swab; treat after a positive swab (its comment)
         ("faults", "fix", 3, 0.6)]      # two pings, then repair the one that echoed


@pytest.mark.parametrize("n", [100, pytest.param(1000, marks=pytest.mark.slow)])
@pytest.mark.parametrize("example, spec, horizon, value", EXACT)
def test_planner_success_agrees_with_the_exact_optimum(example, spec, horizon, value, n):
    """The controller's success over ``n`` seeded closed-loop runs (the default spec-guided
    search, 200 simulations a decision) against ``solve``'s V*_H: V*_H must lie in the 99%
    Wilson interval (half-width about 0.12 for 100 runs, 0.04 for 1000). A planner blind to
    did(...) never reaches acceptance in its simulations (the until waits for a did(...) bit
    it never sees): its first decisions are blind, and on faults its runs fail (it repairs
    at random)."""
    c = compile_file(EXAMPLES / f"{example}.sciltl", spec=spec)
    assert solve_spec(c, horizon=horizon).value == pytest.approx(value)
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    settings = MCTSSettings(sims=200)
    runs = [run_episode(m, cl, c.dfa, settings, seed=5, horizon=horizon, index=i)
            for i in range(n)]
    k = sum(r.outcome == "accepted" for r in runs)
    lo, hi = _wilson(k, n)
    assert lo <= value <= hi, (k, n, lo, hi)
    # an optimal planner never violates these specs: it acts on did(...) only when sure
    assert all(r.outcome in ("accepted", "timeout") for r in runs)
    # at the start acceptance is within reach (V*_H > 0): some simulations must find it
    assert all(r.roots[0]["accepting_sims"] > 0 for r in runs)


# Seeded root statistics of specs without did(...), recorded before the planner read did bits
# (on commit 55a8f67; the whole trees, hashed, were the same too): the did bits are zeros there
# and must change nothing, bit for bit. (example, rollout, init, seed, sims, nodes, stats)
PINNED = [
    ("tiger", "lookahead", "lookahead", 11, 400, 113,
     {"visits": [390, 5, 5], "values": [0.8467038131041891, 0.0, 0.0],
      "value": 0.8467038131041891, "sims": 400, "accepting_sims": 331}),
    ("patrol", "greedy", "none", 7, 300, 294,
     {"visits": [77, 144, 79],
      "values": [0.1948051948051948, 0.24999999999999997, 0.17721518987341775],
      "value": 0.24999999999999997, "sims": 300, "accepting_sims": 65}),
    ("chain", "uniform", "none", 11, 400, 256,
     {"visits": [349, 51], "values": [0.5042979942693409, 0.29411764705882354],
      "value": 0.5042979942693409, "sims": 400, "accepting_sims": 191}),
]


@pytest.mark.parametrize("example, rollout, init, seed, sims, nodes, stats", PINNED)
def test_specs_without_did_give_the_trees_they_gave_before(example, rollout, init, seed, sims,
                                                           nodes, stats, monkeypatch):
    """The pins predate the heuristic's marginal groups, reach potentials and random steps
    where guidance makes no progress: with all three turned off the trees must still be those
    (which also pins that the rollout reading the prior it was given, instead of computing it
    again, changed nothing)."""
    import sciltl.runtime.mcts.engine as engine
    monkeypatch.setattr(engine, "PROGRESS_TOL", -np.inf)
    monkeypatch.setattr(engine, "marginal_max_groups", lambda cl: [])
    monkeypatch.setattr(engine, "reach_potentials",
                        lambda model, cl, skip, graph=None: (
                            np.full(max(cl.n_atoms, 1), -1, np.int64),
                            np.zeros((0, cl.n_states)), np.zeros(max(cl.n_atoms, 1), bool)))
    c = compile_file(EXAMPLES / f"{example}.sciltl")
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    assert not cl.action_bits.any()
    x = initial_state(m, cl, c.dfa)
    e = MCTSEngine(m, cl, c.dfa, depth=8, rollout=rollout, init=init, seed=seed, capacity=64)
    e.reset(x.belief, x.q)
    e.search(sims=sims)
    assert e.n_nodes == nodes
    assert e.root_stats() == stats
