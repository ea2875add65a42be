"""bench/tag_model.py: the Tag model it writes, read back by the .POMDP reader, has Tag's sizes,
stochastic rows, and the transitions its docstring states (checked by hand on a few states)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import load_script
from sciltl.testing.dense import dense_O

ROOT = Path(__file__).resolve().parents[1]


def _load_module():
    return load_script("bench/tag_model.py", "bench_tag_model")


@pytest.fixture(scope="module")
def tag(tmp_path_factory):
    mod = _load_module()
    return mod, mod.load_tag(tmp_path_factory.mktemp("tag"))


def row(m, a: str, s: int) -> dict[int, float]:
    """``{successor: probability}`` of state ``s`` under action ``a``, from the model's CSR."""
    k = m.actions.index(a)
    lo, hi = m.T_indptr[k][s], m.T_indptr[k][s + 1]
    return dict(zip(m.T_indices[k][lo:hi].tolist(), m.T_probs[k][lo:hi].tolist()))


def test_sizes_and_rows(tag):
    mod, m = tag
    assert (m.n_states, m.n_actions, m.n_obs) == (870, 5, 30)
    assert m.actions == ("north", "south", "east", "west", "tag")
    for k in range(m.n_actions):
        sums = np.add.reduceat(m.T_probs[k], m.T_indptr[k][:-1])
        assert np.diff(m.T_indptr[k]).min() >= 1
        assert np.allclose(sums, 1.0, atol=1e-12)
    assert np.allclose(dense_O(m).sum(axis=2), 1.0, atol=1e-12)
    tagged = mod.tagged_states()
    assert tagged == list(range(29, 870, 30))
    assert np.count_nonzero(m.init) == 841 and m.init[tagged].sum() == 0
    assert abs(m.init.sum() - 1.0) < 1e-12


def test_hand_checked_transitions(tag):
    mod, m = tag
    s = mod.state
    # Robot at (0,0) = cell 0 goes east to cell 1; the opponent at (2,0) = cell 2, distance 2,
    # has two moves away, to (3,0) = cell 3 and (2,1) = cell 12 (0.4 each), or stays (0.2).
    assert row(m, "east", s(0, 2)) == pytest.approx({s(1, 3): 0.4, s(1, 12): 0.4, s(1, 2): 0.2})
    # West at the wall: the robot at cell 0 stays; the opponent at (9,0) = cell 9 has one move
    # away, north to (9,1) = cell 19 (0.8).
    assert row(m, "west", s(0, 9)) == pytest.approx({s(0, 19): 0.8, s(0, 9): 0.2})
    # Cornered: the robot at (1,0) = cell 1 goes west to cell 0; the opponent at (0,1) = cell 10
    # has two moves on the map, to (1,1) and (0,0), both closer to (1,0), so it stays.
    assert row(m, "west", s(1, 10)) == {s(0, 10): 1.0}
    # The block's top: the opponent at (6,4) = cell 27 against the robot at (6,0) = cell 6 goes
    # to (5,4) = 26 or (7,4) = 28; the robot goes north to (6,1) = cell 16.
    assert row(m, "north", s(6, 27)) == pytest.approx({s(16, 26): 0.4, s(16, 28): 0.4,
                                                       s(16, 27): 0.2})
    # Tag in a shared cell succeeds; elsewhere the robot stays and the opponent moves.
    assert row(m, "tag", s(5, 5)) == {s(5, 29): 1.0} == {179: 1.0}
    assert row(m, "tag", s(0, 2)) == pytest.approx({s(0, 3): 0.4, s(0, 12): 0.4, s(0, 2): 0.2})
    # Tagged is absorbing; observations: the robot's cell, or "here" with the opponent.
    assert all(row(m, a, 179) == {179: 1.0} for a in m.actions)
    z = m.observations.index
    assert m.obs_prob(0, s(3, 7), z("c3")) == 1.0
    assert m.obs_prob(4, s(3, 3), z("here")) == 1.0 and m.obs_prob(2, 179, z("here")) == 1.0


def test_opponent_major_is_the_same_model_renumbered(tag):
    mod = tag[0]
    new = {mod.state(r, o): mod.state(r, o, "opponent") for r in range(29) for o in range(30)}
    assert sorted(new.values()) == list(range(870))
    assert mod.tagged_states("opponent") == list(range(841, 870))
    for s, s2 in new.items():
        assert mod.observation(s2, "opponent") == mod.observation(s)
        for a in mod.ACTIONS:
            assert mod.successors(s2, a, "opponent") == {
                new[t]: p for t, p in mod.successors(s, a).items()}


def test_the_lookahead_is_the_same_in_both_numberings(tmp_path):
    """Numbered opponent-major, a belief that knows the robot's cell spans ~800 indices, and
    the lookahead reads its prediction by walking the edges (kernels._lookahead's wide case)
    instead of scanning the range: the same model, the same values (to rounding: the two
    numberings add the same products in different orders)."""
    from sciltl.compiler.frontend import compile_text
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.belief import SparseBelief
    from sciltl.runtime.labeling_eval import compile_labeling
    from sciltl.runtime.mcts.engine import MCTSEngine

    mod = _load_module()
    got = {}
    for order in ("robot", "opponent"):
        path = mod.write_tag(tmp_path / f"tag-{order}.POMDP", order)
        c = compile_text(f'model "{path}";\npred goal := {mod.GOAL[order]} >= 0.9;\n'
                         f'spec reach := F goal;\n', file=str(tmp_path / "tag.sciltl"))
        m = c.program.model
        eng = MCTSEngine(m, compile_labeling(lower(c.abstraction), m.n_states), c.dfa, seed=0)
        # the robot in cell 3, the opponent anywhere else: 28 states
        robot = 3
        opp = [o for o in range(29) if o != robot]
        idx = [robot * 30 + o if order == "robot" else o * 29 + robot for o in opp]
        order_ = np.argsort(idx)
        b = SparseBelief(np.asarray(idx, np.int64)[order_], np.full(len(idx), 1 / len(idx)))
        span = int(b.idx[-1] - b.idx[0])
        got[order] = (span, eng.lookahead(b, c.dfa.init), eng.lookahead(b, c.dfa.init, steps=2))
    assert got["robot"][0] < 30 and got["opponent"][0] > 700
    np.testing.assert_allclose(got["robot"][1], got["opponent"][1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["robot"][2], got["opponent"][2], rtol=0, atol=1e-12)
