"""Closed-loop runs and experiment statistics."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from drone_fixture import drone
from sciltl.experiments.episodes import EpisodeResult, run_episode
from sciltl.experiments.executors import run_experiment
from sciltl.experiments.stats import binf_curve, format_summary, summarize, wilson_interval
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.product import (ACCEPTED, OUTCOMES, STUCK, TIMEOUT, VIOLATED, Outcome,
                                    outcome_of)

FAST = MCTSSettings(sims=200, depth=12)


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(87, 100)
    assert (round(lo, 4), round(hi, 4)) == (0.7902, 0.9224)   # by hand, z = 1.96
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_episode_is_reproducible_and_consistent():
    m, lab, d = drone(4)
    r1 = run_episode(m, lab, d, FAST, seed=5, horizon=40)
    r2 = run_episode(m, lab, d, FAST, seed=5, horizon=40)
    assert (r1.actions, r1.observations, r1.states, r1.binf, r1.values, r1.outcome) == \
        (r2.actions, r2.observations, r2.states, r2.binf, r2.values, r2.outcome)
    assert r1.outcome in (ACCEPTED, VIOLATED, TIMEOUT)
    assert isinstance(r1.outcome, Outcome) and r1.outcome in OUTCOMES
    assert len(r1.actions) == r1.steps == len(r1.binf) - 1 == len(r1.states) - 1
    assert len(r1.decision_times) == r1.steps and all(s == 200 for s in r1.sims)
    assert r1.steps <= 40
    # The hidden start is one of the 12 non-corner cells under the drone at (0,0).
    assert m.init[r1.states[0]] > 0


def test_jobs_do_not_change_results():
    m, lab, d = drone(4)
    one = run_experiment(m, lab, d, FAST, runs=6, seed=3, horizon=30, jobs=1)
    two = run_experiment(m, lab, d, FAST, runs=6, seed=3, horizon=30, jobs=2)

    def key(r):
        return (r.index, r.outcome, r.steps, r.actions, r.observations, r.states, r.binf,
                r.values)

    assert [key(r) for r in one.results] == [key(r) for r in two.results]
    assert len({tuple(r.states[:1] + r.actions) for r in one.results}) > 1   # runs differ


def test_summary_and_table():
    m, lab, d = drone(4)
    ex = run_experiment(m, lab, d, FAST, runs=5, seed=1, horizon=30)
    s = ex.summary()
    assert s["runs"] == 5 and s["successes"] + sum(s["failures"].values()) == 5
    assert s["success_rate"] == s["successes"] / 5
    lo, hi = s["wilson95"]
    assert lo <= s["success_rate"] <= hi
    if s["successes"] > 1:
        steps = [r.steps for r in ex.results if r.outcome == ACCEPTED]
        assert s["steps_success_mean"] == pytest.approx(np.mean(steps))
    text = format_summary(s, title="drone 4x4")
    assert "successes" in text and "failures: violated" in text and "drone 4x4" in text
    curve = binf_curve(ex.results, only_success=False)
    assert curve.size == max(len(r.binf) for r in ex.results)
    assert np.all(curve <= 1.0 + 1e-12)


def test_summary_of_handmade_results():
    # Plain words (as read back from JSON) count like the constants.
    rs = [EpisodeResult(0, i, o, st, decision_times=[0.01] * st, sims=[100] * st)
          for i, (o, st) in enumerate([(ACCEPTED, 10), ("accepted", 20), (VIOLATED, 3),
                                       ("timeout", 100)])]
    s = summarize(rs)
    assert s["successes"] == 2 and s["steps_success_mean"] == 15
    assert s["steps_success_std"] == pytest.approx(math.sqrt(50))
    assert s["failures"] == {"violated": 1, "stuck": 0, "timeout": 1}
    assert s["sims_per_second"] == pytest.approx(10000)


def test_one_vocabulary_of_outcomes():
    """accepted / violated / stuck / timeout (running while in flight), plain words in JSON;
    the legacy words map on read and nothing else does."""
    assert [str(o) for o in OUTCOMES] == ["accepted", "violated", "stuck", "timeout"]
    assert ACCEPTED == "accepted" and json.dumps({VIOLATED: STUCK}) == '{"violated": "stuck"}'
    assert outcome_of("success") is ACCEPTED and outcome_of("trap") is VIOLATED
    assert outcome_of("timeout") is TIMEOUT and outcome_of("running") is Outcome.RUNNING
    with pytest.raises(ValueError, match="unknown run outcome 'won'"):
        outcome_of("won")


def test_a_stuck_start_is_stuck():
    """No action is available anywhere in the initial belief: the run is stuck at once."""
    m, lab, d = drone(4)
    m = replace(m, available=np.zeros((m.n_actions, m.n_states), dtype=bool))
    r = run_episode(m, lab, d, FAST, seed=0, horizon=10)
    assert r.outcome == STUCK and r.steps == 0
    assert summarize([r])["failures"] == {"violated": 0, "stuck": 1, "timeout": 0}


@pytest.mark.slow
def test_paper_experiment_reading_matches_paper_rate():
    """SEMANTICS §9: target always moves, 3×3 view, c = 1: about 87 of 100."""
    m, lab, d = drone(4, target_stays=False, view="3x3")
    ex = run_experiment(m, lab, d, MCTSSettings.paper(sims=2000, depth=20, c=1.0), runs=100,
                        seed=0, horizon=100, jobs=2)
    s = ex.summary()
    assert 0.75 <= s["success_rate"] <= 0.97
