"""What the commands share: usage errors, ``--set``, the common options, compiling a spec,
the validation of option values and of output paths.

Every option means the same on every command that takes it (``--spec``, ``--backend``,
``--eps``, ``--timeout`` on ``check``, ``dfa``, ``solve``, ``synth`` and ``run``); a value that
makes no sense is a usage error (exit 2, with the subcommand's usage), found before any work.
"""
from __future__ import annotations

import argparse
import math
import os
import re
from pathlib import Path
from typing import Callable, Sequence

from sciltl.compiler.frontend import CompiledSpec, compile_file
from sciltl.core.labels import Labeling
from sciltl.formats.prism import parse_consts
from sciltl.runtime.limits import (INIT_NAMES, MAX_DEPTH, MAX_SEED, MAX_SIMS, MAX_STEPS,
                                   MAX_THREADS, ROLLOUT_NAMES, MCTSSettings)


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


class HelpFormatter(argparse.HelpFormatter):
    """Shows every option's default in ``--help`` (unless its help already says it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        # `is`, not `in`: a default of 0 (--seed) equals False and must still be shown.
        if "%(default)" in text or "default" in text or d is None or d is False \
                or d is argparse.SUPPRESS:
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            text += " (default: %(default)s)"
        return text


def add_subcommand(sub: argparse._SubParsersAction, name: str, **kw: object
                   ) -> argparse.ArgumentParser:
    """A subcommand's parser that shows defaults and knows itself (for usage on errors)."""
    p = sub.add_parser(name, formatter_class=HelpFormatter, **kw)  # type: ignore[arg-type]
    p.set_defaults(_parser=p)
    return p


# ---- option value types: argparse turns their ValueError into a usage error (exit 2) ----------

def _number(text: str, kind: type) -> float:
    # int() and float() read any script's digits ('٣', '３'); an option takes ASCII ones, as
    # the language does.
    if not text.isascii():
        raise argparse.ArgumentTypeError(f"not {'an integer' if kind is int else 'a number'}: "
                                         f"{text!r} (ASCII digits only)")
    try:
        v = kind(text)
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"not {'an integer' if kind is int else 'a number'}: "
                                         f"{text!r}") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, not {text!r}")
    return v


def int_range(lo: int, hi: int) -> Callable[[str], int]:
    """An integer option within ``lo..hi``."""
    def parse(text: str) -> int:
        v = int(_number(text, int))
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be in {lo:,}..{hi:,}, not {v:,}")
        return v
    parse.__name__ = "integer"      # what argparse names in "invalid integer value"
    return parse


def float_range(lo: float, hi: float = math.inf, lo_open: bool = False
                ) -> Callable[[str], float]:
    """A finite real option with ``lo <= v`` (``lo < v`` when ``lo_open``) and ``v <= hi``."""
    def parse(text: str) -> float:
        v = _number(text, float)
        if v < lo or (lo_open and v == lo) or v > hi:
            low = f"> {lo:g}" if lo_open else f">= {lo:g}"
            high = f" and <= {hi:g}" if hi != math.inf else ""
            raise argparse.ArgumentTypeError(f"must be {low}{high}, not {text}")
        return v
    parse.__name__ = "number"
    return parse


positive_int = int_range(1, MAX_STEPS)
seed_int = int_range(0, MAX_SEED)
depth_int = int_range(1, MAX_DEPTH)
positive_float = float_range(0.0, lo_open=True)
_ADDRESS = re.compile(r"(tcp|tls|ucx|inproc|ws|wss)://[^\s/]+\Z|[A-Za-z0-9_.\-\[\]:]+:\d+\Z")


def scheduler_address(text: str) -> str:
    """``local:N`` or a Dask scheduler address (``tcp://host:port``, ``host:port``)."""
    t = text.strip()
    if t.startswith("local"):
        m = re.fullmatch(r"local:(\d+)", t)
        if not m or not 1 <= int(m.group(1)) <= 512:
            raise argparse.ArgumentTypeError(f"write local:N with N in 1..512, not {text!r}")
        return t
    if not _ADDRESS.match(t):
        raise argparse.ArgumentTypeError(f"not a scheduler address: {text!r} (write "
                                         f"tcp://host:port, host:port or local:N)")
    return t


# ---- output paths: checked before the work, so a typo costs nothing ---------------------------

PLOT_FORMATS = ("png", "svg", "pdf", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")


def check_output(path: str | None, option: str, suffixes: Sequence[str] = ()) -> None:
    """Raise a usage error unless ``path`` can be written (its folder exists and is writable,
    it is not a folder) and, when ``suffixes`` are given, ends with one of them."""
    if path is None or path == "-":
        return
    p = Path(path)
    if suffixes and p.suffix.lower().lstrip(".") not in suffixes:
        raise UsageError(f"{option} {path}: the file name must end with one of "
                         f"{', '.join('.' + x for x in suffixes)}")
    if p.is_dir():
        raise UsageError(f"{option} {path}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: no such directory {parent}")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UsageError(f"{option} {path}: not writable")


def add_common(p: argparse.ArgumentParser) -> None:
    """The input file and the options every file command takes."""
    p.add_argument("file", help="a .sciltl file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a constant (repeatable)")
    p.add_argument("--model", metavar="FILE",
                   help="use this model (.yaml, .POMDP, .pomdpx or .prism) instead of the "
                        "file's own")
    p.add_argument("--const", action="append", metavar="NAME=VALUE",
                   help="define a constant of a PRISM model (repeatable)")


def add_compile(p: argparse.ArgumentParser, spec: bool = True) -> None:
    """The options of compiling a spec, the same on every command that compiles one."""
    if spec:
        p.add_argument("--spec", help="which spec (default: the first)")
    p.add_argument("--backend", default="auto", choices=["auto", "mona", "native"],
                   help="DFA construction: MONA through ltlf2dfa, or the native one "
                        "(auto: mona when installed)")
    p.add_argument("--timeout", type=positive_float, default=30.0, metavar="SECONDS",
                   help="time limit of the MONA backend per DFA")
    p.add_argument("--eps", type=float_range(0.0, 0.5), default=1e-9,
                   help="tolerance of non-strict comparisons (SEMANTICS §4)")


def compile_spec(args: argparse.Namespace) -> tuple[CompiledSpec, Labeling]:
    """The checked model, the spec's DFA and its labels."""
    c = compile_file(args.file, args.spec, parse_sets(args.set), args.backend, args.model,
                     timeout=args.timeout, eps=args.eps, model_consts=parse_consts(args.const))
    return c, c.labeling


def settings_of(args: argparse.Namespace) -> MCTSSettings:
    """The search settings the planner options give (``MCTSSettings.of_options``):
    ``--rollout uniform --init none`` is the paper's Algorithm 1 exactly, so its search depth
    stays ``--depth`` near the horizon too, it backs up the mean of returns and searches each
    step from a fresh tree, unless ``--horizon-depth on``, ``--backup-lambda`` or ``--reuse``
    says otherwise."""
    hd = None if args.horizon_depth is None else args.horizon_depth == "on"
    return MCTSSettings.of_options(
        sims=args.sims, depth=args.depth, c=args.c, rollout=args.rollout, reuse=args.reuse,
        time_budget=args.time_budget, init=args.init, n_init=args.n_init, horizon_depth=hd,
        threads=args.threads, backup_lambda=args.backup_lambda)


class Terminated(Exception):
    """SIGTERM arrived: stop like Ctrl-C, with exit status 143."""


def on_sigterm(signum: int, frame: object) -> None:
    """A SIGTERM handler that raises ``Terminated``."""
    raise Terminated()


def usage(msg: str) -> UsageError:
    """A usage error to raise (exit 2)."""
    return UsageError(msg)


def add_planner(p: argparse.ArgumentParser) -> None:
    """The search options of ``synth`` and ``run`` (and the compile options)."""
    p.add_argument("--sims", type=int_range(1, MAX_SIMS), default=2000,
                   help="MCTS simulations per decision")
    p.add_argument("--time-budget", type=positive_float, default=None, metavar="SECONDS",
                   help="search for this long per decision instead of --sims "
                        "(not reproducible bit for bit; default: off, --sims decides)")
    p.add_argument("--depth", type=depth_int, default=20,
                   help="d_max: the search and rollout depth")
    p.add_argument("--c", type=float_range(0.0), default=1.0,
                   help="the UCB1 exploration constant (>= 0)")
    d = MCTSSettings()
    p.add_argument("--rollout", choices=ROLLOUT_NAMES, default=d.rollout,
                   help="rollout policy: uniform (the paper's), greedy (toward acceptance) or "
                        "lookahead (the spec-guided one-step lookahead; the default)")
    p.add_argument("--init", choices=INIT_NAMES, default=d.init,
                   help="node initialisation: none (the paper's Algorithm 1), lookahead "
                        "(a spec-guided one-step prior) or lookahead2 (the same, two steps "
                        "ahead at the root; the default)")
    p.add_argument("--n-init", type=int_range(0, 1 << 24), default=d.n_init, metavar="N",
                   help="pseudo-visits of the lookahead prior per action")
    p.add_argument("--horizon-depth", choices=["on", "off"], default=None,
                   help="at step t search at most HORIZON - t actions ahead (default: on, "
                        "off for --rollout uniform --init none)")
    p.add_argument("--backup-lambda", type=float_range(0.0, 1.0), default=None, metavar="L",
                   help="the weight of a simulation's own return in the value each tree step "
                        "backs up; the rest is the best action's mean below it (1: the mean, "
                        f"as in the paper; default: {d.backup_lambda}, 1 for --rollout uniform "
                        "--init none)")
    p.add_argument("--reuse", action=argparse.BooleanOptionalAction, default=None,
                   help="keep the subtree under the real action and observation between steps "
                        "(default: on, off for --rollout uniform --init none)")
    p.add_argument("--seed", type=seed_int, default=0, help="the seed of every random draw")
    p.add_argument("--threads", type=int_range(1, MAX_THREADS), default=1, metavar="N",
                   help="search each decision on N threads: N trees of --sims/N simulations "
                        "each, merged at the root (reproducible for a given N)")
    add_compile(p)
