"""What the commands share: usage errors, ``--set``, the common options, compiling a spec."""
from __future__ import annotations

import argparse
from typing import Sequence

from sciltl.compiler.frontend import CompiledSpec, compile_file
from sciltl.compiler.labeling import lower
from sciltl.core.labels import Labeling
from sciltl.runtime.limits import MCTSSettings


class UsageError(Exception):
    """A command line that makes no sense (exit 2)."""


def parse_sets(items: Sequence[str] | None) -> dict[str, str]:
    """``--set NAME=VALUE`` options as a dict."""
    out: dict[str, str] = {}
    for item in items or ():
        name, eq, value = item.partition("=")
        if not eq or not name.strip() or not value.strip():
            raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def add_common(p: argparse.ArgumentParser) -> None:
    """The input file and the options every file command takes."""
    p.add_argument("file", help="a .sciltl file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a constant (repeatable)")
    p.add_argument("--model", metavar="FILE",
                   help="use this model (.yaml or .POMDP) instead of the file's own")


def compile_spec(args: argparse.Namespace) -> tuple[CompiledSpec, Labeling]:
    """The checked model, the spec's DFA and its labels."""
    c = compile_file(args.file, args.spec, parse_sets(args.set), args.backend, args.model)
    return c, lower(c.abstraction, eps=args.eps)


def settings_of(args: argparse.Namespace) -> MCTSSettings:
    """The search settings the planner options give."""
    return MCTSSettings(sims=args.sims, depth=args.depth, c=args.c, rollout=args.rollout,
                        reuse=args.reuse, time_budget=args.time_budget)


class Terminated(Exception):
    """SIGTERM arrived: stop like Ctrl-C, with exit status 143."""


def on_sigterm(signum: int, frame: object) -> None:
    """A SIGTERM handler that raises ``Terminated``."""
    raise Terminated()


def usage(msg: str) -> UsageError:
    """A usage error to raise (exit 2)."""
    return UsageError(msg)


def add_planner(p: argparse.ArgumentParser) -> None:
    """The search options of ``synth`` and ``run``."""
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
