"""Reader for PRISM POMDPs (``pomdp`` programs, the language of Storm's and PRISM's POMDP
benchmarks), through stormpy (the optional ``prism`` extra).

stormpy parses the program (``parse_prism_program``), the ``--const NAME=VALUE`` definitions
fill in its undefined constants, and Storm builds the reachable state space with state
valuations, observation valuations and choice labels kept. The result maps onto a ``Model``:

- every PRISM variable (global or of a module) is a sciltl variable of the same name, so a
  predicate can say ``P(x == 3) > 0.9``; its domain is the declared range ``lo..hi``, and a
  boolean's is ``0, 1`` (``false``, ``true``);
- the states are Storm's reachable states, in Storm's order, with their variables' values;
- the actions are the choice labels (PRISM's ``[action]`` names); an unlabelled command's
  choice is the action ``tau``; an action a state has no choice for is unavailable there;
- Storm's observation of a state (the ``observables``) is what any action reaching it shows:
  ``O(a, s', obs(s')) = 1``; an observation is named after its observables' values
  (``o=1,done=0``);
- the initial belief is uniform over the initial states (one, unless an ``init ... endinit``
  block allows several);
- reward structures are not read.

Storm builds the state space before the sizes can be checked, so ``MAX_STATES`` and
``MAX_NONZEROS`` are checked on Storm's model, before sciltl's arrays are made. The observation
table is stored by its non-zeros: one entry per action and state.
"""
from __future__ import annotations

import contextlib
import operator
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sciltl.core.limits import MAX_STATES, entries_problem, size_problem
from sciltl.core.model import Model
from sciltl.core.validate import validate_model
from sciltl.errors import CommandLineError, SciltlError, Span, read_text

UNLABELLED = "tau"
_CHUNK = 1 << 16       # rows of Storm's matrix read at a time
_LOCATION = re.compile(r"\(([^()]*), line (\d+)(?:, column (\d+))?\)")
_STORM_PREFIX = re.compile(r"^\w+Exception: ")
_LOG_PREFIX = re.compile(r"^ERROR \([^)]*\): ")
_PARSE_AT = re.compile(r"Parsing error at (\d+):(\d+):\s*(.*?)(?:, here:.*)?\Z", re.S)
_UNKNOWN = re.compile(r"Unknown (?:variable|identifier) '([A-Za-z_][\w]*)'")


class StormpyMissing(CommandLineError):
    """stormpy cannot be imported: a usage error for ``--model``; the checker places it at the
    spec's ``model`` line instead."""


def _stormpy() -> Any:
    try:
        import stormpy
    except ImportError:
        raise StormpyMissing("reading a PRISM model needs stormpy, which is not installed: "
                             "pip install 'sciltl[prism]'") from None
    return stormpy


@contextlib.contextmanager
def _storm_log() -> Iterator[list[str]]:
    """Storm logs its errors on the process's standard output (and sometimes raises only
    ``std::exception``): the log is caught here, so an error is reported once, in sciltl's
    words, with Storm's message."""
    lines: list[str] = []
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
    except (OSError, ValueError):    # no file descriptors to redirect: let Storm print
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            lines.extend(tmp.read(1 << 16).decode("utf-8", "replace").splitlines())


def _storm_error(e: Exception, log: list[str], file: str, text: str) -> SciltlError:
    """Storm's message, located at the line (and column) it names in ``file``."""
    msg = _STORM_PREFIX.sub("", str(e).strip())
    if not msg or msg == "std::exception":
        logged = [ln for ln in log if ln.startswith("ERROR")]
        msg = _LOG_PREFIX.sub("", logged[-1]).strip() if logged else "Storm could not read it"
    lines = text.splitlines()
    m = _PARSE_AT.match(msg)
    if m:
        line, col = int(m.group(1)), int(m.group(2))
        return SciltlError(m.group(3).strip(), Span(file, line, col, line, col + 1))
    m = _LOCATION.search(msg)
    if m and Path(m.group(1)).name == Path(file).name:
        line = int(m.group(2))
        col = int(m.group(3)) if m.group(3) else 1
        msg = (msg[:m.start()] + msg[m.end():]).replace(" :", ":").replace("  ", " ").strip()
        end = len(lines[line - 1]) + 1 if 0 < line <= len(lines) and not m.group(3) else col + 1
        return SciltlError(msg, Span(file, line, col, line, max(end, col + 1)))
    m = _UNKNOWN.search(msg)
    if m:   # Storm gives no place: the name's first use in the file (outside comments)
        for ln, t in enumerate(lines, 1):
            hit = re.search(rf"(?<![\w]){re.escape(m.group(1))}(?![\w])", t.split("//")[0])
            if hit:
                return SciltlError(msg, Span(file, ln, hit.start() + 1, ln, hit.end() + 1))
    return SciltlError(f"{file}: {msg}")


def _storm(file: str, text: str, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
    """``fn(*args, **kw)``, a stormpy call; its error is raised as a located SciltlError."""
    with _storm_log() as log:
        try:
            return fn(*args, **kw)
        except RuntimeError as e:
            err = e
    raise _storm_error(err, log, file, text)   # after the block: the log is complete


def parse_consts(items: list[str] | None) -> dict[str, str]:
    """``--const NAME=VALUE`` options as a dict; a malformed one is a usage error."""
    out: dict[str, str] = {}
    for item in items or ():
        name, eq, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not eq or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or not value:
            raise CommandLineError(f"--const expects NAME=VALUE, got {item!r}")
        if name in out:
            raise CommandLineError(f"--const {name} is given twice")
        out[name] = value
    return out


def _define(stormpy: Any, prog: Any, consts: Mapping[str, str], file: str) -> Any:
    """The program with ``consts`` defined; every constant must then have a value."""
    declared = {c.name: c for c in prog.constants}
    for name, value in consts.items():
        c = declared.get(name)
        if c is None:
            raise CommandLineError(f"--const {name}={value}: {file} declares no constant "
                                   f"`{name}`" + (f" (its constants: {', '.join(declared)})"
                                                  if declared else ""))
        if c.defined:
            raise CommandLineError(f"--const {name}={value}: `{name}` already has a value in "
                                   f"{file}")
        if not re.fullmatch(r"[-+]?[0-9.eE+\-]+|true|false", value):
            raise CommandLineError(f"--const {name}={value}: the value must be a number, "
                                   f"true or false")
    if consts:
        desc = stormpy.developer.SymbolicModelDescription(prog)
        try:
            defs = _storm(file, "", desc.parse_constant_definitions,
                          ",".join(f"{k}={v}" for k, v in consts.items()))
            prog = _storm(file, "", prog.define_undefined_constants, defs)
        except SciltlError as e:
            why = e.diagnostics[0].message
            given = " ".join(f"{k}={v}" for k, v in consts.items())
            raise CommandLineError(f"--const {given}: {why.removeprefix(file + ': ')}") from None
    missing = [c.name for c in prog.constants if not c.defined]
    if missing:
        raise SciltlError(f"{file}: the PRISM constant{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(missing)} {'have' if len(missing) > 1 else 'has'} no "
                          f"value: give " + " ".join(f"--const {n}=VALUE" for n in missing))
    return prog


def _variables(prog: Any, text: str, seen: Mapping[str, list[int]]
               ) -> list[tuple[str, tuple[int, ...], int]]:
    """(name, domain, lowest value) of every variable, in the order the file declares them:
    the declared range, or the values ``seen`` in the states where a bound is not a number."""
    # Bounds that name constants must be evaluated on the program with them substituted:
    # evaluating an expression that still holds a constant crashes Storm.
    prog = prog.substitute_constants()
    found: list[tuple[str, tuple[int, ...], int]] = []
    groups = [(prog.global_boolean_variables, prog.global_integer_variables)]
    groups += [(m.boolean_variables, m.integer_variables) for m in prog.modules]
    for bools, ints in groups:
        # A variable Storm keeps no valuation for (none reached) cannot tell states apart.
        for v in bools:
            if v.name in seen:
                found.append((v.name, (0, 1), 0))
        for v in ints:
            if v.name not in seen:
                continue
            lo_e, hi_e = v.lower_bound_expression, v.upper_bound_expression
            vals = seen[v.name]
            lo = min(vals) if lo_e.contains_variables() else lo_e.evaluate_as_int()
            hi = max(vals) if hi_e.contains_variables() else hi_e.evaluate_as_int()
            if hi - lo + 1 > MAX_STATES:
                raise SciltlError(f"the PRISM variable `{v.name}` ranges over {hi - lo + 1:,} "
                                  f"values, more than the limit of {MAX_STATES:,} (MAX_STATES)")
            found.append((v.name, tuple(range(lo, hi + 1)), lo))

    def where(name: str) -> int:
        m = re.search(rf"(?<![\w']){re.escape(name)}\s*:\s*(\[|bool\b)", text)
        return m.start() if m else len(text)
    return sorted(found, key=lambda t: where(t[0]))


def _obs_names(stormpy_model: Any, n_obs: int, order: list[str]) -> tuple[str, ...]:
    if not stormpy_model.has_observation_valuations():
        return tuple(f"o{k}" for k in range(n_obs))
    ov = stormpy_model.observation_valuations
    rank = {n: k for k, n in enumerate(order)}
    vs = sorted(ov.get_all_variables(), key=lambda v: (rank.get(v.name, len(rank)), v.name))
    names = []
    for k in range(n_obs):
        parts = []
        for v in vs:
            x = ov.get_value(k, v)
            parts.append(f"{v.name}={int(x) if isinstance(x, bool) else x}")
        names.append(",".join(parts) or f"o{k}")
    if len(set(names)) < len(names):   # observation labels that are not variables
        names = [f"{nm}#{k}" for k, nm in enumerate(names)]
    return tuple(names)


def load_prism(path: str | Path, consts: Mapping[str, str] | None = None) -> Model:
    """Read a PRISM POMDP (see the module doc), with ``consts`` defining its undefined
    constants (the ``--const NAME=VALUE`` options)."""
    sm, prog, text, file = _build(Path(path), consts)
    return _to_model(sm, prog, text, file, Path(path).stem)


def _build(path: Path, consts: Mapping[str, str] | None) -> tuple[Any, Any, str, str]:
    """Storm's model of the program, the program with its constants defined, its text and
    its file name."""
    file = str(path)
    text = read_text(path, "model file")   # a missing or unreadable file, in our words
    stormpy = _stormpy()
    prog = _storm(file, text, stormpy.parse_prism_program, file)
    kind = str(prog.model_type).rpartition(".")[2]
    if kind != "POMDP":
        raise SciltlError(f"{file} is a PRISM {kind}, not a POMDP: sciltl reads PRISM files "
                          f"that start with `pomdp` (and declare their `observables`)",
                          Span(file, 1, 1, 1, 2))
    prog = _define(stormpy, prog, consts or {}, file)
    opts = stormpy.BuilderOptions()
    opts.set_build_state_valuations(True)
    opts.set_build_observation_valuations(True)
    opts.set_build_choice_labels(True)
    sm = _storm(file, text, stormpy.build_model, prog, options=opts)
    return sm, prog, text, file


def _choice_actions(sm: Any, file: str) -> tuple[np.ndarray, dict[str, int]]:
    """The action of each choice, numbered in the order of the action's first choice; one label
    per choice (none: ``tau``). Read one label at a time (Storm's choice sets), not one choice
    at a time: a per-choice call through pybind is the cost on a large model."""
    C = sm.nr_choices
    per: list[tuple[str, np.ndarray]] = []
    if sm.has_choice_labeling():
        lab = sm.choice_labeling
        for name in sorted(lab.get_labels()):
            bv = lab.get_choices(name)
            per.append((name, np.fromiter(bv, np.int64, count=bv.get_number_of_set_bits())))
    n_labels = np.zeros(C, np.int64)
    for _, cs in per:
        n_labels[cs] += 1
    many = np.flatnonzero(n_labels > 1)
    if many.size:
        c = int(many[0])
        labels = [name for name, cs in per if np.isin(c, cs)]
        raise SciltlError(f"{file}: a choice carries several action labels "
                          f"({', '.join(labels)}); sciltl needs one action a choice")
    unlabelled = np.flatnonzero(n_labels == 0)
    if unlabelled.size:
        per.append((UNLABELLED, unlabelled))
    per = [(name, cs) for name, cs in per if cs.size]
    per.sort(key=lambda t: int(t[1][0]))   # bit sets iterate ascending: [0] is the first
    choice_act = np.empty(C, np.int64)
    act_index: dict[str, int] = {}
    for name, cs in per:
        choice_act[cs] = act_index.setdefault(name, len(act_index))
    return choice_act, act_index


def _matrix_entries(tm: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(entries per row, columns, values)`` of Storm's matrix, rows in order, each row by
    ascending column as Storm keeps it.

    Measured with stormpy 2.0: exhausting an iterator through pybind costs about 20 µs, so
    reading the rows one by one costs 20 µs a row (18 s for rocks-4-20's 1.2 million choices),
    and ``get_row`` leaks about 280 bytes a call. So the entries come from one iterator per chunk
    of rows (about 1.5 µs an entry), and the rows' boundaries from the rows' first entries:
    ``next(row_iter(c, c))`` is the very object the chunk's iterator yields again when it
    reaches row ``c`` (pybind hands out the wrapper it already has for a reference), found by
    identity. The boundaries found are checked; should that ever fail, the rows are read one
    by one."""
    C, nnz = int(tm.nr_rows), int(tm.nr_entries)
    lens = np.zeros(C, np.int64)
    cols = np.empty(nnz, np.int64)
    vals = np.empty(nnz)
    k = 0
    column, value = operator.attrgetter("column"), operator.attrgetter("value")
    for lo in range(0, C, _CHUNK):
        # row_iter(lo, hi) runs through the end of row hi (hi = C would read past the matrix).
        hi = min(lo + _CHUNK, C) - 1
        firsts = [next(tm.row_iter(c, c), None) for c in range(lo, hi + 1)]
        nonempty = np.flatnonzero([e is not None for e in firsts]) + lo
        first_id = np.fromiter((id(e) for e in firsts if e is not None), np.uint64,
                               count=nonempty.size)
        flat = list(tm.row_iter(lo, hi))
        n = len(flat)
        if k + n > nnz:
            break
        # All of them alive at once: distinct objects have distinct ids.
        flat_id = np.fromiter(map(id, flat), np.uint64, count=n)
        starts = np.flatnonzero(np.isin(flat_id, first_id))
        if starts.size != nonempty.size or (n > 0 and (starts.size == 0 or starts[0] != 0)) \
                or not np.array_equal(flat_id[starts], first_id):
            break
        lens[nonempty] = np.diff(np.append(starts, n))
        cols[k:k + n] = np.fromiter(map(column, flat), np.int64, count=n)
        vals[k:k + n] = np.fromiter(map(value, flat), np.float64, count=n)
        k += n
        del firsts, flat
    else:
        up = np.ones(nnz, bool)
        up[1:] = np.diff(cols) > 0
        up[(np.cumsum(lens) - lens)[lens > 0]] = True
        if k == nnz and up.all():
            return lens, cols, vals
    return _rows_one_by_one(tm)


def _rows_one_by_one(tm: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What ``_matrix_entries`` gives, read row by row (slow: the fallback, and its test)."""
    lens = np.zeros(int(tm.nr_rows), np.int64)
    cl: list[int] = []
    vl: list[float] = []
    for c in range(lens.size):
        n0 = len(cl)
        for e in tm.get_row(c):
            cl.append(e.column)
            vl.append(e.value)
        lens[c] = len(cl) - n0
    return lens, np.asarray(cl, np.int64), np.asarray(vl, np.float64)


def _to_model(sm: Any, prog: Any, text: str, file: str, name: str) -> Model:
    S, Z = sm.nr_states, sm.nr_observations
    tm = sm.transition_matrix
    # Actions in the order their first choice appears; one choice per action and state.
    choice_act, act_index = _choice_actions(sm, file)
    A = len(act_index)
    problem = size_problem(S, A, Z)
    if problem:
        raise SciltlError(f"{file}: the model Storm built has {problem}")
    problem = (entries_problem(int(tm.nr_entries))
               or entries_problem(A * S, "the observation table"))
    if problem:
        raise SciltlError(f"{file}: in the model Storm built, {problem}")
    sv = sm.state_valuations
    seen = {v.name: [int(x) for x in sv.get_values_states(v)] for v in sv.get_all_variables()}
    variables = _variables(prog, text, seen)
    values = np.zeros((S, len(variables)), np.int32)
    for j, (vn, dom, lo) in enumerate(variables):
        values[:, j] = np.asarray(seen[vn], np.int64) - lo
    actions = tuple(act_index)
    C = sm.nr_choices
    groups: np.ndarray = np.asarray(sm.nondeterministic_choice_indices, np.int64)
    state_of = np.repeat(np.arange(S, dtype=np.int64), groups[1:] - groups[:-1])
    key = choice_act * S + state_of
    uniq, first = np.unique(key, return_index=True)
    if uniq.size < C:
        dup = int(np.setdiff1d(np.arange(C), first)[0])
        st = int(state_of[dup])
        where = ", ".join(f"{vn}={seen[vn][st]}" for vn, _, _ in variables)
        raise SciltlError(f"{file}: in the state ({where}) two choices carry the action "
                          f"`{actions[int(choice_act[dup])]}`; sciltl needs one distribution "
                          f"per action and state (label them apart)")
    row_lens, all_cols, all_vals = _matrix_entries(tm)
    nonzero = all_vals != 0.0
    row_of = np.repeat(np.arange(C, dtype=np.int64), row_lens)[nonzero]
    col_arr = all_cols[nonzero].astype(np.int32)
    prob_arr = all_vals[nonzero]
    del all_cols, all_vals, nonzero
    count = np.bincount(row_of, minlength=C)
    start = np.concatenate([[0], np.cumsum(count)])
    available = np.zeros((A, S), bool)
    available[choice_act, state_of] = True
    indptr = np.zeros((A, S + 1), np.int64)
    T_indices, T_probs = [], []
    for a in range(A):
        mine = np.flatnonzero(choice_act == a)
        mine = mine[np.argsort(state_of[mine], kind="stable")]
        lens = np.zeros(S, np.int64)
        lens[state_of[mine]] = count[mine]
        indptr[a, 1:] = np.cumsum(lens)
        n = count[mine]
        # The entries of the chosen rows, in state order; within a row by column (Storm keeps
        # rows sorted, the lexsort makes sure).
        take = np.repeat(start[mine], n) + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        order = np.lexsort((col_arr[take], np.repeat(state_of[mine], n)))
        T_indices.append(col_arr[take][order])
        T_probs.append(prob_arr[take][order])
    # Storm's observation is a function of the state: one entry per (action, state), 1.0.
    obs = np.asarray(sm.observations, np.int32)
    O_indptr = np.broadcast_to(np.arange(S + 1, dtype=np.int64), (A, S + 1)).copy()
    O_indices = [obs.copy() for _ in range(A)]
    O_probs = [np.ones(S) for _ in range(A)]
    init = np.zeros(S)
    init[list(sm.initial_states)] = 1.0
    init /= init.sum()
    model = Model(
        name=name, var_names=tuple(v[0] for v in variables),
        domains=tuple(v[1] for v in variables), values=values, actions=actions,
        observations=_obs_names(sm, Z, [v[0] for v in variables]),
        T_indptr=indptr, T_indices=T_indices, T_probs=T_probs, O_indptr=O_indptr,
        O_indices=O_indices, O_probs=O_probs, init=init,
        available=None if available.all() else available,
        meta={"format": "prism", "source": file})
    validate_model(model, lambda kind, a, s: None)   # Storm checked the rows
    return model


__all__ = ["load_prism", "parse_consts", "StormpyMissing", "UNLABELLED"]
