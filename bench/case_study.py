"""The paper's case study under every reading of its open choices (SEMANTICS §9).

    python bench/case_study.py                 # 100 runs per reading, as in the paper
    python bench/case_study.py --runs 500 --jobs 2

Prints one markdown table row per reading (what docs/case-study.md shows). Each row is exactly
what `sciltlc synth examples/drone.sciltl --set STAY=.. --set DIAG=.. [--reuse] [--c C]
--runs R --sims 2000 --depth 20 --horizon 100 --seed S` prints.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402
from sciltl.experiments.executors import run_experiment  # noqa: E402

READINGS = [  # (target may stay, diagonal cells in view, tree reuse, c)
    (False, True, False, 1.0), (False, True, True, 1.0),
    (False, False, False, 1.0), (False, False, True, 1.0),
    (True, True, False, 1.0), (True, True, True, 1.0),
    (True, False, False, 1.0), (True, False, True, 1.0),
    (False, True, False, 0.5), (False, True, False, 2.0),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sims", type=int, default=2000)
    args = ap.parse_args()
    print("| target may stay | diagonal in view | reuse | c | success (95% CI) | steps of "
          "successes (mean ± sd) | violated | timeout | ms / decision |")
    print("|---|---|---|---|---|---|---|---|---|")
    for stay, diag, reuse, c in READINGS:
        comp = compile_file(ROOT / "examples" / "drone.sciltl",
                            sets={"STAY": str(stay).lower(), "DIAG": str(diag).lower()})
        st = MCTSSettings(sims=args.sims, depth=20, c=c, reuse=reuse)
        exp = run_experiment(comp.program.model, lower(comp.abstraction), comp.dfa, st,
                             runs=args.runs, seed=args.seed, horizon=100, jobs=args.jobs)
        s = exp.summary()
        lo, hi = s["wilson95"]
        print(f"| {'yes' if stay else 'no'} | {'yes' if diag else 'no'} | "
              f"{'on' if reuse else 'off'} | {c:g} | {s['successes']}/{s['runs']} "
              f"({100 * lo:.0f}–{100 * hi:.0f}%) | {s['steps_success_mean']:.2f} ± "
              f"{s['steps_success_std']:.2f} | {s['failures']['violated']} | "
              f"{s['failures']['timeout']} | {1e3 * s['decision_time_mean']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
