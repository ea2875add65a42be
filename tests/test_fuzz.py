"""A bounded fuzzer in the default run: mutated and generated .sciltl, YAML and .POMDP inputs.

Each input goes to a worker process under a 2 GiB address-space limit (``sciltl.testing.fuzz``),
and must load or fail with ``SciltlError`` within 10 s. The seeds are the examples, the bad-input
corpus and, when ``SCILTL_MATERIAL`` is set, the shared ``.POMDP`` files. About a minute in all;
``bench/fuzz.py`` is the long mode (10,000 inputs and more).
"""
from __future__ import annotations

import os
import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from sciltl.testing import fuzz
from conftest import examples

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = [ROOT / "examples", ROOT / "examples" / "models", ROOT / "tests" / "bad"]
if os.environ.get("SCILTL_MATERIAL"):
    FOLDERS.append(Path(os.environ["SCILTL_MATERIAL"]) / "pomdp")
POOL = fuzz.seeds(FOLDERS)


def _report(tally: fuzz.Tally) -> str:
    lines = [tally.summary()]
    for f in tally.findings[:10]:
        lines.append(f"{f.outcome}: {f.kind} from {f.seed} via {f.ops}: {f.error}\n{f.trace}")
    return "\n".join(lines)


@pytest.fixture(scope="module")
def runner():
    with fuzz.Runner() as r:
        yield r


def test_the_pool_covers_the_three_formats():
    kinds = {k for k, _, _ in POOL}
    assert kinds == {"sciltl", "yaml", "pomdp"}, kinds


def test_the_harness_reports_what_is_not_our_error(runner):
    # An unknown kind makes load_input raise ValueError: the worker must call it a crash.
    ans = runner.run("bogus", b"")
    assert ans["outcome"] == "crash" and "ValueError" in ans["error"]
    assert runner.run("pomdp", b"states: 2\n")["outcome"] == "clean"


def test_mutation_campaign():
    """Mutated seeds and generated inputs, seeded: the same inputs every run (250 by default,
    450 with --runslow)."""
    tally = fuzz.campaign(POOL, n=examples(250, 450), seed=20261217, budget_s=30.0)
    print(tally.summary())
    assert tally.inputs >= 200, "the campaign ran too few inputs to mean anything"
    assert not tally.findings, _report(tally)


OPS = st.lists(st.tuples(st.sampled_from(sorted(fuzz.MUTATIONS)), st.integers(0, 2 ** 32 - 1)),
               min_size=1, max_size=4)


@settings(max_examples=120, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, len(POOL) - 1), ops=OPS)
def test_hypothesis_mutations(runner, seed, ops):
    kind, name, data = POOL[seed]
    ans = runner.run(kind, fuzz.mutate(data, ops))
    assert ans["outcome"] in ("accepted", "clean"), f"{name} via {ops}: {ans}"


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_hypothesis_generated(runner, seed):
    kind, data = fuzz.generated(random.Random(seed))
    ans = runner.run(kind, data)
    assert ans["outcome"] in ("accepted", "clean"), f"{data[:200]!r}: {ans}"
