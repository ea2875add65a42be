"""``sciltlc run``: online control, printing actions and reading observations on stdin."""
from __future__ import annotations

import argparse
import sys

from sciltl.cli.common import (add_common, add_planner, add_subcommand, planner_spec,
                               positive_int)
from sciltl.errors import SciltlError
from sciltl.runtime.controller import Controller
from sciltl.runtime.product import ACCEPTED, TIMEOUT, VIOLATED

# The last line on standard error, per outcome (the word first, as everywhere else).
_ENDINGS = {ACCEPTED: "the spec is satisfied", VIOLATED: "the spec can no longer be satisfied",
            TIMEOUT: "stopped at the horizon"}


def cmd_run(args: argparse.Namespace) -> int:
    """Online control: print an action, read the observation, repeat until done."""
    c, labeling = planner_spec(args)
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
    outcome = ctl.status if ctl.done else TIMEOUT
    print(f"sciltlc run: {outcome}: {_ENDINGS[outcome]} after {step} steps", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run``."""
    p = add_subcommand(sub, "run",
                       help="online control: print actions, read observations on stdin")
    add_common(p)
    add_planner(p)
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="stop after this many steps (default: no limit)")
    p.set_defaults(func=cmd_run)
