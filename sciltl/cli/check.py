"""``sciltlc check``: check a file and summarize its model, predicates and specs."""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from sciltl.cli.common import add_common, add_compile, add_subcommand, parse_sets
from sciltl.compiler.abstraction import abstract
from sciltl.compiler.check.checker import CheckedProgram, check_file
from sciltl.formats.prism import parse_consts
from sciltl.compiler.frontend import compile_program
from sciltl.core import display
from sciltl.core.ltl import to_text
from sciltl.core.model import Model
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.product import ACCEPTED, VIOLATED, initial_state


def _domain_text(dom: tuple) -> str:
    # Domains may hold millions of values: types are collected and compared in C.
    if (dom and set(map(type, dom)) == {int}
            and dom == tuple(range(dom[0], dom[0] + len(dom)))):
        return f"{dom[0]}..{dom[-1]}"
    shown = ", ".join(map(str, dom[:8])) + (", ..." if len(dom) > 8 else "")
    return "{" + shown + "}"


SCHEMA = "sciltl/check/1"


def initial_verdict(prog: CheckedProgram, spec: str, backend: str = "auto",
                    timeout: float = 30.0, eps: float = 1e-9
                    ) -> tuple[str | None, int, list[int]]:
    """Whether the initial belief already decides ``spec`` (``accepted``/``violated`` at step 0,
    else None), the size of its DFA and the letters pruned as impossible (as ``dfa --json``
    lists them)."""
    c = compile_program(prog, spec, backend, timeout, eps)
    cl = compile_labeling(c.labeling, prog.model.n_states)
    x0 = initial_state(prog.model, cl, c.dfa)
    return ((str(x0.status) if x0.status in (ACCEPTED, VIOLATED) else None), c.dfa.n_states,
            [int(x) for x in c.dfa.dont_care])


def model_summary(m: Model) -> dict[str, Any]:
    """A model as every JSON output names it (``check``, ``solve``, ``synth``): its name, sizes,
    actions and observations (docs/json.md)."""
    return {"name": m.name, "states": m.n_states, "actions": list(m.actions),
            "observations": list(m.observations)}


def summary(prog: CheckedProgram,
            dfa: dict[str, tuple[str | None, int, list[int]]] | None = None
            ) -> dict[str, Any]:
    """The check summary as plain data (printed as text or JSON); ``dfa`` gives each spec's
    ``initial_verdict`` when the DFAs were built."""
    m = prog.model
    variables = [{"name": n, "domain": _domain_text(tuple(d)), "size": len(d)}
                 for n, d in zip(m.var_names, m.domains)]
    preds = [{"name": n, "atoms": p.n_atoms, "text": prog.pred_texts.get(n, "")}
             for n, p in prog.preds.items()]
    specs = []
    for n, s in prog.specs.items():
        ab = abstract(s.nnf)
        entry = {"name": n, "cosafe": True, "nnf": to_text(s.nnf),
                 "abstract": to_text(ab.formula),
                 "propositions": [{"name": p, "predicate": q.text}
                                  for p, q in zip(ab.props, ab.preds)]}
        if dfa is not None and n in dfa:
            entry["initially"], entry["dfa_states"], entry["pruned_letters"] = dfa[n]
        specs.append(entry)
    return {"schema": SCHEMA, "file": prog.file,
            "model": {**model_summary(m), "variables": variables,
                      "initial_support": int((m.init > 0).sum())},
            "constants": {k: v for k, v in prog.consts.items()},
            "predicates": preds, "specs": specs, "notes": list(prog.notes),
            "warnings": [f"spec `{n}` is already "
                         f"{'satisfied' if v == ACCEPTED else 'violated'} by the initial belief "
                         f"(at step 0): no action can change that"
                         for n, (v, _, _) in (dfa or {}).items() if v is not None]}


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
            size = f"; DFA of {_n(s['dfa_states'], 'state')}" if "dfa_states" in s else ""
            if s.get("pruned_letters"):
                size += (f" ({display.plural(len(s['pruned_letters']), 'impossible letter')}"
                         " pruned)")
            print(f"  {s['name']}: co-safe; NNF: {s['nnf']}{size}")
            print(f"    {n} proposition{'s' if n != 1 else ''}: {props or '(none)'}")
            for p in s["propositions"]:
                if p["predicate"] != p["name"]:
                    print(f"      {p['name']} = {p['predicate']}")


def cmd_check(args: argparse.Namespace) -> int:
    """Check the whole file (every spec must be good), build each spec's DFA and summarize."""
    prog = check_file(args.file, parse_sets(args.set), args.model,
                      model_consts=parse_consts(args.const))
    verdicts = {n: initial_verdict(prog, n, args.backend, args.timeout, args.eps)
                for n in prog.specs}
    d = summary(prog, verdicts)
    for note in d["notes"]:
        print(f"sciltlc: note: {note}", file=sys.stderr)
    for w in d["warnings"]:
        print(f"sciltlc: warning: {w}", file=sys.stderr)
    if args.json:
        json.dump(d, sys.stdout, indent=2, default=str)
        print()
    else:
        _print_summary(d)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``check``."""
    p = add_subcommand(sub, "check",
                       help="check a file and summarize its model, predicates and specs")
    add_common(p)
    add_compile(p, spec=False)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_check)
