"""``sciltlc model export``: a file's model in the YAML schema."""
from __future__ import annotations

import argparse
import sys

from sciltl.cli.common import add_common, add_subcommand, check_output, parse_sets
from sciltl.compiler.check.checker import check_file
from sciltl.formats.yaml_model import write_yaml


def cmd_model_export(args: argparse.Namespace) -> int:
    """Write the file's model in the YAML schema, to ``--output`` or standard output."""
    check_output(args.output, "--output")
    # The specs are not needed to export the model: a bad one does not block it.
    prog = check_file(args.file, parse_sets(args.set), args.model, all_specs=False)
    if args.output in (None, "-"):
        write_yaml(prog.model, sys.stdout)
    else:
        write_yaml(prog.model, args.output)
        print(f"wrote {args.output}: {prog.model.n_states} states, {prog.model.n_actions} "
              f"actions, {prog.model.n_obs} observations", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``model export``."""
    p = add_subcommand(sub, "model", help="work with a file's model (export it as YAML)")
    msub = p.add_subparsers(dest="model_command", metavar="SUBCOMMAND", required=True)
    e = add_subcommand(msub, "export",
                       help="write the model in the YAML schema (docs/model-yaml.md)")
    add_common(e)
    e.add_argument("-o", "--output", metavar="FILE", help="where to write (default: stdout)")
    e.set_defaults(func=cmd_model_export)
