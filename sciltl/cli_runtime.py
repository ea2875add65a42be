"""The runtime's commands (``synth``, ``run``, ``model export``); registered by ``sciltl.cli``.

Heavy modules (numba) are imported inside the command functions, so that ``sciltlc check`` and
``sciltlc dfa`` start fast.
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def _compile(args, parse_sets):
    """The checked model, the spec's DFA and its labels."""
    from .compiler.frontend import compile_file
    from .compiler.labeling import lower

    c = compile_file(args.file, args.spec, parse_sets(args.set), args.backend, args.model)
    return c, lower(c.abstraction, eps=args.eps)


def _settings(args):
    from .runtime.controller import MCTSSettings

    return MCTSSettings(sims=args.sims, depth=args.depth, c=args.c, rollout=args.rollout,
                        reuse=args.reuse, time_budget=args.time_budget)


class _Progress:
    """A one-line progress bar on standard error (only on a terminal)."""

    def __init__(self, total: int, enabled: bool, start: int = 0):
        self.total, self.enabled, self.start = total, enabled, start
        self.t0 = time.perf_counter()
        self.ok = 0

    def __call__(self, done: int, result) -> None:
        self.ok += result.outcome == "success"
        if not self.enabled:
            return
        width = 30
        fill = int(width * done / self.total)
        el = time.perf_counter() - self.t0
        eta = el / max(done - self.start, 1) * (self.total - done)   # resumed runs took no time
        sys.stderr.write(f"\r  [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} runs, "
                         f"{self.ok} successful, {el:.0f}s elapsed, ~{eta:.0f}s left ")
        sys.stderr.flush()
        if done == self.total:
            sys.stderr.write("\n")


class _Terminated(Exception):
    """SIGTERM arrived: stop like Ctrl-C, with exit status 143."""


def _on_sigterm(signum, frame) -> None:
    raise _Terminated()


def _file_digest(path: str | None) -> str | None:
    import hashlib

    if path is None:
        return None
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return None


def run_settings(args: argparse.Namespace, c, parse_sets) -> dict:
    """What decides a run's results (stored in ``--out DIR``; ``--resume`` must match it).
    How the runs are spread (``--jobs``, ``--scheduler``) is not part of it."""
    return {"file": os.path.abspath(args.file), "file_sha256": _file_digest(args.file),
            "model": os.path.abspath(args.model) if args.model else None,
            "model_sha256": _file_digest(args.model), "spec": c.name,
            "set": parse_sets(args.set), "backend": c.backend, "eps": args.eps,
            "runs": args.runs, "seed": args.seed, "horizon": args.horizon,
            **_settings(args).as_dict()}


def cmd_synth(args: argparse.Namespace, parse_sets) -> int:
    import signal

    from .runtime.episodes import ExperimentResult, format_summary, iter_episodes
    from .runtime.labeling_eval import compile_labeling
    from .runtime.store import RunStore

    for name in ("runs", "horizon", "sims", "depth", "jobs"):
        if getattr(args, name) < 1:
            raise _usage(f"--{name} must be at least 1")
    if args.out and args.resume:
        raise _usage("give --out DIR (a new run) or --resume DIR (continue one), not both")
    if args.scheduler is not None:
        from .runtime.distributed import parse_scheduler
        parse_scheduler(args.scheduler)         # a bad address fails before compiling
    c, labeling = _compile(args, parse_sets)
    m = c.program.model
    cl = compile_labeling(labeling, m.n_states)
    settings = _settings(args)
    quiet = args.quiet or not sys.stderr.isatty()
    if not args.quiet:
        print(f"{c.program.file}: spec `{c.name}`, model {m.name} ({m.n_states} states, "
              f"{m.n_actions} actions, {m.n_obs} observations), DFA of {c.dfa.n_states} states "
              f"over {len(c.dfa.props)} propositions", file=sys.stderr)

    store, results = None, {}
    if args.resume:
        store = RunStore(args.resume)
        results = store.resume(run_settings(args, c, parse_sets))
        if not args.quiet:
            print(f"resuming {args.resume}: {len(results)} of {args.runs} runs already finished"
                  + (f", {store.dropped} torn record(s) to redo" if store.dropped else ""),
                  file=sys.stderr)
    elif args.out:
        store = RunStore(args.out)
        store.create(run_settings(args, c, parse_sets))
    todo = [i for i in range(args.runs) if i not in results]

    progress = _Progress(args.runs, not quiet, start=len(results))
    for r in sorted(results.values(), key=lambda r: r.index):   # the bar counts them too
        progress.ok += r.outcome == "success"
    code = 0
    t0 = time.perf_counter()
    old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    gen = iter_episodes(m, cl, c.dfa, settings, todo, args.seed, args.horizon, args.jobs,
                        args.scheduler)
    try:
        for r in gen:
            if r.index in results:          # a rerun of a finished episode: counted once
                continue
            results[r.index] = r
            if store:
                store.append(r)
            progress(len(results), r)
    except KeyboardInterrupt:
        code = 130
    except _Terminated:
        code = 143
    finally:
        # Stopping the workers takes a moment; a second Ctrl-C must not leave a traceback.
        old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            gen.close()
            if store:
                store.close()
        finally:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
    if code and progress.enabled:
        sys.stderr.write("\n")

    ordered = [results[i] for i in sorted(results)]
    exp = ExperimentResult(settings, args.seed, args.horizon, ordered, time.perf_counter() - t0)
    summary = exp.summary()
    summary.update(spec=c.name, file=c.program.file, model=m.name, jobs=args.jobs,
                   scheduler=args.scheduler, complete=len(ordered) == args.runs)
    title = f"synth {c.program.file} (spec {c.name}, seed {args.seed})"
    if code:
        how = "interrupted" if code == 130 else "terminated"
        title += f" — {how}: partial summary of {len(ordered)} of {args.runs} runs"
    print(format_summary(summary, title=title), flush=True)
    if store:
        store.write_summary(summary)
    if code:
        where = f"; continue with --resume {args.resume or args.out}" if store else ""
        print(f"sciltlc: {how} after {len(ordered)} of {args.runs} runs{where}",
              file=sys.stderr)
        return code
    if args.json:
        from .runtime.store import write_json_atomic
        doc = {"summary": summary, "runs": [_run_record(r, m) for r in exp.results]}
        write_json_atomic(args.json, doc)
    if args.plot:
        from .runtime.figures import plot_figure1
        plot_figure1(exp.results, args.plot,
                     title=f"{c.name}: {summary['successes']}/{summary['runs']} successful")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """A grid of synth settings from a YAML file: one table (CSV, JSON) and one plot."""
    import signal
    from pathlib import Path

    from .runtime.sweep import SweepResult, load_plan, plot_sweep, run_sweep, write_tables

    if args.jobs is not None and args.jobs < 1:
        raise _usage("--jobs must be at least 1")
    plan = load_plan(args.file)
    if args.runs is not None:
        if args.runs < 1:
            raise _usage("--runs must be at least 1")
        plan.runs = args.runs
    if args.scheduler is not None:
        from .runtime.distributed import parse_scheduler
        parse_scheduler(args.scheduler)
    out = Path(args.out) if args.out else plan.out
    total = len(plan.points())
    if not args.quiet:
        print(f"{plan.path}: {total} points x {plan.runs} runs of {plan.file.name} "
              f"(axes: {', '.join(plan.axes)})", file=sys.stderr)

    def progress(done: int, n: int, row: dict) -> None:
        if args.quiet:
            return
        shown = ", ".join(f"{k}={row[k]}" for k in plan.axes)
        lo, hi = row["wilson_lo"], row["wilson_hi"]
        print(f"  [{done}/{n}] {shown}: {row['successes']}/{row['runs']} successful "
              f"(95% CI {100 * lo:.0f}–{100 * hi:.0f}%), {row['wall_time']:.1f} s",
              file=sys.stderr, flush=True)

    res = SweepResult(plan)
    code = 0
    old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        run_sweep(plan, jobs=args.jobs, scheduler=args.scheduler, progress=progress, result=res)
    except KeyboardInterrupt:
        code = 130
    except _Terminated:
        code = 143
    finally:
        signal.signal(signal.SIGTERM, old_term)
    res.complete = code == 0
    csv_path, json_path = write_tables(res, out)
    wrote = [str(csv_path), str(json_path)]
    if res.rows:
        plot = out / "sweep.png"
        plot_sweep(res, plot)
        wrote.append(str(plot))
    print(f"sweep: {len(res.rows)} of {total} points; wrote {', '.join(wrote)}")
    if code:
        print(f"sciltlc: sweep {'interrupted' if code == 130 else 'terminated'} after "
              f"{len(res.rows)} of {total} points", file=sys.stderr)
    return code


def _run_record(r, model) -> dict:
    return {"index": r.index, "seed": r.seed, "outcome": r.outcome, "steps": r.steps,
            "actions": [model.actions[a] for a in r.actions],
            "observations": [model.observations[o] for o in r.observations],
            "binf": r.binf, "decision_times": r.decision_times, "values": r.values}


def cmd_run(args: argparse.Namespace, parse_sets) -> int:
    """Online control: print an action, read the observation, repeat until done."""
    from .compiler.diagnostics import SciltlError
    from .runtime.controller import Controller

    c, labeling = _compile(args, parse_sets)
    m = c.program.model
    ctl = Controller(m, labeling, c.dfa, sims=args.sims, depth=args.depth, c=args.c,
                     rollout=args.rollout, reuse=args.reuse, seed=args.seed,
                     time_budget=args.time_budget)
    out, inp = sys.stdout, sys.stdin
    step = 0
    line_no = 0
    while not ctl.done and (args.horizon is None or step < args.horizon):
        a = ctl.act()
        print(m.actions[a], file=out, flush=True)
        raw = inp.readline()
        while raw and not raw.strip():
            raw = inp.readline()
        line_no += 1
        if not raw:
            print(f"sciltlc run: end of input after {step} steps ({ctl.status})", file=sys.stderr)
            return 0
        obs = raw.strip()
        if obs not in m.observations:
            raise SciltlError(f"<stdin>:{line_no}: unknown observation `{obs}` (the model has: "
                              f"{', '.join(m.observations)})")
        ctl.observe(a, obs)
        step += 1
    status = {"accepted": "accepted: the spec is satisfied", "trap": "violated: the spec can "
              "no longer be satisfied"}.get(ctl.status, f"stopped at the horizon ({step} steps)")
    print(f"sciltlc run: {status} after {step} steps", file=sys.stderr)
    return 0


def cmd_model_export(args: argparse.Namespace, parse_sets) -> int:
    from .compiler.check import check_file
    from .runtime.loaders.yaml_model import write_yaml

    prog = check_file(args.file, parse_sets(args.set), args.model)
    if args.output in (None, "-"):
        write_yaml(prog.model, sys.stdout)
    else:
        write_yaml(prog.model, args.output)
        print(f"wrote {args.output}: {prog.model.n_states} states, {prog.model.n_actions} "
              f"actions, {prog.model.n_obs} observations", file=sys.stderr)
    return 0


def _usage(msg: str) -> Exception:
    from .cli import UsageError
    return UsageError(msg)


def _add_planner(p: argparse.ArgumentParser) -> None:
    p.add_argument("--spec", help="which spec (default: the first)")
    p.add_argument("--sims", type=int, default=2000, help="MCTS simulations per decision")
    p.add_argument("--time-budget", type=float, default=None, metavar="SECONDS",
                   help="search for this long per decision instead of --sims "
                        "(not reproducible bit for bit)")
    p.add_argument("--depth", type=int, default=20, help="d_max: the search and rollout depth")
    p.add_argument("--c", type=float, default=1.0, help="the UCB1 exploration constant")
    p.add_argument("--rollout", choices=["uniform", "greedy"], default="uniform",
                   help="rollout policy: uniform (the paper's) or greedy (toward acceptance)")
    p.add_argument("--reuse", action="store_true", help="keep the subtree between real steps")
    p.add_argument("--seed", type=int, default=0, help="the seed of every random draw")
    p.add_argument("--backend", default="auto", choices=["auto", "mona", "native"],
                   help="DFA construction")
    p.add_argument("--eps", type=float, default=1e-9,
                   help="tolerance of non-strict comparisons (SEMANTICS §4)")


def register(sub, add_common, parse_sets) -> None:
    """Add the runtime's subcommands to the ``sciltlc`` parser."""
    p = sub.add_parser("synth", help="closed-loop runs of the MCTS controller; statistics")
    add_common(p)
    _add_planner(p)
    p.add_argument("--runs", type=int, default=100, help="independent episodes")
    p.add_argument("--horizon", type=int, default=100, help="the most steps per episode")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (same results)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the episodes on a Dask cluster: a scheduler address "
                        "(tcp://host:8786) or local:N for N local worker processes on "
                        "127.0.0.1 (same results as --jobs 1)")
    p.add_argument("--out", metavar="DIR",
                   help="record each finished episode in DIR/episodes.jsonl and the summary "
                        "in DIR/summary.json (DIR must not hold a run already)")
    p.add_argument("--resume", metavar="DIR",
                   help="continue the run recorded in DIR (same settings), skipping the "
                        "episodes it finished")
    p.add_argument("--json", metavar="FILE", help="write every run and the summary as JSON")
    p.add_argument("--plot", metavar="FILE", help="draw the paper's Figure 1 (PNG, SVG, PDF)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or header")
    p.set_defaults(func=lambda a: cmd_synth(a, parse_sets))

    p = sub.add_parser("run", help="online control: print actions, read observations on stdin")
    add_common(p)
    _add_planner(p)
    p.add_argument("--horizon", type=int, default=None, help="stop after this many steps")
    p.set_defaults(func=lambda a: cmd_run(a, parse_sets))

    p = sub.add_parser("model", help="work with a file's model (export it as YAML)")
    msub = p.add_subparsers(dest="model_command", metavar="SUBCOMMAND", required=True)
    e = msub.add_parser("export", help="write the model in the YAML schema (docs/model-yaml.md)")
    add_common(e)
    e.add_argument("-o", "--output", metavar="FILE", help="where to write (default: stdout)")
    e.set_defaults(func=lambda a: cmd_model_export(a, parse_sets))

    p = sub.add_parser("sweep", help="run a grid of synth settings (YAML); table and plot")
    p.add_argument("file", help="a sweep file (docs/scale.md)")
    p.add_argument("--out", metavar="DIR", help="where to write sweep.csv, sweep.json, "
                   "sweep.png (default: the file's `out:`, else NAME-out beside it)")
    p.add_argument("--runs", type=int, default=None, help="episodes per point (overrides)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (overrides)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask cluster, or local:N "
                   "(overrides)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_sweep)

    from . import cli_solve

    cli_solve.register(sub, add_common, parse_sets)
