"""``sciltlc sweep``: a grid of synth settings from a YAML file, one table and one plot."""
from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from sciltl.cli.common import (Terminated, add_subcommand, int_range, on_sigterm, positive_int,
                               scheduler_address, usage)
from sciltl.experiments.distributed import parse_scheduler
from sciltl.experiments.sweep import SweepResult, load_plan, plot_sweep, run_sweep, write_tables
from sciltl.runtime.limits import MAX_JOBS


def _check_out_dir(out: Path, what: str) -> None:
    """A usage error, before the first point runs, unless the tables can be written to
    ``out``: a folder, or one that can be made in a writable folder (after every point had
    run, an unwritable ``out`` lost all the results)."""
    if out.exists() and not out.is_dir():
        raise usage(f"{what} {out}: is a file, not a folder")
    here = out
    while not here.exists():
        here = here.parent
    if not here.is_dir() or not os.access(here, os.W_OK | os.X_OK):
        raise usage(f"{what} {out}: {here} is not a writable folder")


def cmd_sweep(args: argparse.Namespace) -> int:
    """A grid of synth settings from a YAML file: one table (CSV, JSON) and one plot."""
    if args.jobs is not None and args.jobs < 1:
        raise usage("--jobs must be at least 1")
    plan = load_plan(args.file)
    if args.runs is not None:
        if args.runs < 1:
            raise usage("--runs must be at least 1")
        plan.runs = args.runs
    if args.scheduler is not None:
        parse_scheduler(args.scheduler)
    elif plan.scheduler is not None:
        try:        # as --scheduler is checked, before the first point
            scheduler_address(plan.scheduler)
        except argparse.ArgumentTypeError as e:
            raise usage(f"{plan.path}: scheduler: {e}") from None
    out = Path(args.out) if args.out else plan.out
    _check_out_dir(out, "--out" if args.out else f"{plan.path}: out:")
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
    old_term = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        run_sweep(plan, jobs=args.jobs, scheduler=args.scheduler, progress=progress, result=res)
    except KeyboardInterrupt:
        code = 130
    except Terminated:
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


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep``."""
    p = add_subcommand(sub, "sweep", help="run a grid of synth settings (YAML); table and plot")
    p.add_argument("file", help="a sweep file (docs/scale.md)")
    p.add_argument("--out", metavar="DIR", help="where to write sweep.csv, sweep.json, "
                   "sweep.png (default: the file's `out:`, else NAME-out beside it)")
    p.add_argument("--runs", type=positive_int, default=None,
                   help="episodes per point (overrides)")
    p.add_argument("--jobs", type=int_range(1, MAX_JOBS), default=None,
                   help="worker processes (overrides)")
    p.add_argument("--scheduler", metavar="ADDRESS", type=scheduler_address,
                   help="a Dask cluster, or local:N (overrides)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_sweep)
