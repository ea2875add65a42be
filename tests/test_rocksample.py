"""SARSOP's RockSample(7,8) and RockSample(11,11) POMDPX files (``$SCILTL_MATERIAL/pomdpx``; the
tests skip without it): they load (quickly: the reader follows the non-zeros, and 11_11 is
249,856 states x 16 actions x 244 observations, 975 million cells dense), with the sizes the
files define, a transition and a sensor reading checked by hand against the file, and a check
action's posterior.

The sizes: the reader's states are every combination of the state variables' values. The robot
variable has the n x n cells and the exit ``st`` (50 and 122 values) and each rock is bad or good,
so 50 x 2^8 = 12,800 and 122 x 2^11 = 249,856 states. Smith and Simmons count the exit as one
state: 49 x 2^8 + 1 = 12,545 (what SARSOP reports for 7_8); here ``st`` keeps the rocks, whose
flags no longer matter there. The robot is ``fullyObs``: an observation is the sensor's reading
(``ogood``, ``obad``) with the robot's cell after the step, the cell fastest: 2 x 50 = 100 and
2 x 122 = 244 observations.

The sensor: checking a rock at Euclidean distance d reads it right with probability
``(1 + 2^(-d/20)) / 2``, written in the file with 6 digits."""
from __future__ import annotations

from math import sqrt
from pathlib import Path

import numpy as np
import pytest

from sciltl.core.model import Model
from sciltl.formats import load_model
from sciltl.runtime.belief import initial_belief, update

# (file, grid size n, rocks' cells, the robot's start) as the files' descriptions say.
CASES = {
    "RockSample_7_8": (7, [(2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6)], (0, 3)),
    "RockSample_11_11": (11, [(0, 3), (0, 7), (1, 8), (2, 4), (3, 3), (3, 8), (4, 3), (5, 8),
                              (6, 1), (9, 3), (9, 9)], (0, 5)),
}
_LOADED: dict[str, Model] = {}


@pytest.fixture(params=sorted(CASES), scope="module")
def rs(request: pytest.FixtureRequest, material: Path) -> tuple[str, Model]:
    name = request.param
    if name not in _LOADED:     # one load per file for the whole module (11_11: seconds)
        _LOADED[name] = load_model(material / "pomdpx" / f"{name}.pomdpx")
    return name, _LOADED[name]


def _cell(x: int, y: int) -> str:
    return f"s{x}{y}"


def _state(m: Model, cell: str, rocks: list[str]) -> int:
    vals = [m.domains[0].index(cell)] + [m.domains[1 + k].index(r) for k, r in enumerate(rocks)]
    return int(np.ravel_multi_index(vals, [len(d) for d in m.domains]))


def _row(m: Model, a: str, s: int) -> dict[int, float]:
    ai = m.actions.index(a)
    lo, hi = m.T_indptr[ai][s], m.T_indptr[ai][s + 1]
    return dict(zip(m.T_indices[ai][lo:hi].tolist(), m.T_probs[ai][lo:hi].tolist()))


def test_sizes_and_names(rs):
    name, m = rs
    n, rocks, _ = CASES[name]
    k = len(rocks)
    cells = n * n + 1
    assert (m.n_states, m.n_actions, m.n_obs) == (cells * 2 ** k, 5 + k, 2 * cells)
    assert m.var_names == ("robot",) + tuple(f"rock{i}" for i in range(k))
    assert m.domains[0][-1] == "st" and m.domains[1] == ("bad", "good")
    assert m.actions == ("amn", "ame", "ams", "amw", *(f"ac{i}" for i in range(k)), "as")
    assert m.observations[:2] == ("obs_sensor=ogood,robot=s00", "obs_sensor=ogood,robot=s01")
    assert m.observations[cells] == "obs_sensor=obad,robot=s00"
    assert m.meta["discount"] == 0.95 and not m.meta["notes"]
    # Every move and every sample is deterministic: one successor per (action, state).
    assert all(int(m.T_indptr[a][-1]) == m.n_states for a in range(m.n_actions))


def test_a_move_and_a_sample_by_hand(rs):
    name, m = rs
    n, rocks, (x0, y0) = CASES[name]
    k = len(rocks)
    good = ["good"] * k
    start = _state(m, _cell(x0, y0), good)
    assert _row(m, "amn", start) == {_state(m, _cell(x0, y0 + 1), good): 1.0}
    assert _row(m, "ame", start) == {_state(m, _cell(x0 + 1, y0), good): 1.0}
    # The file sends a move west off the grid to the exit, rocks unchanged.
    assert _row(m, "amw", start) == {_state(m, "st", good): 1.0}
    # Sampling rock 0 on its cell makes it bad and leaves the robot and the other rocks.
    at0 = _cell(*rocks[0])
    assert _row(m, "as", _state(m, at0, good)) == {_state(m, at0, ["bad"] + good[1:]): 1.0}
    # The files send a sample where there is no rock to the exit, as they do a move off the grid.
    assert _row(m, "as", start) == {_state(m, "st", good): 1.0}


def test_the_sensor_by_hand(rs):
    name, m = rs
    n, rocks, (x0, y0) = CASES[name]
    k = len(rocks)
    cells = n * n + 1
    # After ac0 the robot is where it was; at (x0, y0) rock 0 is at distance d.
    d = sqrt((rocks[0][0] - x0) ** 2 + (rocks[0][1] - y0) ** 2)
    right = (1 + 2 ** (-d / 20)) / 2
    ac0 = m.actions.index("ac0")
    cell = m.domains[0].index(_cell(x0, y0))
    for flag, reading in (("good", 0), ("bad", 1)):
        s = _state(m, _cell(x0, y0), [flag] + ["bad"] * (k - 1))
        obs, p = m.obs_row(ac0, s)
        # The two readings at the robot's cell: reading-major, the cell fastest.
        assert obs.tolist() == [cell, cells + cell]
        assert abs(p[reading] - right) <= 5e-7 and p.sum() == pytest.approx(1.0, abs=1e-12)
    # The numbers as the file writes them: 7_8 from (0,3) to (2,0), d = sqrt(13); 11_11 from
    # (0,5) to (0,3), d = 2.
    written = {"RockSample_7_8": 0.941267, "RockSample_11_11": 0.966516}[name]
    s = _state(m, _cell(x0, y0), ["good"] * k)
    assert m.obs_prob(ac0, s, cell) == written
    # On the rock's own cell the sensor is exact; a move reads ogood with certainty.
    on = _state(m, _cell(*rocks[0]), ["bad"] * k)
    assert m.obs_prob(ac0, on, cells + m.domains[0].index(_cell(*rocks[0]))) == 1.0
    obs, p = m.obs_row(m.actions.index("amn"), s)
    assert obs.tolist() == [cell] and p.tolist() == [1.0]


def test_a_check_from_the_initial_belief(rs):
    name, m = rs
    n, rocks, (x0, y0) = CASES[name]
    k = len(rocks)
    b0 = initial_belief(m)
    assert b0.support_size == 2 ** k and b0.p.sum() == pytest.approx(1.0, abs=1e-12)
    ac0 = m.actions.index("ac0")
    cell = m.domains[0].index(_cell(x0, y0))
    b1 = update(m, b0, ac0, cell)                       # ac0 reads ogood
    assert b1.p.sum() == pytest.approx(1.0, abs=1e-12)
    assert 0 < b1.support_size <= 2 ** k
    assert (m.values[b1.idx, 0] == cell).all()          # the robot's cell is known
    # Bayes by hand: the prior on rock 0 is 1/2, so P(good | ogood) is the sensor's accuracy.
    good = m.values[b1.idx, 1] == 1
    acc = m.obs_prob(ac0, _state(m, _cell(x0, y0), ["good"] * k), cell)
    assert b1.p[good].sum() == pytest.approx(acc, abs=1e-12)
    # The other rocks stay uniform.
    for r in range(2, 1 + k):
        assert b1.p[m.values[b1.idx, r] == 1].sum() == pytest.approx(0.5, abs=1e-12)


def test_the_example_spec_samples_only_a_rock_it_is_sure_of(material: Path):
    # examples/rocksample.sciltl on SARSOP's file: the predicates name the rocks' cells as the
    # file's description places them (a wrong cell would make `sure_good_here` unreachable and
    # every run a timeout), and a seeded closed-loop run reaches acceptance without sampling a
    # rock under 90%: the DFA's trap is what such a sample would reach.
    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    from sciltl.experiments.episodes import run_episode
    from sciltl.runtime.labeling_eval import compile_labeling
    from sciltl.runtime.limits import MCTSSettings

    root = Path(__file__).resolve().parents[1]
    spec = compile_file(root / "examples" / "rocksample.sciltl",
                        model_path=str(material / "pomdpx" / "RockSample_7_8.pomdpx"))
    m = spec.program.model
    cl = compile_labeling(lower(spec.abstraction), m.n_states)
    r = run_episode(m, cl, spec.dfa, MCTSSettings.of_options(sims=300), seed=0, horizon=30)
    assert r.outcome == "accepted", r
    acts = [m.actions[a] for a in r.actions]
    assert acts.count("as") == 1 and acts[-1] != "as"
    # It looked before it sampled: some check of a rock comes before the sample.
    assert any(a.startswith("ac") for a in acts[:acts.index("as")])


def test_letter_pruning_does_not_give_up_on_the_big_grid(material: Path):
    # `sure_good_here` and `out` cannot both hold (the rover is on a rock's cell or has left),
    # whatever the grid: the LP names the states its atoms name and folds the rest into one
    # column, so the 249,856 states of (11,11) prune the same letters as the 12,800 of (7,8)
    # (a dense row per atom ran past the work budget there, and pruned none).
    from sciltl.compiler.frontend import compile_file

    root = Path(__file__).resolve().parents[1]
    pruned = [compile_file(root / "examples" / spec,
                           model_path=str(material / "pomdpx" / f"{name}.pomdpx")).pruned
              for spec, name in (("rocksample.sciltl", "RockSample_7_8"),
                                 ("rocksample11.sciltl", "RockSample_11_11"))]
    assert pruned == [2, 2]
