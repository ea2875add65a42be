"""The compiler's front door: a spec file (or text) to a checked program, and a spec to its DFA.

This is the Python API most users want::

    from sciltl.compiler.frontend import compile_file
    c = compile_file("examples/drone.sciltl")          # the first spec, auto backend
    c.dfa.accepts([{"located"}, {"landed"}])
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from sciltl.compiler.abstraction import Abstraction, abstract
from sciltl.compiler.automata import build_dfa, max_bound, resolve_backend
from sciltl.compiler.check.checker import CheckedProgram, Spec, check_file, check_text
from sciltl.compiler.labeling import lower
from sciltl.compiler.prune import impossible_letters, prune
from sciltl.core.labels import DEFAULT_EPS, Labeling
from sciltl.core import display, drawing
from sciltl.core.dfa import DFA, MAX_DRAWN_PROPS, MAX_DRAWN_STATES
from sciltl.core.ltl import to_text
from sciltl.errors import Diagnostic, SciltlError


@dataclass
class CompiledSpec:
    """A spec lowered to its DFA, with what the runtime needs to label beliefs."""

    program: CheckedProgram
    spec: Spec
    abstraction: Abstraction
    dfa: DFA
    backend: str
    pruned: int = 0          # letters no belief produces, made don't-cares (compiler.prune)
    eps: float = DEFAULT_EPS         # the tolerance its beliefs are labeled with (SEMANTICS §4)
    timeout: float = 30.0            # the DFA backend's time limit it was compiled under
    _labeling: Labeling | None = field(default=None, repr=False, compare=False)

    @property
    def labeling(self) -> Labeling:
        """The belief labeling of the spec's propositions, with its tolerance ``eps``: lowered
        once and shared by the pruning, the controller, the solver and the command line."""
        if self._labeling is None:
            self._labeling = lower(self.abstraction, self.eps)
        return self._labeling

    @property
    def name(self) -> str:
        return self.spec.name

    def legend(self) -> dict[str, str]:
        """Each proposition with the predicate text it stands for."""
        out = {}
        for p, pred in zip(self.abstraction.props, self.abstraction.preds):
            body = self.program.pred_texts.get(pred.text)
            if body is None:
                out[p] = pred.text
            else:   # the proposition is named after the predicate: show its definition
                out[p] = body if p == pred.text else f"{pred.text} := {body}"
        return out

    def run(self, trace: Iterable[Iterable[str]]) -> list[int]:
        """The DFA states visited reading a trace of proposition sets (the initial one first)."""
        return self.dfa.run([frozenset(x) for x in trace])

    def accepts(self, trace: Iterable[Iterable[str]]) -> bool:
        """Whether the DFA accepts the (non-empty) trace of proposition sets."""
        return self.dfa.accepts([frozenset(x) for x in trace])

    # -- display: a short summary, not the arrays (the dataclass repr ran to ~95,000 chars) ---
    def summary_rows(self) -> list[tuple[str, str]]:
        """The rows of the short summary: the formula, its NNF, each proposition with what it
        stands for, the DFA and the model in one line each."""
        d, m = self.dfa, self.program.model
        rows = [("formula", to_text(self.spec.formula)), ("NNF", to_text(self.spec.nnf))]
        legend = self.legend()
        shown = list(legend.items())[:8]
        rows += [(f"  {p}", text) for p, text in shown]
        if len(legend) > len(shown):
            rows.append(("  ...", f"{len(legend) - len(shown)} more propositions"))
        acc = [int(q) for q in np.flatnonzero(d.accepting)]
        rows.append(("DFA", f"{display.plural(d.n_states, 'state')}, initial {d.init}, "
                            f"accepting {display.names(acc) or '(none)'}, trap "
                            f"{d.trap if d.trap >= 0 else '(none)'} ({self.backend})"))
        rows.append(("model", f"{m.name!r}: {display.plural(m.n_states, 'state')}, "
                              f"{display.plural(m.n_actions, 'action')}, "
                              f"{display.plural(m.n_obs, 'observation')}"))
        if self.program.consts:
            rows.append(("constants", display.names(f"{k}={v!r}"
                                                    for k, v in self.program.consts.items())))
        return rows

    def _title(self) -> str:
        return f"CompiledSpec {self.name!r} of {self.program.file}"

    def __repr__(self) -> str:
        return display.text(self._title(), self.summary_rows())

    def _repr_html_(self) -> str:
        """The summary, and the DFA drawn with its legend where Graphviz is installed."""
        small = (self.dfa.n_states <= MAX_DRAWN_STATES and
                 len(self.dfa.props) <= MAX_DRAWN_PROPS)
        svg = drawing.svg(self.dfa, self.legend()) if small else None
        return display.to_html(self._title(), self.summary_rows(), svg or "")


def select_spec(program: CheckedProgram, name: Optional[str]) -> Spec:
    """The spec ``name`` (the file's first when None); its own errors, if it has any, now."""
    names = list(program.specs) + [n for n in program.spec_errors if n not in program.specs]
    if not names:
        raise SciltlError(f"{program.file}: no spec to compile (declare `spec NAME := ...;`)")
    if name is None:
        name = _first_spec(program)
    if name in program.spec_errors:
        raise SciltlError(program.spec_errors[name])
    if name not in program.specs:
        have = ", ".join(names)
        raise SciltlError(f"{program.file}: no spec `{name}` (the file has: {have})")
    return program.specs[name]


def _first_spec(program: CheckedProgram) -> str:
    """The first spec in the file's order, good or bad."""
    def line(n: str) -> int:
        if n in program.specs:
            sp = program.specs[n].span
            return sp.line if sp is not None else 0
        errs = program.spec_errors[n]
        return min((d.span.line for d in errs if d.span is not None), default=0)
    return min(list(program.specs) + list(program.spec_errors), key=line)


def compile_program(program: CheckedProgram, spec: Optional[str] = None, backend: str = "auto",
                    timeout: float = 30.0, eps: float = DEFAULT_EPS,
                    prune_letters: bool = True) -> CompiledSpec:
    """Abstract a checked spec and build its minimal DFA; with ``prune_letters`` the letters no
    belief of the model can produce become don't-cares (``sciltl.compiler.prune``; sound for
    tolerances up to ``max(eps, PRUNE_EPS)``), which never makes the DFA larger."""
    s = select_spec(program, spec)
    ab = abstract(s.nnf)
    try:
        chosen = resolve_backend(backend, len(ab.props), max_bound(ab.formula))
        # The runtime labels beliefs in the abstraction's order; the DFA must read letters so.
        dfa = build_dfa(ab.formula, backend=chosen, timeout=timeout).with_props(ab.props)
    except SciltlError as e:
        # The automaton builders know no source: a refusal (too many propositions, a bound
        # past MONA's, a timeout) is the spec's, so it points there.
        if s.span is None or any(d.span is not None for d in e.diagnostics):
            raise
        err = SciltlError([Diagnostic(d.message, s.span) for d in e.diagnostics])
        err.sources = program.sources  # type: ignore[attr-defined]
        raise err from None
    pruned = 0
    lab = lower(ab, eps)
    if prune_letters:
        bad = impossible_letters(lab, program.model.n_states, eps)
        dfa = prune(dfa, bad)
        pruned = len(bad)
    return CompiledSpec(program, s, ab, dfa, chosen, pruned, eps=eps, timeout=timeout,
                        _labeling=lab)


def compile_file(path: str | Path, spec: Optional[str] = None, sets: dict[str, str] | None = None,
                 backend: str = "auto", model_path: str | None = None,
                 timeout: float = 30.0, eps: float = DEFAULT_EPS,
                 model_consts: dict[str, str] | None = None) -> CompiledSpec:
    """Check a .sciltl file and compile one of its specs (the first by default) to a DFA;
    ``model_consts`` define a PRISM model's constants (``--const``)."""
    # Only the selected spec must be good: another spec's errors do not block this one.
    return compile_program(check_file(path, sets, model_path, all_specs=False,
                                      model_consts=model_consts), spec, backend, timeout, eps)


def compile_text(text: str, spec: Optional[str] = None, file: str = "<input>",
                 sets: dict[str, str] | None = None, backend: str = "auto",
                 model_path: str | None = None, timeout: float = 30.0,
                 eps: float = DEFAULT_EPS,
                 model_consts: dict[str, str] | None = None) -> CompiledSpec:
    """Like ``compile_file``, from a source text (``file`` names it in errors, and a
    ``model "..."`` line is read relative to it)."""
    return compile_program(check_text(text, file, sets, model_path, all_specs=False,
                                      model_consts=model_consts), spec, backend, timeout, eps)

