"""MCTS converges to the exact optimum (``bench/convergence.py`` holds the cases and the sweep).

With fixed seeds, the root estimate's mean absolute error against ``V*_D`` (horizon = the
engine's ``d_max``) shrinks as simulations grow, and the chosen action is an optimal one more
and more often. Asserted on trends over seeds, never on times.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import load_script

from sciltl.compiler.labeling import lower
from sciltl.runtime.exact.solve import solve

ROOT = Path(__file__).resolve().parents[1]
conv = load_script("bench/convergence.py", "bench_convergence")

pytest.importorskip("numba")


@pytest.fixture(scope="module")
def sweep():
    seeds = list(range(8))
    return {case.name: conv.summarize(case, [100, 10000], seeds) for case in conv.CASES}


@pytest.mark.parametrize("name", [c.name for c in conv.CASES])
def test_error_shrinks_and_action_agrees(sweep, name):
    rows = {r["sims"]: r for r in sweep[name]["rows"]}
    assert rows[10000]["mae"] < rows[100]["mae"], rows
    assert rows[10000]["mae"] < 0.06, rows
    assert rows[10000]["agree"] >= 0.9, rows


def test_depth_means_the_same_horizon():
    """The engine's ``d_max`` is the solver's horizon: with many simulations the root estimate
    is close to ``V*_D`` and not to the neighbouring horizons' values (the chain's differ)."""
    case = next(c for c in conv.CASES if c.name.startswith("chain"))
    cs = case.compiled()
    m, lab, dfa = cs.program.model, lower(cs.abstraction), cs.dfa
    v = {d: solve(m, lab, dfa, d).value for d in (case.depth - 1, case.depth, case.depth + 1)}
    runs = conv.mcts_runs(case, [50000], [0, 1, 2])
    est = float(np.mean(runs[50000][0]))
    assert abs(est - v[case.depth]) < 0.03
    assert abs(est - v[case.depth]) < abs(est - v[case.depth - 1])
    assert abs(est - v[case.depth]) < abs(est - v[case.depth + 1])


@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in conv.CASES])
def test_long_convergence(name):
    case = next(c for c in conv.CASES if c.name == name)
    res = conv.summarize(case, conv.SIMS, list(range(20)))
    rows = res["rows"]
    mae = [r["mae"] for r in rows]
    # The error falls by a decade over the last decade and a half of simulations ...
    assert mae[-1] < 0.02 and mae[-1] < mae[-4] / 3, mae
    # ... and, from 1000 simulations on, never grows by more than noise from one point to the next.
    big = [r for r in rows if r["sims"] >= 1000]
    assert all(b["mae"] <= a["mae"] * 1.2 for a, b in zip(big, big[1:])), mae
    assert all(r["agree"] == 1.0 for r in rows if r["sims"] >= 10000), rows
