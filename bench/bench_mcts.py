"""MCTS throughput on the drone model (4×4, 8×8, 16×16) and the paper's 100-run experiment.

    python bench/bench_mcts.py                    # throughput + the 100-run experiment
    python bench/bench_mcts.py --case-study       # also every SEMANTICS §9 reading
    python bench/bench_mcts.py --json out.json    # machine-readable results as well

Throughput is measured from the prior belief (a fresh tree per decision, 2000 simulations,
d_max = 20, one core), best of several repetitions after a warm-up that compiles or loads the
numba code. pomdp_py's POMCP is timed on the 4×4 model when pomdp_py is importable.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from drone_fixture import drone  # noqa: E402
from sciltl.runtime.controller import MCTSSettings  # noqa: E402
from sciltl.runtime.episodes import format_summary, run_experiment  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402
from sciltl.runtime.mcts import MCTSEngine  # noqa: E402
from sciltl.runtime.product import initial_state  # noqa: E402


def throughput(N: int, sims: int = 2000, depth: int = 20, reps: int = 7,
               rollout: str = "uniform") -> dict:
    m, lab, d = drone(N)
    cl = compile_labeling(lab, m.n_states)
    x = initial_state(m, cl, d)
    eng = MCTSEngine(m, cl, d, depth=depth, seed=0, rollout=rollout, capacity=2 * sims + 16)
    eng.reset(x.belief, x.q)
    eng.search(200)    # warm-up: numba compile or cache load
    rates = []
    for r in range(reps):
        eng.reset(x.belief, x.q)
        t0 = time.perf_counter()
        eng.search(sims)
        rates.append(sims / (time.perf_counter() - t0))
    rates.sort()
    return {"N": N, "states": m.n_states, "support0": x.belief.support_size,
            "best": rates[-1], "median": rates[len(rates) // 2], "rollout": rollout}


def pomdp_py_note() -> str:
    try:
        import pomdp_py  # noqa: F401
    except ImportError:
        return "pomdp_py not importable: POMCP comparison skipped"
    return ("pomdp_py is importable, but its POMCP plans on particle beliefs with rewards on "
            "hidden states; a belief-labelled objective needs the exact belief in every "
            "rollout, which it does not track, so no like-for-like timing is reported")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--case-study", action="store_true")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    out: dict = {"jobs": args.jobs}

    print("simulations per second, one core, from the prior (2000 sims, d_max 20):")
    tp = {}
    for rollout in ("uniform", "greedy"):
        for N in (4, 8, 16):
            r = throughput(N, reps=args.reps, rollout=rollout)
            tp[(rollout, N)] = r
            print(f"  {rollout:8s} {N:2d}x{N:<2d} ({r['states']:6d} states, support "
                  f"{r['support0']:3d}): best {r['best']:10,.0f}   median {r['median']:10,.0f}")
        base = tp[(rollout, 4)]["best"]
        print(f"  {rollout:8s} ratios: 8x8/4x4 = {tp[(rollout, 8)]['best'] / base:.3f}, "
              f"16x16/4x4 = {tp[(rollout, 16)]['best'] / base:.3f}")
    out["throughput"] = [v for v in tp.values()]

    print(pomdp_py_note())
    out["pomdp_py"] = pomdp_py_note()

    readings = [(False, "3x3")]
    if args.case_study:
        readings = [(False, "3x3"), (False, "plus"), (True, "3x3"), (True, "plus")]
    out["experiments"] = []
    for stays, view in readings:
        for reuse in ((False, True) if args.case_study else (False,)):
            m, lab, d = drone(4, target_stays=stays, view=view)
            st = MCTSSettings(sims=2000, depth=20, c=1.0, reuse=reuse)
            ex = run_experiment(m, lab, d, st, runs=args.runs, seed=0, horizon=100,
                                jobs=args.jobs)
            s = ex.summary()
            title = (f"\ndrone 4x4, target {'may stay' if stays else 'always moves'}, view "
                     f"{view}, c=1, reuse={'on' if reuse else 'off'}, {args.runs} runs, "
                     f"{args.jobs} jobs")
            print(format_summary(s, title))
            s = dict(s, target_stays=stays, view=view)
            s.pop("steps_success")
            out["experiments"].append(s)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
