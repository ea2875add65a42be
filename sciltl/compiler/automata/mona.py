"""The MONA backend: ltlf2dfa writes the MONA program, we run MONA and read its DFA ourselves.

We do not call ``ltlf2dfa``'s ``to_dfa()``: it writes ``automa.mona`` into its installed package
directory (a race between concurrent compilations), kills MONA after a fixed 30 s, returns a
made-up automaton when MONA is missing, and routes guards through sympy. Here MONA runs in a
private temporary directory with our timeout, and its raw ``-w`` listing (ternary guards over the
free variables) is parsed directly.

MONA's automaton has an extra initial state 0 whose one transition (on any letter) leads to the
state for the empty word; that state accepts iff the empty trace satisfies the formula (``G a``,
``true``). Our contract has no empty trace, so a fresh initial state, non-accepting, takes over
the transitions of MONA's empty-word state; minimization then drops what is unreachable.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from typing import Sequence

from sciltl.errors import SciltlError
from sciltl.core.dfa import Cube, SymbolicDFA, check_deadline
from sciltl.core.ltl import (
    Always, And, Atom, Const, Eventually, Formula, Next, Not, Or, Prop, Release, Until, WeakNext,
    unknown_node)
from sciltl.compiler.passes.desugar import desugar_all

INSTALL_HINT = "apt-get install mona (or use --backend native)"


def _chain(g: And | Or) -> list[Formula]:
    """The operands of a chain of ``g``'s operator, left to right (iteratively: chains are long)."""
    parts: list[Formula] = []
    todo: list[Formula] = [g]
    while todo:
        h = todo.pop()
        if type(h) is type(g):
            assert isinstance(h, (And, Or))
            todo += [h.right, h.left]
        else:
            parts.append(h)
    return parts


def mona_path() -> str | None:
    """The MONA executable on PATH, or None."""
    return shutil.which("mona")


def _name(i: int) -> str:
    # ltlf2dfa accepts [a-z][a-z0-9_]*; p<i> avoids its keywords (true, false, last, ...) and
    # keeps MONA's upper-cased variable P<i> away from MONA's own keywords.
    return f"p{i}"


_UNARY = {Not: "!", Next: "X", WeakNext: "WX", Eventually: "F", Always: "G"}
_BINARY = {Until: "U", Release: "R"}


def to_ltlf2dfa_text(f: Formula, index: dict[str, int]) -> str:
    """``f`` in ltlf2dfa's LTLf syntax, propositions renamed ``p<i>``.

    ``desugar_all`` first (ltlf2dfa reads only the core operators we give it; ``F[<=k]`` is
    unrolled there). Every binary operation is parenthesized unless it is the whole argument of
    a unary operator, whose own parentheses delimit it: ltlf2dfa's parser recurses once per
    parenthesis level, so an unrolled ``F[<=k]`` costs one level per step. Printed with an explicit
    stack, since the unrolled formula is as deep as its bound."""
    out: list[str] = []
    stack: list[str | tuple[Formula, bool]] = [(desugar_all(f), True)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        g, delimited = item
        match g:
            case Const():
                out.append("true" if g.value else "false")
            case Prop():
                out.append(_name(index[g.name]))
            case Not() | Next() | WeakNext() | Eventually() | Always():
                stack += [")", (g.arg, True), _UNARY[type(g)] + "("]
            case And() | Or():
                # Associative chains print n-ary: ltlf2dfa's grammar reads them flat, while
                # nesting recurses once per operand in its lark transformer (a 256-way
                # disjunction overflows Python's stack).
                parts = _chain(g)
                op = " & " if isinstance(g, And) else " | "
                pieces: list[str | tuple[Formula, bool]] = [] if delimited else ["("]
                for i, h in enumerate(parts):
                    pieces += [op, (h, False)] if i else [(h, False)]
                pieces += [] if delimited else [")"]
                stack += reversed(pieces)
            case Until() | Release():
                pieces = [(g.left, False), f" {_BINARY[type(g)]} ", (g.right, False)]
                stack += reversed(pieces if delimited else ["(", *pieces, ")"])
            case Atom():
                raise TypeError("build_dfa needs an abstracted formula (Prop/Const leaves), "
                                "got an Atom")
            case _:
                raise unknown_node(g)
    return "".join(out)


_PARSER = None


def _parser():
    # Building ltlf2dfa's LALR parser takes ~40 ms, far more than MONA on a small formula.
    global _PARSER
    if _PARSER is None:
        from ltlf2dfa.parser.ltlf import LTLfParser
        _PARSER = LTLfParser()
    return _PARSER


def ltlf2dfa_program(f: Formula, props: Sequence[str]) -> str:
    """The MONA program ltlf2dfa itself builds for ``f`` (its parser, then ``MonaProgram``).

    Kept as the reference ``mona_program`` is tested against: ltlf2dfa's parser and its
    ``to_mona`` recurse once per level (X depth ~250, U ~170 and F[<=165] overflowed Python's
    stack), so the pipeline no longer goes through them."""
    from ltlf2dfa.base import MonaProgram

    index = {p: i for i, p in enumerate(props)}
    parsed = _parser()(to_ltlf2dfa_text(f, index))
    return MonaProgram(parsed).mona_program()


# ltlf2dfa's MONA header: positions 0..max($) of a finite trace, $ closed downwards.
_HEADER = "var2 $ where ~ex1 p where true: p notin $ & p+1 in $;\nallpos $"
# The program's text grows with the formula, and doubles under each R or G (ltlf2dfa writes
# the right operand twice): past this many characters MONA would not finish anyway.
MAX_MONA_TEXT = 1 << 24


def _next_var(v: str) -> str:
    """ltlf2dfa's ``new_var``: the first-order variable one level down."""
    return "v_1" if v == "0" else f"v_{int(v[2:]) + 1}"


def mona_program(f: Formula, props: Sequence[str]) -> str:
    """The MONA program for ``f``: ltlf2dfa's encoding, written from our formula directly.

    The same first-order encoding as ltlf2dfa's ``to_mona`` (``ex1``/``all1`` over the trace's
    positions, propositions as second-order variables ``P<i>``), produced with an explicit stack,
    so any depth the checker accepts is written out; a program over ``MAX_MONA_TEXT``
    characters is refused with that limit named."""
    index = {p: i for i, p in enumerate(props)}
    out: list[str] = []
    size = 0
    used: set[int] = set()
    stack: list[str | tuple[Formula, str]] = [(desugar_all(f), "0")]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            size += len(item)
            if size > MAX_MONA_TEXT:
                raise SciltlError(f"the MONA program for this formula exceeds {MAX_MONA_TEXT:,} "
                                  f"characters (MAX_MONA_TEXT; nested G and R double it); use "
                                  f"--backend native")
            continue
        g, v = item
        pieces: list[str | tuple[Formula, str]]
        match g:
            case Const():
                pieces = ["true" if g.value else "false"]
            case Prop():
                i = index[g.name]
                used.add(i)
                pieces = [f"({v} in P{i})"]
            case Not():
                pieces = ["~(", (g.arg, v), ")"]
            case And() | Or():
                parts = _chain(g)     # one n-ary group, as ltlf2dfa reads it
                op = " & " if isinstance(g, And) else " | "
                pieces = ["("]
                for k, h in enumerate(parts):
                    pieces += [op, (h, v)] if k else [(h, v)]
                pieces.append(")")
            case Next() | WeakNext():
                x = _next_var(v)
                step = f"{x}=1" if v == "0" else f"{x}={v}+1"
                pieces = [f"(ex1 {x}: {x} in $ & {step} & ", (g.arg, x), ")"]
                if isinstance(g, WeakNext):
                    last = "0" if v == "0" else v
                    pieces = [f"(({last} = max($)) | "] + pieces + [")"]
            case Until() | Eventually():
                left, right = (Const(True), g.arg) if isinstance(g, Eventually) else (g.left,
                                                                                     g.right)
                x = _next_var(v)
                y = _next_var(x)
                pieces = [f"(ex1 {x}: {x} in $ & {v}<={x}&{x}<=max($) & ", (right, x),
                          f" & (all1 {y}: {y} in $ & {v}<={y}&{y}<{x} => ", (left, y), "))"]
            case Release() | Always():
                left, right = (Const(False), g.arg) if isinstance(g, Always) else (g.left,
                                                                                   g.right)
                x = _next_var(v)
                y = _next_var(x)
                pieces = [f"((ex1 {x}: {x} in $ & {v}<={x}&{x}<=max($) & ", (left, x),
                          f" & (all1 {y}: {y} in $ & {v}<={y}&{y}<={x} => ", (right, y),
                          f")) | (all1 {y}: {y} in $ & {v}<={y}&{y}<=max($) => ", (right, y),
                          "))"]
            case Atom():
                raise TypeError("build_dfa needs an abstracted formula (Prop/Const leaves), "
                                "got an Atom")
            case _:
                raise unknown_node(g)
        stack += reversed(pieces)
    body = "".join(out)
    free = ", ".join(f"P{i}" for i in sorted(used))
    decl = f"var2 {free};\n" if free else ""
    return f"# written by sciltl in ltlf2dfa's encoding;\n{_HEADER};\n{decl}{body};\n"


MEMORY_LIMIT_MB = 4096   # MONA's address space; SCILTL_MONA_MEMORY_MB overrides it


def memory_limit_mb() -> int:
    raw = os.environ.get("SCILTL_MONA_MEMORY_MB")
    if raw is None:
        return MEMORY_LIMIT_MB
    try:
        mb = int(raw)
    except ValueError:
        raise SciltlError(f"SCILTL_MONA_MEMORY_MB={raw!r}: expected a whole number of MiB") \
            from None
    if mb < 16:
        raise SciltlError(f"SCILTL_MONA_MEMORY_MB={mb}: at least 16 MiB")
    return mb


def _limit_memory(mb: int):
    def apply() -> None:   # runs in the child, before MONA starts
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (mb << 20, mb << 20))
    return apply


def run_mona(program: str, timeout: float | None = 30.0) -> str:
    """Run MONA (``-q -u -w``, as ltlf2dfa does) on a program in a private temp directory,
    within ``timeout`` seconds and ``memory_limit_mb()`` MiB of address space."""
    exe = mona_path()
    if exe is None:
        raise SciltlError(f"the MONA backend needs the `mona` program, which is not on PATH: "
                          f"{INSTALL_HINT}")
    with tempfile.TemporaryDirectory(prefix="sciltl-mona-") as tmp:
        path = os.path.join(tmp, "formula.mona")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(program)
        try:
            mb = memory_limit_mb()
            res = subprocess.run([exe, "-q", "-u", "-w", path], capture_output=True, text=True,
                                 timeout=timeout, cwd=tmp, preexec_fn=_limit_memory(mb))
        except subprocess.TimeoutExpired:
            raise SciltlError(f"MONA did not finish within {timeout} s; raise the timeout or "
                              f"use --backend native") from None
    out_of_memory = res.returncode != 0 and (
        res.returncode < 0 or any(w in (res.stderr + res.stdout).lower()
                                  for w in ("memory", "alloc", "bad_alloc")))
    if out_of_memory:
        raise SciltlError(f"MONA stopped (exit status {res.returncode}), most likely at its memory "
                          f"limit of {mb} MiB; raise SCILTL_MONA_MEMORY_MB or use --backend "
                          f"native")
    if res.returncode != 0 or "Transitions:" not in res.stdout:
        msg = (res.stderr.strip() or res.stdout.strip()).splitlines()
        raise SciltlError("MONA failed: " + (" / ".join(msg[-3:]) if msg else
                                             f"exit status {res.returncode}"))
    return res.stdout


@dataclass
class MonaAutomaton:
    """MONA's raw DFA as printed: its own numbering, its extra state 0 included."""

    free_vars: list[str]
    init: int
    accepting: set[int]
    n_states: int
    trans: list[list[tuple[str, int]]]     # per state: (ternary guard over free_vars, target)


_STATE = re.compile(r"^State (\d+): ([01X]*) -> state (\d+)$", re.M)


def _field(text: str, head: str) -> str | None:
    m = re.search(r"^" + re.escape(head) + r"(.*)$", text, re.M)
    return m.group(1) if m else None


def parse_mona_output(text: str) -> MonaAutomaton:
    """Read MONA's ``-w`` listing: free variables, initial/accepting states, transitions."""
    free = _field(text, "DFA for formula with free variables:")
    init = _field(text, "Initial state:")
    acc = _field(text, "Accepting states:")
    size = re.search(r"^Automaton has (\d+) state", text, re.M)
    if free is None or init is None or acc is None or size is None:
        raise SciltlError("could not read MONA's output (no DFA listing found)")
    n = int(size.group(1))
    rows: list[list[tuple[str, int]]] = [[] for _ in range(n)]
    # One findall over the text: big automata print a million transition lines.
    for q, guard, t in _STATE.findall(text):
        rows[int(q)].append((guard, int(t)))
    return MonaAutomaton(free.split(), int(init), {int(x) for x in acc.split()}, n, rows)


def _guard_cube(guard: str, bits: list[int]) -> Cube:
    care = val = 0
    for ch, b in zip(guard, bits):
        if ch == "1":
            care |= 1 << b
            val |= 1 << b
        elif ch == "0":
            care |= 1 << b
    return care, val


def to_symbolic(m: MonaAutomaton, props: Sequence[str]) -> SymbolicDFA:
    """Our contract from MONA's automaton: MONA's variables ``P<i>`` back to ``props[i]``, and a
    fresh non-accepting initial state (index ``m.n_states``) in place of the empty-word state."""
    bits = []
    for v in m.free_vars:
        if not re.fullmatch(r"P\d+", v) or int(v[1:]) >= len(props):
            raise SciltlError(f"unexpected free variable {v!r} in MONA's output")
        bits.append(int(v[1:]))
    cubes: dict[str, Cube] = {}
    trans = []
    for row in m.trans:
        out = []
        for g, t in row:
            c = cubes.get(g)
            if c is None:
                c = cubes[g] = _guard_cube(g, bits)
            out.append((c, t))
        trans.append(out)
    first = {t for _, t in m.trans[m.init]}
    if len(first) != 1:
        raise SciltlError("unexpected MONA automaton: its initial state branches on the letter")
    empty_word_state = first.pop()
    trans.append(list(trans[empty_word_state]))
    accepting = [q in m.accepting for q in range(m.n_states)] + [False]
    return SymbolicDFA(tuple(props), m.n_states, accepting, trans)


def build_symbolic(formula: Formula, props: Sequence[str], timeout: float | None = 30.0
                   ) -> SymbolicDFA:
    """The (unminimized) DFA of ``formula`` through ltlf2dfa + MONA; ``timeout`` bounds MONA's
    run and the reading of its output (which can take as long for a large automaton)."""
    deadline = None if timeout is None else time.monotonic() + timeout
    out = run_mona(mona_program(formula, props), timeout)
    check_deadline(deadline)
    raw = parse_mona_output(out)
    check_deadline(deadline)
    return to_symbolic(raw, props)
