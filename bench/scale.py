"""Episodes per second on the drone case study: ``--jobs 1``, ``--jobs 2`` and ``local:2``.

    python bench/scale.py                 # 40 runs, 2000 sims, depth 20, horizon 100
    python bench/scale.py --runs 100 --workers 4

The three engines run the same episodes (same seed) and must give the same results, run for
run; the table gives episodes per second and the ratio to one job. The local cluster's start
(worker processes, numba's cached machine code loaded once per worker) is timed apart, and
each engine is warmed on two other episodes first, so the ratios compare steady throughput.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.runtime.controller import MCTSSettings  # noqa: E402
from sciltl.runtime.episodes import iter_episodes  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402


def _key(r) -> tuple:
    return (r.index, r.outcome, r.steps, r.actions, r.observations, r.states, r.values)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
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

    rows, results = [], {}
    for name, jobs in (("--jobs 1", 1), (f"--jobs {a.workers}", a.workers)):
        list(iter_episodes(m, cl, c.dfa, st, warm, a.seed, a.horizon, jobs))
        t0 = time.perf_counter()
        rs = list(iter_episodes(m, cl, c.dfa, st, idx, a.seed, a.horizon, jobs))
        rows.append((name, time.perf_counter() - t0, 0.0))
        results[name] = sorted(map(_key, rs))

    try:
        from sciltl.runtime.distributed import DaskEngine
        t0 = time.perf_counter()
        with DaskEngine(f"local:{a.workers}") as eng:
            start = time.perf_counter() - t0
            list(eng.episodes(m, cl, c.dfa, st, warm, a.seed, a.horizon))
            t0 = time.perf_counter()
            rs = list(eng.episodes(m, cl, c.dfa, st, idx, a.seed, a.horizon))
            name = f"local:{a.workers}"
            rows.append((name, time.perf_counter() - t0, start))
            results[name] = sorted(map(_key, rs))
    except Exception as e:    # no dask here: report the others
        print(f"(local cluster skipped: {e})")

    base = rows[0][1]
    print(f"{'engine':<10} {'wall s':>8} {'episodes/s':>11} {'vs 1 job':>9} {'start s':>8}")
    for name, wall, start in rows:
        print(f"{name:<10} {wall:8.2f} {a.runs / wall:11.2f} {base / wall:8.2f}x {start:8.2f}")
    ref = results["--jobs 1"]
    same = all(v == ref for v in results.values())
    print("results identical run for run:", "yes" if same else "NO")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
