"""``sciltlc solve``: the exact optimal probability of a spec, and the optimal policy.

    sciltlc solve examples/tiger.sciltl --spec mission --horizon 10
    sciltlc solve grid.sciltl --horizon inf --precision 1e-12
    sciltlc solve examples/tiger.sciltl --horizon 6 --policy policy.json --dot --dot-depth 2

"""
from __future__ import annotations

import argparse
import json
import sys

from sciltl.cli.common import add_common, parse_sets
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.errors import SciltlError
from sciltl.runtime.exact.solve import BEYOND_HORIZON, parse_horizon, solve
from sciltl.runtime.product import ACCEPTED, STUCK, VIOLATED


def cmd_solve(args: argparse.Namespace) -> int:
    """The exact optimum of a spec within a horizon, as text or JSON; the policy on request."""
    horizon = parse_horizon(args.horizon)
    if args.max_nodes < 1:
        raise SciltlError(f"--max-nodes must be at least 1 (got {args.max_nodes})")
    if not args.precision > 0:
        raise SciltlError(f"--precision must be positive (got {args.precision})")
    c = compile_file(args.file, spec=args.spec, sets=parse_sets(args.set),
                     model_path=args.model)
    model = c.program.model
    r = solve(model, lower(c.abstraction), c.dfa, horizon, precision=args.precision,
              max_nodes=args.max_nodes)
    if args.policy:
        r.policy.write_json(args.policy, args.policy_depth)
    if args.dot:
        sys.stdout.write(r.policy.to_dot(args.dot_depth))
        return 0
    d = r.as_dict()
    d["spec"] = c.name
    d["model"] = model.name
    if args.json:
        json.dump(d, sys.stdout, indent=2)
        print()
        return 0
    hz = "inf" if horizon is None else str(horizon)
    print(f"spec {c.name} on model {model.name}, horizon {hz}"
          + (" (at most that many actions)" if horizon is not None else ""))
    print(f"value: {r.value:.12g}")
    if r.root_status == ACCEPTED:
        print("optimal first action: none needed (the initial belief already satisfies it)")
    elif r.root_status == VIOLATED:
        print("optimal first action: none (the initial belief already violates it)")
    elif r.root_status == BEYOND_HORIZON:
        print("optimal first action: any (acceptance is farther than the horizon in the DFA)")
    elif r.root_status == STUCK:
        print("optimal first action: none (no action is available in the initial belief)")
    else:
        print("optimal first action(s): " + ", ".join(r.best_action_names))
        vals = ", ".join(f"{model.actions[a]} {v:.6g}" for a, v in r.action_values.items())
        print(f"action values: {vals}")
    extra = f", {r.iterations} value-iteration sweeps" if horizon is None else ""
    print(f"nodes expanded: {r.nodes} ({r.beliefs} distinct beliefs{extra}), "
          f"{r.seconds:.2f} s")
    if args.policy:
        print(f"policy written to {args.policy}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``solve`` to the ``sciltlc`` subcommands."""
    p = sub.add_parser("solve", help="the exact optimal probability of a spec within a horizon "
                                     "(expectimax over product beliefs)",
                       description="Compute V*_D(b0), the largest probability of satisfying the "
                                   "spec with at most D actions, by expectimax over the "
                                   "reachable product beliefs (docs/solver.md).")
    add_common(p)
    p.add_argument("--spec", help="which spec (default: the first)")
    p.add_argument("--horizon", required=True, metavar="D",
                   help="the most actions allowed, or `inf` (value iteration; only where the "
                        "reachable product beliefs are finite, e.g. fully observable models)")
    p.add_argument("--precision", type=float, default=1e-10,
                   help="--horizon inf: stop value iteration when no value moves by more than "
                        "this in a sweep (default 1e-10)")
    p.add_argument("--max-nodes", type=int, default=1_000_000, metavar="N",
                   help="give up past N product nodes (default 1000000)")
    p.add_argument("--policy", metavar="FILE",
                   help="write the optimal policy as a JSON tree over action/observation "
                        "histories")
    p.add_argument("--policy-depth", type=int, default=None, metavar="K",
                   help="levels of the --policy tree (default: the horizon; 20 for inf)")
    p.add_argument("--dot", action="store_true",
                   help="print the first levels of the policy as Graphviz DOT instead")
    p.add_argument("--dot-depth", type=int, default=3, metavar="K",
                   help="levels drawn by --dot (default 3)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_solve)
