"""``sciltlc report``: one self-contained HTML page about a synthesis experiment.

    sciltlc synth examples/drone.sciltl --runs 20 --json run.json --trace
    sciltlc report run.json -o report.html

"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any
from pathlib import Path

from sciltl.cli.common import add_subcommand, check_output, int_range, positive_float
from sciltl.errors import SciltlError
from sciltl.tools.report import DEFAULT_EPISODES, MAX_EPISODES, build_report

# The largest run document read: a --trace at its limit (10^7 numbers) is about 200 MB.
MAX_INPUT_BYTES = 512 * 2**20


MAX_INT_DIGITS = 18     # an integer of a run document with more digits is no count or index


def _strict_json(text: str, file: str) -> Any:
    """The document, as JSON strictly read: no NaN or Infinity (JSON has neither; Python's
    reader takes them), no integer past 18 digits (5,000 digits made int() raise), and a
    nesting too deep for the reader is an error, not a RecursionError."""
    def constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    def integer(s: str) -> int:
        if len(s.lstrip("-")) > MAX_INT_DIGITS:
            raise ValueError(f"an integer of {len(s.lstrip('-')):,} digits: more than any "
                             f"count or index of a run ({MAX_INT_DIGITS} at most)")
        return int(s)
    try:
        return json.loads(text, parse_constant=constant, parse_int=integer)
    except json.JSONDecodeError as e:
        raise SciltlError(f"{file}:{e.lineno}:{e.colno}: not JSON ({e.msg})") from None
    except RecursionError:
        raise SciltlError(f"{file}: nested deeper than a run document is (and than "
                          f"the JSON reader can follow)") from None
    except ValueError as e:
        raise SciltlError(f"{file}: not a run document: {e}") from None


def cmd_report(args: argparse.Namespace) -> int:
    """Read the run document, write the page."""
    check_output(args.output, "--output")
    try:
        size = Path(args.file).stat().st_size
        if size > MAX_INPUT_BYTES:      # checked before reading: json.loads holds it all
            raise SciltlError(f"{args.file}: {size / 2**20:,.0f} MiB, over the limit of "
                              f"{MAX_INPUT_BYTES // 2**20} MiB for a report; trace fewer "
                              f"runs or steps (synth --runs, --horizon)")
        text = Path(args.file).read_text(encoding="utf-8")
    except OSError as e:
        raise SciltlError(f"{args.file}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise SciltlError(f"{args.file}: not UTF-8 text") from None
    doc = _strict_json(text, args.file)
    try:
        page = build_report(doc, episodes=args.episodes, timeout=args.timeout)
    except SciltlError as e:
        raise SciltlError(f"{args.file}: {e.diagnostics[0].message}") from None
    try:
        Path(args.output).write_text(page, encoding="utf-8")
    except OSError as e:
        raise SciltlError(f"cannot write {args.output}: {e.strerror or e}") from None
    print(f"wrote {args.output} ({len(page.encode()) / 1024:.0f} KiB)", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``report``."""
    what = ("One self-contained HTML file (no network) from what `sciltlc synth --json RUN.json "
            "--trace` wrote: the summary and its interval, the DFA, the histogram of steps, and "
            "a step-by-step replay of any run (docs/report.md).")
    p = add_subcommand(sub, "report", description=what,
                       help="an HTML page of a synth run: summary, DFA, histogram, replay")
    p.add_argument("file", metavar="RUN.json", help="written by synth --json FILE --trace")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the HTML file to write")
    p.add_argument("--episodes", type=int_range(1, MAX_EPISODES), default=DEFAULT_EPISODES,
                   metavar="N", help="runs embedded for the replay (the summary counts all)")
    p.add_argument("--timeout", type=positive_float, default=30.0, metavar="SECONDS",
                   help="time limit of Graphviz drawing the DFA")
    p.set_defaults(func=cmd_report)
