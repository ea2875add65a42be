"""Does MCTS converge to the exact optimum? Root estimates against ``V*_D`` as simulations grow.

For each small case, ``sciltl.runtime.exact.solve`` gives the exact ``V*_D(b_0)`` and the optimal
first actions with horizon ``D``; the controller then searches from ``b_0`` with ``d_max = D``
(the engine's depth counts actions from the root and pays 1 when acceptance comes within
``d_max`` of them: the same quantity) and ``n`` simulations, for many seeds. Reported per ``n``:
the mean absolute error ``|V̂(b_0) - V*_D|`` of the root estimate (``Controller.value``, the
running mean of the chosen action) and how often the chosen action is an optimal one.

    python bench/convergence.py                  # the full sweep, docs/convergence.png
    python bench/convergence.py --seeds 5 --max-sims 10000 --out /tmp/c.png
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.compiler.frontend import compile_file, compile_text  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.runtime.controller import Controller  # noqa: E402
from sciltl.runtime.exact.solve import solve  # noqa: E402

# A fully observable gamble: "go" advances with probability 1/2 (three steps to the goal),
# "risky" jumps to the goal with probability 0.3 and dies otherwise. With D = 4 going is worth
# 0.4625, the gamble 0.3; V*_3 = 0.35 and V*_5 = 0.59375 differ, so the depth must match.
CHAIN = (ROOT / "examples" / "chain.sciltl").read_text()


@dataclass
class Case:
    """A small model and objective with a horizon the exact solver handles."""

    name: str
    source: str          # a path under the repository, or inline text
    spec: str
    depth: int
    inline: bool = False

    def compiled(self):
        if self.inline:
            return compile_text(self.source, spec=self.spec)
        return compile_file(ROOT / self.source, spec=self.spec)


CASES = [
    Case("tiger mission (D=5)", "examples/tiger.sciltl", "mission", 5),
    Case("chain gamble (D=4)", CHAIN, "reach", 4, inline=True),
    Case("patrol catch (D=4)", "examples/patrol.sciltl", "catch", 4),
]
SIMS = [10, 30, 100, 300, 1000, 3000, 10000, 30000, 100000]


def exact(case: Case) -> dict:
    """``V*_D``, the optimal first actions and the solver's node count."""
    c = case.compiled()
    r = solve(c.program.model, lower(c.abstraction), c.dfa, case.depth)
    return {"value": r.value, "best": sorted(r.best_actions), "nodes": r.nodes,
            "action_values": {c.program.model.actions[a]: v for a, v in r.action_values.items()}}


def mcts_runs(case: Case, sims: list[int], seeds: list[int], c_ucb: float = 1.0) -> dict:
    """Per simulation count: root estimates and chosen actions, one per seed."""
    cs = case.compiled()
    m, lab, dfa = cs.program.model, lower(cs.abstraction), cs.dfa
    out = {}
    for n in sims:
        vals, acts = [], []
        for seed in seeds:
            ctl = Controller(m, lab, dfa, sims=n, depth=case.depth, c=c_ucb, seed=seed)
            acts.append(int(ctl.act()))
            vals.append(float(ctl.value))
        out[n] = (vals, acts)
    return out


def summarize(case: Case, sims: list[int], seeds: list[int], c_ucb: float = 1.0) -> dict:
    """Mean absolute error and agreement frequency per simulation count."""
    ex = exact(case)
    runs = mcts_runs(case, sims, seeds, c_ucb)
    rows = []
    for n in sims:
        vals, acts = runs[n]
        err = np.abs(np.asarray(vals) - ex["value"])
        rows.append({"sims": n, "mae": float(err.mean()), "sd": float(err.std()),
                     "agree": float(np.mean([a in ex["best"] for a in acts])),
                     "mean_estimate": float(np.mean(vals))})
    return {"case": case.name, "depth": case.depth, "exact": ex, "rows": rows}


def plot(results: list[dict], out: Path) -> None:
    """Error and agreement against simulations, one line per case, saved to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for res in results:
        n = np.array([r["sims"] for r in res["rows"]], float)
        mae = np.array([r["mae"] for r in res["rows"]])
        ax1.loglog(n, np.maximum(mae, 1e-6), "o-",
                   label=f"{res['case']}, V*={res['exact']['value']:.4f}")
        ax2.semilogx(n, [r["agree"] for r in res["rows"]], "o-", label=res["case"])
    n = np.array(SIMS, float)
    ref = results[0]["rows"][2]["mae"] if results and len(results[0]["rows"]) > 2 else 0.5
    ax1.loglog(n, ref * np.log(n) / n * (100 / np.log(100)), "k--", lw=1,
               label="∝ log n / n (UCT bias)")
    ax1.loglog(n, ref * np.sqrt(100 / n), "k:", lw=1, label="∝ 1/√n")
    ax1.set_xlabel("simulations per decision n")
    ax1.set_ylabel("mean |V̂(b₀) − V*_D|")
    ax1.set_title("root value error (log-log)")
    ax1.legend(fontsize=7)
    ax2.set_xlabel("simulations per decision n")
    ax2.set_ylabel("P(chosen action is optimal)")
    ax2.set_ylim(-0.02, 1.02)
    ax2.set_title("agreement with the exact optimal action")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds per point (default 20)")
    ap.add_argument("--max-sims", type=int, default=100000)
    ap.add_argument("--c", type=float, default=1.0, help="UCB constant (default 1)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "convergence.png"))
    ap.add_argument("--json", help="also write the numbers here")
    args = ap.parse_args(argv)
    sims = [n for n in SIMS if n <= args.max_sims]
    seeds = list(range(args.seeds))
    results = []
    for case in CASES:
        t0 = time.perf_counter()
        res = summarize(case, sims, seeds, args.c)
        res["seconds"] = time.perf_counter() - t0
        results.append(res)
        ex = res["exact"]
        print(f"{case.name}: V* = {ex['value']:.6f}, optimal {ex['action_values']}, "
              f"{ex['nodes']} solver nodes ({res['seconds']:.1f} s)")
        for r in res["rows"]:
            print(f"  n={r['sims']:>6}  mean |error| {r['mae']:.5f} (sd {r['sd']:.5f})  "
                  f"mean estimate {r['mean_estimate']:.5f}  agreement {r['agree']:.2f}")
    plot(results, Path(args.out))
    print(f"wrote {args.out}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
