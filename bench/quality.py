"""Planning quality against the exact optimum: MCTS success beside V*_H (docs/quality.md).

    python bench/quality.py                          # every problem, 400 runs, old vs new
    python bench/quality.py --problems probe,tiger --runs 100 --jobs 2
    python bench/quality.py --equal-time             # also both at the old default's time
    python bench/quality.py --config la:rollout=lookahead,init=none   # an extra column
    python bench/quality.py --smoke                  # seconds: what the test suite runs

For each problem of ``bench/problems/`` (and the paper's drone) it prints ``V*_H`` from the
exact solver (``sciltlc solve --horizon H``), then per search setting the success over the
runs with its 95% Wilson interval and the mean time per decision: the same runs as
``sciltlc synth FILE --horizon H --runs R --seed S`` with that setting (``old``: the paper's
Algorithm 1, ``--rollout uniform --init none``, depth 20; ``new``: the current defaults).
``--equal-time`` reruns every setting with ``--time-budget`` set to the old default's mean
time per decision on that problem, so the comparison is at equal wall time (those runs depend
on the machine's speed, unlike the others). ``--json FILE`` keeps every number.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.api import solve_spec  # noqa: E402
from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.experiments.executors import iter_episodes  # noqa: E402
from sciltl.experiments.stats import wilson_interval  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402
from sciltl.runtime.product import ACCEPTED  # noqa: E402

PROBLEMS_DIR = ROOT / "bench" / "problems"


@dataclass(frozen=True)
class Problem:
    """A benchmark problem: a spec file, the horizon H of its runs and of ``solve``."""

    name: str
    file: Path
    horizon: int
    shape: str                  # what it tests, for the table
    solve: bool = True          # whether V*_H is in reach of the exact solver
    sets: tuple = ()            # --set NAME=VALUE pairs


PROBLEMS = [
    Problem("probe", PROBLEMS_DIR / "probe.sciltl", 4,
            "binary search: 11 probes, one splits evenly"),
    Problem("rocks", PROBLEMS_DIR / "rocks.sciltl", 14, "sensing accuracy falls with distance"),
    Problem("diagnose", PROBLEMS_DIR / "diagnose.sciltl", 7, "test, then treat"),
    Problem("twotargets", PROBLEMS_DIR / "twotargets.sciltl", 8, "two hidden targets"),
    Problem("careful", PROBLEMS_DIR / "careful.sciltl", 4, "`U`: stay calm while sensing"),
    Problem("deadlines", PROBLEMS_DIR / "deadlines.sciltl", 9, "two `F[<=k]` deadlines"),
    Problem("maze4x3", PROBLEMS_DIR / "maze4x3.sciltl", 8, "Cassandra's 4x3 maze"),
    Problem("tiger", PROBLEMS_DIR / "tiger.sciltl", 8, "Tiger, `!opened U sure`"),
    Problem("drone", ROOT / "examples" / "drone.sciltl", 100, "the paper's case study",
            solve=False),
]


def old_default(**kw: object) -> MCTSSettings:
    """The default before this benchmark: the paper's Algorithm 1 (uniform rollouts, no node
    initialisation, depth 20 whatever the horizon)."""
    return MCTSSettings.paper(**kw)


def parse_config(text: str) -> tuple[str, MCTSSettings]:
    """``name:key=value,key=value`` over the current defaults (``MCTSSettings`` fields)."""
    name, _, body = text.partition(":")
    kw: dict = {}
    fields = MCTSSettings.__dataclass_fields__
    for item in filter(None, body.split(",")):
        k, _, v = item.partition("=")
        if k not in fields:
            raise SystemExit(f"--config: unknown setting {k!r}; known: {', '.join(fields)}")
        default = getattr(MCTSSettings(), k)
        if isinstance(default, bool):
            kw[k] = v.lower() in ("1", "true", "yes", "on")
        elif isinstance(default, int):
            kw[k] = int(v)
        elif isinstance(default, float) or k == "time_budget":
            kw[k] = float(v)
        else:
            kw[k] = v
    return name, MCTSSettings(**kw)


def run_setting(p: Problem, model, cl, dfa, settings: MCTSSettings, runs: int, seed: int,
                jobs: int) -> dict:
    """Success (Wilson interval), time per decision and blind decisions of ``runs`` runs."""
    t0 = time.perf_counter()
    res = list(iter_episodes(model, cl, dfa, settings, range(runs), seed, p.horizon, jobs))
    wall = time.perf_counter() - t0
    k = sum(r.outcome == ACCEPTED for r in res)
    lo, hi = wilson_interval(k, runs)
    times = [t for r in res for t in r.decision_times]
    roots = [x for r in res for x in r.roots]
    blind = sum(x["accepting_sims"] == 0 for x in roots)
    return {"successes": k, "runs": runs, "rate": k / runs, "ci": [lo, hi],
            "ms_per_decision": 1000 * sum(times) / max(len(times), 1),
            "decisions": len(times), "blind_decisions": blind, "wall_s": wall,
            "settings": settings.as_dict()}


def _fmt(r: dict) -> str:
    return (f"{100 * r['rate']:.1f}% ({100 * r['ci'][0]:.1f}–{100 * r['ci'][1]:.1f}), "
            f"{r['ms_per_decision']:.1f} ms")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print markdown tables (and write ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--sims", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--problems", help="comma-separated names (default: all)")
    ap.add_argument("--config", action="append", default=[], metavar="NAME:K=V,...",
                    help="an extra setting to compare (over the current defaults)")
    ap.add_argument("--no-defaults", action="store_true",
                    help="only the --config settings, not old and new")
    ap.add_argument("--equal-time", action="store_true",
                    help="also run every setting at the old default's time per decision")
    ap.add_argument("--equal-time-from", metavar="FILE",
                    help="only the equal-time runs, at the old default's time per decision "
                         "recorded in FILE (an earlier --json)")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--smoke", action="store_true",
                    help="a few runs of two small problems with few simulations (the test)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.runs, args.sims = 3, 50
        args.problems = args.problems or "tiger,careful"
    names = args.problems.split(",") if args.problems else [p.name for p in PROBLEMS]
    known = {p.name: p for p in PROBLEMS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SystemExit(f"unknown problem(s) {', '.join(unknown)}; known: {', '.join(known)}")
    configs: list[tuple[str, MCTSSettings]] = []
    if not args.no_defaults:
        configs += [("old", old_default()), ("new", MCTSSettings())]
    configs += [parse_config(c) for c in args.config]
    configs = [(n, replace(s, sims=args.sims)) for n, s in configs]

    out: dict = {"runs": args.runs, "sims": args.sims, "seed": args.seed, "problems": {}}
    earlier = json.loads(Path(args.equal_time_from).read_text())["problems"] \
        if args.equal_time_from else None
    if earlier is not None:
        args.equal_time = True
    for name in names:
        p = known[name]
        spec = compile_file(p.file, sets=dict(p.sets))
        model = spec.program.model
        lab = lower(spec.abstraction)
        cl = compile_labeling(lab, model.n_states)
        row: dict = {"shape": p.shape, "horizon": p.horizon, "states": model.n_states}
        if p.solve and earlier is not None:
            row["vstar"], row["solve_s"] = earlier[name]["vstar"], earlier[name]["solve_s"]
        elif p.solve:
            t0 = time.perf_counter()
            sol = solve_spec(spec, horizon=p.horizon)
            row["vstar"] = sol.value
            row["solve_s"] = time.perf_counter() - t0
        for cname, s in configs:
            if earlier is not None:
                row[cname] = earlier[name][cname]
                continue
            row[cname] = run_setting(p, model, cl, spec.dfa, s, args.runs, args.seed, args.jobs)
        if args.equal_time and "old" in row:
            budget = row["old"]["ms_per_decision"] / 1000
            row["budget_ms"] = 1000 * budget
            for cname, s in configs:
                row[cname + "@t"] = run_setting(p, model, cl, spec.dfa,
                                                replace(s, time_budget=budget), args.runs,
                                                args.seed, args.jobs)
        out["problems"][name] = row
        vs = f"V*_{p.horizon} = {row['vstar']:.3f}" if "vstar" in row else "no V*"
        print(f"{name}: {vs}; " + "; ".join(f"{c}: {_fmt(row[c])}" for c, _ in configs),
              file=sys.stderr, flush=True)

    print("\n| problem | H | V*_H | " + " | ".join(c for c, _ in configs) + " |")
    print("|---|---:|---:|" + "---|" * len(configs))
    for name, row in out["problems"].items():
        vs = f"{row['vstar']:.3f}" if "vstar" in row else "—"
        print(f"| {name} | {row['horizon']} | {vs} | "
              + " | ".join(_fmt(row[c]) for c, _ in configs) + " |")
    if args.equal_time:
        print("\n| problem | time per decision | " + " | ".join(c for c, _ in configs) + " |")
        print("|---|---:|" + "---|" * len(configs))
        for name, row in out["problems"].items():
            if "budget_ms" in row:
                print(f"| {name} | {row['budget_ms']:.1f} ms | "
                      + " | ".join(_fmt(row[c + '@t']) for c, _ in configs) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
