"""Episodes per second on the drone case study: ``--jobs 1``, ``--jobs 2`` and ``local:2``.

    python bench/scale.py                 # the paper's 100 runs, 2000 sims, depth 20, 3 rounds
    python bench/scale.py --runs 40 --rounds 1 --workers 4

The three engines run the same episodes (same seed) and must give the same results, run for
run; the table gives episodes per second and the ratio to one job. The local cluster's start
(worker processes, numba's cached machine code loaded once per worker) is timed apart, and
each engine is warmed on two other episodes first, so the ratios compare steady throughput.

A shared machine's speed drifts by tens of percent within minutes, so the engines take turns:
each round runs all three (in a rotated order) and its ratios compare runs minutes apart; the
summary is the median over rounds. Each round also times plain CPU loops, one and then
``--workers`` at once: a gauge of what the host gives parallel work at that moment (on a
shared two-core host it has been seen anywhere from 1.1x to 2.5x within minutes). The whole
experiment is the unit, tail included: its last episodes leave workers idle, which is part of
what a parallel run costs.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402
from sciltl.experiments.distributed import DaskEngine  # noqa: E402
from sciltl.experiments.executors import iter_episodes  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402


def _spin(n: int) -> float:
    """Seconds for a pure-Python loop: the machine's own speed, with no sciltl in it."""
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i % 7
    return time.perf_counter() - t0


def machine_parallelism(workers: int, n: int = 2_000_000) -> float:
    """How much faster ``workers`` copies of a pure CPU loop finish at once than one after
    another, now: a gauge of what the machine gives parallel work (a shared host's cores are
    often not all there)."""
    one = _spin(n)
    with mp.get_context("spawn").Pool(workers) as pool:
        pool.map(_spin, [1000] * workers)      # started and warm
        t0 = time.perf_counter()
        pool.map(_spin, [n] * workers)
        together = time.perf_counter() - t0
    return workers * one / together


def _key(r) -> tuple:
    return (r.index, r.outcome, r.steps, r.actions, r.observations, r.states, r.values)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--sims", type=int, default=2000)
    ap.add_argument("--depth", type=int, default=20)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2, help="for --jobs N and local:N")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    a = ap.parse_args()

    sets = dict(s.split("=", 1) for s in a.set)
    c = compile_file(ROOT / "examples" / "drone.sciltl", sets=sets)
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    st = MCTSSettings(sims=a.sims, depth=a.depth)
    idx = list(range(a.runs))
    warm = [a.runs, a.runs + 1]      # two other episodes of the same seed
    print(f"drone {m.n_states} states; {a.runs} runs, sims={a.sims}, depth={a.depth}, "
          f"horizon={a.horizon}, seed={a.seed}; {os.cpu_count()} CPUs "
          f"(load average {os.getloadavg()[0]:.2f})")

    engines: list[tuple[str, object]] = [
        ("--jobs 1", lambda ix: iter_episodes(m, cl, c.dfa, st, ix, a.seed, a.horizon, 1)),
        (f"--jobs {a.workers}",
         lambda ix: iter_episodes(m, cl, c.dfa, st, ix, a.seed, a.horizon, a.workers))]
    cluster = None
    start = 0.0
    try:
        t0 = time.perf_counter()
        cluster = DaskEngine(f"local:{a.workers}")
        start = time.perf_counter() - t0
        engines.append((f"local:{a.workers}",
                        lambda ix: cluster.episodes(m, cl, c.dfa, st, ix, a.seed, a.horizon)))
        print(f"local cluster of {a.workers} workers started in {start:.2f} s")
    except Exception as e:    # no dask here: report the others
        print(f"(local cluster skipped: {e})")

    try:
        for _, run in engines:
            list(run(warm))
        walls: dict[str, list[float]] = {name: [] for name, _ in engines}
        results: dict[str, list] = {}
        machine: list[float] = []
        for r in range(a.rounds):
            order = engines[r % len(engines):] + engines[:r % len(engines)]
            for name, run in order:
                t0 = time.perf_counter()
                rs = list(run(idx))
                walls[name].append(time.perf_counter() - t0)
                key = sorted(map(_key, rs))
                if results.setdefault(name, key) != key:
                    print(f"{name}: round {r} differs from its round 0")
                    results[name] = None
            machine.append(machine_parallelism(a.workers))
            base = walls["--jobs 1"][-1]
            print(f"round {r + 1}: " + ", ".join(
                f"{name} {w[-1]:.1f} s ({base / w[-1]:.2f}x)" for name, w in walls.items())
                + f"; {a.workers} plain CPU loops at once: {machine[-1]:.2f}x", flush=True)
    finally:
        if cluster is not None:
            cluster.close()

    ratios = {name: sorted(b / x for b, x in zip(walls["--jobs 1"], w))
              for name, w in walls.items()}
    print(f"\n{'engine':<10} {'median s':>9} {'episodes/s':>11} {'vs 1 job':>9} "
          f"{'range':>13}")
    for name, w in walls.items():
        med = statistics.median(w)
        rr = ratios[name]
        print(f"{name:<10} {med:9.2f} {a.runs / med:11.2f} "
              f"{statistics.median(rr):8.2f}x {rr[0]:6.2f}-{rr[-1]:.2f}x")
    print(f"{a.workers} plain CPU loops at once (the machine's gauge): median "
          f"{statistics.median(machine):.2f}x, range {min(machine):.2f}-{max(machine):.2f}x")
    ref = results["--jobs 1"]
    same = ref is not None and all(v == ref for v in results.values())
    print("results identical run for run:", "yes" if same else "NO")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
