"""Where the search loses against the exact optimum, decision by decision (docs/quality.md).

    python bench/regret.py twotargets                       # the new default, 200 runs
    python bench/regret.py twotargets --config old --runs 400
    python bench/regret.py twotargets --config t4:time_budget=0.004
    python bench/regret.py probe --config new --config old  # side by side

For a problem of ``bench/quality.py`` (one the exact solver reaches) it solves ``V*_H`` once,
runs the search as ``bench/quality.py`` does, and reads every decision against the optimal
policy at the same steps left: the regret ``V*(b_t) - Q*(b_t, a_t)`` of the action taken.
A run loses against ``V*_H``, in expectation, the sum of its regrets (the performance
difference of the two policies), so the mean per step says which decisions cost the success,
and the histories most often wrong say where. ``--config`` takes ``bench/quality.py``'s
``NAME:key=value,...`` over the defaults, or ``old`` / ``new`` alone.
"""
from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from quality import PROBLEMS, old_default, parse_config  # noqa: E402

from sciltl.api import solve_spec  # noqa: E402
from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.experiments.executors import iter_episodes  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402
from sciltl.runtime.product import ACCEPTED  # noqa: E402


def regrets(policy, actions: list[int], observations: list[int]) -> list[float]:
    """The regret of each decision of one run (until the run leaves the solved product:
    acceptance, the trap or the horizon)."""
    out = []
    for t, a in enumerate(actions):
        q = policy.action_values(list(zip(actions[:t], observations[:t])))
        if not q:
            break
        out.append(max(q.values()) - q[a])
    return out


def measure(problem, settings: MCTSSettings, runs: int, seed: int, jobs: int,
            solved=None) -> dict:
    """Success, V*_H and the mean regret per step of ``runs`` runs; the costliest
    (history, action) pairs."""
    c = compile_file(problem.file, sets=dict(problem.sets))
    model = c.program.model
    cl = compile_labeling(lower(c.abstraction), model.n_states)
    res = solved if solved is not None else solve_spec(c, problem.horizon)
    per_step: dict[int, float] = collections.defaultdict(float)
    where: collections.Counter = collections.Counter()
    won = 0
    for ep in iter_episodes(model, cl, c.dfa, settings, range(runs), seed, problem.horizon,
                            jobs):
        won += ep.outcome == ACCEPTED
        for t, r in enumerate(regrets(res.policy, ep.actions, ep.observations)):
            per_step[t] += r
            if r > 1e-9:
                hist = tuple(model.actions[x] for x in ep.actions[:t])
                where[(hist, model.actions[ep.actions[t]], round(r, 4))] += 1
    return {"vstar": res.value, "successes": won, "runs": runs,
            "regret": {t: v / runs for t, v in sorted(per_step.items())},
            "where": where.most_common(8), "solved": res}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", help="a problem of bench/quality.py: "
                    + ", ".join(p.name for p in PROBLEMS if p.solve))
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--sims", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--config", action="append", default=[], metavar="NAME:K=V,...",
                    help="a setting (repeatable); 'old' or 'new' alone for those")
    args = ap.parse_args(argv)
    by_name = {p.name: p for p in PROBLEMS if p.solve}
    if args.problem not in by_name:
        ap.error(f"unknown problem {args.problem!r}; choose from {', '.join(by_name)}")
    if args.runs < 1 or args.sims < 1:
        ap.error("--runs and --sims must be at least 1")
    problem = by_name[args.problem]
    configs = []
    for text in args.config or ["new"]:
        if text == "old":
            configs.append(("old", old_default(sims=args.sims)))
        elif text == "new":
            configs.append(("new", MCTSSettings(sims=args.sims)))
        else:
            name, s = parse_config(text)
            s.sims = args.sims
            configs.append((name, s))
    solved = None
    for name, s in configs:
        m = measure(problem, s, args.runs, args.seed, args.jobs, solved)
        solved = m["solved"]
        lost = sum(m["regret"].values())
        print(f"{problem.name} ({name}): V*_{problem.horizon} = {m['vstar']:.3f}; success "
              f"{m['successes']}/{m['runs']} = {m['successes'] / m['runs']:.3f}; mean regret "
              f"{lost:.4f} (V* - regret = {m['vstar'] - lost:.3f})")
        print("  per step: " + ", ".join(f"t={t} {v:.4f}" for t, v in m["regret"].items()))
        for (hist, act, r), n in m["where"]:
            print(f"  {n:4d} runs took {act!r} after {list(hist)} (regret {r})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
