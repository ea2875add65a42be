"""``sciltlc``: the command line.

Exit codes: 0 success; 1 errors in the user's input (printed as ``file:line:col: error: ...``
with the source line and a caret); 2 usage errors.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Optional, Sequence

from . import __version__
from .compiler.diagnostics import SciltlError, SourceMap


class UsageError(Exception):
    """A command line that makes no sense (exit 2)."""


def _sets(items: Sequence[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or ():
        name, eq, value = item.partition("=")
        if not eq or not name.strip() or not value.strip():
            raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def _domain_text(dom: tuple) -> str:
    if dom and all(isinstance(x, int) for x in dom) and list(dom) == list(range(dom[0],
                                                                             dom[0] + len(dom))):
        return f"{dom[0]}..{dom[-1]}"
    shown = ", ".join(map(str, dom[:8])) + (", ..." if len(dom) > 8 else "")
    return "{" + shown + "}"


def summary(prog) -> dict[str, Any]:
    """The check summary as plain data (printed as text or JSON)."""
    from .compiler.abstraction import abstract
    from .compiler.ltl import to_text

    m = prog.model
    variables = [{"name": n, "domain": _domain_text(tuple(d)), "size": len(d)}
                 for n, d in zip(m.var_names, m.domains)]
    preds = [{"name": n, "atoms": p.n_atoms, "text": prog.pred_texts.get(n, "")}
             for n, p in prog.preds.items()]
    specs = []
    for n, s in prog.specs.items():
        ab = abstract(s.nnf)
        specs.append({"name": n, "cosafe": True, "nnf": to_text(s.nnf),
                      "abstract": to_text(ab.formula),
                      "propositions": [{"name": p, "predicate": q.text}
                                       for p, q in zip(ab.props, ab.preds)]})
    return {"file": prog.file, "model": {"name": m.name, "variables": variables,
                                          "states": m.n_states, "actions": list(m.actions),
                                          "observations": list(m.observations),
                                          "initial_support": int((m.init > 0).sum())},
            "constants": {k: v for k, v in prog.consts.items()},
            "predicates": preds, "specs": specs}


def _n(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def _print_summary(d: dict[str, Any]) -> None:
    m = d["model"]
    print(f"{d['file']}: ok")
    groups: list[tuple[list[str], str]] = []
    for v in m["variables"]:
        if groups and groups[-1][1] == v["domain"]:
            groups[-1][0].append(v["name"])
        else:
            groups.append(([v["name"]], v["domain"]))
    print(f"model {m['name']}: {_n(m['states'], 'state')}, {_n(len(m['actions']), 'action')}, "
          f"{_n(len(m['observations']), 'observation')}")
    print("  variables:    " + "; ".join(f"{', '.join(n)} : {dom}" for n, dom in groups))
    print("  actions:      " + ", ".join(m["actions"]))
    print("  observations: " + ", ".join(m["observations"]))
    print(f"  initial:      {m['initial_support']} state{'s' if m['initial_support'] != 1 else ''}"
          " with positive probability")
    if d["predicates"]:
        print("predicates:")
        w = max(len(p["name"]) for p in d["predicates"])
        for p in d["predicates"]:
            atoms = f"{p['atoms']} atom{'s' if p['atoms'] != 1 else ''}"
            print(f"  {p['name']:<{w}}  {atoms:>11}   {p['text']}")
    if d["specs"]:
        print("specs:")
        for s in d["specs"]:
            props = ", ".join(p["name"] for p in s["propositions"])
            n = len(s["propositions"])
            print(f"  {s['name']}: co-safe; NNF: {s['nnf']}")
            print(f"    {n} proposition{'s' if n != 1 else ''}: {props or '(none)'}")
            for p in s["propositions"]:
                if p["predicate"] != p["name"]:
                    print(f"      {p['name']} = {p['predicate']}")


def cmd_check(args: argparse.Namespace) -> int:
    from .compiler.check import check_file

    prog = check_file(args.file, _sets(args.set), args.model)
    d = summary(prog)
    if args.json:
        json.dump(d, sys.stdout, indent=2, default=str)
        print()
    else:
        _print_summary(d)
    return 0


def cmd_dfa(args: argparse.Namespace) -> int:
    from .compiler import dot as render
    from .compiler.frontend import compile_file

    c = compile_file(args.file, args.spec, _sets(args.set), args.backend, args.model,
                     timeout=args.timeout)
    legend = c.legend()
    did = False
    if args.svg:
        render.render(c.dfa, args.svg, fmt="svg", legend=legend)
        did = True
    if args.png:
        render.render(c.dfa, args.png, fmt="png", legend=legend)
        did = True
    if args.json:
        d = render.to_json(c.dfa, legend)
        d["spec"] = c.name
        d["backend"] = c.backend
        json.dump(d, sys.stdout, indent=2)
        print()
        did = True
    if args.dot or not did:
        sys.stdout.write(render.to_dot(c.dfa, legend))
    return 0


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a .sciltl file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a constant (repeatable)")
    p.add_argument("--model", metavar="FILE",
                   help="use this model (.yaml or .POMDP) instead of the file's own")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sciltlc", description="sc-iLTL: co-safe temporal logic "
                                 "over POMDP beliefs — check, compile to a DFA, synthesize.")
    ap.add_argument("--version", action="version", version=f"sciltlc {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("check", help="check a file and summarize its model, predicates and specs")
    _add_common(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("dfa", help="compile a spec to its minimal DFA (DOT, SVG, PNG, JSON)")
    _add_common(p)
    p.add_argument("--spec", help="which spec (default: the first)")
    p.add_argument("--dot", action="store_true", help="print Graphviz DOT (the default)")
    p.add_argument("--svg", metavar="FILE", help="render an SVG picture")
    p.add_argument("--png", metavar="FILE", help="render a PNG picture")
    p.add_argument("--json", action="store_true", help="print the DFA as JSON")
    p.add_argument("--backend", default="auto", choices=["auto", "mona", "native"],
                   help="DFA construction: MONA through ltlf2dfa, or the native one "
                        "(default: mona when installed)")
    p.add_argument("--timeout", type=float, default=30.0, help="MONA time limit in seconds")
    p.set_defaults(func=cmd_dfa)

    _register_runtime(sub)
    return ap


def _register_runtime(sub) -> None:
    """Runtime commands live in their own module so that check/dfa never import numba."""
    from . import cli_runtime

    cli_runtime.register(sub, _add_common, _sets)


def _sources_of(err: SciltlError) -> Optional[SourceMap]:
    src = getattr(err, "sources", None)
    if src is not None:
        return src
    sm = SourceMap()
    for d in err.diagnostics:
        if d.span is not None and d.span.line > 0:
            try:
                with open(d.span.file, encoding="utf-8") as fh:
                    sm.add(d.span.file, fh.read())
            except OSError:
                pass
    return sm


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if not getattr(args, "func", None):
        ap.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except UsageError as e:
        print(f"sciltlc: error: {e}", file=sys.stderr)
        return 2
    except SciltlError as e:
        print(e.render(_sources_of(e)), file=sys.stderr)
        n = len(e.diagnostics)
        if n > 1:
            print(f"{n} errors", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("sciltlc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
