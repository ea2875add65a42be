"""``sciltlc synth``: closed-loop runs of the MCTS controller, with statistics."""
from __future__ import annotations

import argparse
import hashlib
import os
import signal
import sys
import time

from sciltl.cli.check import model_summary
from sciltl.cli.common import (PLOT_FORMATS, Terminated, add_common, add_planner, add_subcommand,
                               check_output, compile_spec, int_range, on_sigterm, parse_sets,
                               positive_int, scheduler_address, settings_of, usage)
from sciltl.cli.warmup import announce_compile
from sciltl.compiler.frontend import CompiledSpec
from sciltl.core.model import Model
from sciltl.experiments.distributed import parse_scheduler
from sciltl.experiments.episodes import EpisodeResult
from sciltl.experiments.executors import ExperimentResult, iter_episodes
from sciltl.experiments.figures import is_binf_spec, plot_atoms, plot_figure1
from sciltl.experiments.stats import format_summary
from sciltl.experiments.store import SUMMARY_SCHEMA, RunStore, model_file, write_json_atomic
from sciltl.experiments.trace import MAX_TRACE_VALUES, trace_header, trace_run, trace_values
from sciltl.formats.prism import parse_consts
from sciltl.runtime.controller import decision_flags, search_warnings
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.limits import MAX_JOBS
from sciltl.runtime.product import ACCEPTED

SCHEMA = "sciltl/synth/1"

class _Progress:
    """A one-line progress bar on standard error (only on a terminal)."""

    def __init__(self, total: int, enabled: bool, start: int = 0) -> None:
        self.total, self.enabled, self.start = total, enabled, start
        self.t0 = time.perf_counter()
        self.ok = 0

    def __call__(self, done: int, result: EpisodeResult) -> None:
        self.ok += result.outcome == ACCEPTED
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


def _file_digest(path: str | None) -> str | None:
    if path is None:
        return None
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return None


def run_settings(args: argparse.Namespace, c: CompiledSpec) -> dict:
    """What decides a run's results (stored in ``--out DIR``; ``--resume`` must match it).
    How the runs are spread (``--jobs``, ``--scheduler``) is not part of it."""
    return {"file": os.path.abspath(args.file), "file_sha256": _file_digest(args.file),
            "model": os.path.abspath(args.model) if args.model else None,
            "model_sha256": _file_digest(args.model),
            # The file a `model "..."` line names decides the results too (without it, --resume
            # mixed runs of two models).
            "model_file": model_file(c.program.model), "spec": c.name,
            "set": parse_sets(args.set), "backend": c.backend, "eps": args.eps,
            # A PRISM model's constants decide it too; absent without --const (older folders).
            **({"const": parse_consts(args.const)} if args.const else {}),
            "runs": args.runs, "seed": args.seed, "horizon": args.horizon,
            **settings_of(args).as_dict()}


def cmd_synth(args: argparse.Namespace) -> int:
    """Closed-loop runs with statistics; ``--out``/``--resume`` keep them in a run folder."""
    if args.out and args.resume:
        raise usage("give --out DIR (a new run) or --resume DIR (continue one), not both")
    if args.scheduler is not None:
        parse_scheduler(args.scheduler)         # a bad address fails before compiling
    # Every output path is checked before the runs: a typo must not cost the experiment.
    check_output(args.json, "--json")
    check_output(args.plot, "--plot", PLOT_FORMATS)
    if args.trace and not args.json:
        raise usage("--trace adds each step to the --json FILE: give --json too")
    c, labeling = compile_spec(args)
    m = c.program.model
    if args.trace:
        n = trace_values(m, labeling, args.runs, args.horizon)     # before the runs
        if n > MAX_TRACE_VALUES:
            raise usage(f"--trace: {args.runs:,} runs of up to {args.horizon:,} steps would "
                        f"write up to {n:,} numbers, over the limit of {MAX_TRACE_VALUES:,}; "
                        f"lower --runs or --horizon")
    cl = compile_labeling(labeling, m.n_states)
    settings = settings_of(args)
    quiet = args.quiet or not sys.stderr.isatty()
    if not args.quiet:
        print(f"{c.program.file}: spec `{c.name}`, model {m.name} ({m.n_states} states, "
              f"{m.n_actions} actions, {m.n_obs} observations), DFA of {c.dfa.n_states} states "
              f"over {len(c.dfa.props)} propositions", file=sys.stderr)

    store, results = None, {}
    if args.resume:
        store = RunStore(args.resume)
        results = store.resume(run_settings(args, c))
        if not args.quiet:
            print(f"resuming {args.resume}: {len(results)} of {args.runs} runs already finished"
                  + (f", {store.dropped} torn record(s) to redo" if store.dropped else ""),
                  file=sys.stderr)
    elif args.out:
        store = RunStore(args.out)
        store.create(run_settings(args, c))
    # A stream, not a list: --runs 10**7 alone was 400 MB of indices before the first run.
    todo = (i for i in range(args.runs) if i not in results)

    progress = _Progress(args.runs, not quiet, start=len(results))
    for r in sorted(results.values(), key=lambda r: r.index):   # the bar counts them too
        progress.ok += r.outcome == ACCEPTED
    code = 0
    t0 = time.perf_counter()
    old_term = signal.signal(signal.SIGTERM, on_sigterm)
    if args.scheduler is None:      # a cluster's workers compile at their start instead
        announce_compile("sciltlc synth")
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
    except Terminated:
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
    summary.update(spec=c.name, file=c.program.file, model=model_summary(m), jobs=args.jobs,
                   scheduler=args.scheduler, complete=len(ordered) == args.runs)
    title = f"synth {c.program.file} (spec {c.name}, seed {args.seed})"
    if code:
        how = "interrupted" if code == 130 else "terminated"
        title += f" — {how}: partial summary of {len(ordered)} of {args.runs} runs"
    roots = [x for r in ordered for x in r.roots]
    flags = [decision_flags(x) for x in roots]
    summary.update(blind_decisions=sum(b for b, _ in flags),
                   unseparated_decisions=sum(u and not b for b, u in flags))
    print(format_summary(summary, title=title), flush=True)
    for w in search_warnings(roots):
        print(f"sciltlc synth: warning: {w}", file=sys.stderr)
    if store:
        store.write_summary(summary)
    if code:
        where = f"; continue with --resume {args.resume or args.out}" if store else ""
        print(f"sciltlc: {how} after {len(ordered)} of {args.runs} runs{where}",
              file=sys.stderr)
        return code
    if args.json:
        doc = {"schema": SCHEMA, "summary": {"schema": SUMMARY_SCHEMA, **summary},
               "runs": [_run_record(r, m) for r in exp.results]}
        if args.trace:
            # Replayed from each run's actions and observations: the belief filter and the DFA
            # are deterministic, so this is what the controller saw, step by step.
            shared = trace_header(m, labeling, c.dfa, c.legend(), c.name)
            doc["trace"] = shared
            for rec, r in zip(doc["runs"], exp.results):
                rec["trace"] = trace_run(r, m, cl, c.dfa, shared["grids"])
        write_json_atomic(args.json, doc)
    if args.plot:
        # What the spec says over time; the paper's Figure 1 where the spec is about ‖b‖∞.
        head = f"{c.name}: {summary['successes']}/{summary['runs']} successful"
        if args.plot_kind == "figure1" or (args.plot_kind == "auto" and is_binf_spec(labeling, m)):
            plot_figure1(exp.results, args.plot, title=head)
        else:
            plot_atoms(exp.results, m, labeling, c.dfa, args.plot, title=head)
    return 0


def _run_record(r: EpisodeResult, model: Model) -> dict:
    return {"index": r.index, "seed": r.seed, "outcome": str(r.outcome), "steps": r.steps,
            "actions": [model.actions[a] for a in r.actions],
            "observations": [model.observations[o] for o in r.observations],
            "binf": r.binf, "decision_times": r.decision_times, "values": r.values,
            "roots": r.roots}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``synth``."""
    p = add_subcommand(sub, "synth", help="closed-loop runs of the MCTS controller; statistics")
    add_common(p)
    add_planner(p)
    p.add_argument("--runs", type=positive_int, default=100, help="independent episodes")
    p.add_argument("--horizon", type=positive_int, default=100,
                   help="the most steps per episode")
    p.add_argument("--jobs", type=int_range(1, MAX_JOBS), default=1,
                   help="worker processes (same results)")
    p.add_argument("--scheduler", metavar="ADDRESS", type=scheduler_address,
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
    p.add_argument("--trace", action="store_true",
                   help="with --json: add each run's steps (DFA state, atom values, "
                        "propositions, grid beliefs) and the DFA, for `sciltlc report`")
    p.add_argument("--plot", metavar="FILE",
                   help="plot the spec's atom values over time against their thresholds, and the "
                        "DFA state (PNG, SVG, PDF)")
    p.add_argument("--plot-kind", choices=["auto", "atoms", "figure1"], default="auto",
                   help="atoms: the spec's atoms; figure1: the paper's Figure 1 (steps to "
                        "success, mean ‖b‖∞); auto: figure1 when the spec speaks of ‖b‖∞")
    p.add_argument("--quiet", action="store_true", help="no progress bar or header")
    p.set_defaults(func=cmd_synth)
