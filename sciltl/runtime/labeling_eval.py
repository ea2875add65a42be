"""Evaluating a ``Labeling`` on a belief: atom values → atom and proposition truths → letter.

``compile_labeling`` turns the atoms into an inverted index (for each state, the atoms whose
index set contains it, with its coefficient) and the propositions into postfix programs, so that
both the numpy path here and the compiled MCTS engine evaluate every atom in one pass over the
belief's support: the cost follows the support, not the number of states or the size of the
atoms' index sets.

Extreme atoms need care about states outside the support: they have probability 0, so
``max_{s in idx} b[s]`` is at least 0 (and ``min`` is 0) whenever some state of ``idx`` is not
in the support. The count of support states inside ``idx`` tells.

The numpy path has one implementation, over a batch of beliefs (``batch_letters``: the exact
solver labels every child of a layer at once); one belief is a batch of one (``letter``), so
both give the same bits. The comparisons are those of ``sciltl.core.labels.holds``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sciltl.core.graph import row_entries
from sciltl.core.labels import ExtremeAtom, Labeling, LinearAtom, PropExpr, holds
from sciltl.runtime.belief import SparseBelief

# Comparison and atom-kind codes shared with the compiled engine.
OP_CODES = {">": 0, ">=": 1, "<": 2, "<=": 3}
KIND_LINEAR, KIND_MAX, KIND_MIN = 0, 1, 2
# Postfix opcodes of a proposition program.
P_ATOM, P_CONST, P_NOT, P_AND, P_OR = 0, 1, 2, 3, 4


@dataclass
class CompiledLabeling:
    """A labeling as flat arrays (see the module docstring)."""

    n_states: int
    inv_ptr: np.ndarray     # int64 (S+1): entries of state s are inv_ptr[s]:inv_ptr[s+1]
    inv_atom: np.ndarray    # int32: the atom of each entry
    inv_coef: np.ndarray    # float64: its coefficient (1 for extreme atoms)
    atom_kind: np.ndarray   # int8: KIND_*
    atom_op: np.ndarray     # int8: OP_CODES
    atom_c: np.ndarray      # float64
    atom_size: np.ndarray   # int64: distinct states in the atom's index set
    prog_op: np.ndarray     # int32: postfix opcodes of all propositions, concatenated
    prog_arg: np.ndarray    # int32
    prop_start: np.ndarray  # int64 (P+1): program of prop i is prog[prop_start[i]:prop_start[i+1]]
    eps: float
    # Letter bits that taking action a sets (did(...) propositions); empty when there are none.
    action_bits: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_atoms(self) -> int:
        return int(self.atom_kind.shape[0])

    @property
    def n_props(self) -> int:
        return int(self.prop_start.shape[0] - 1)


def flatten_prop(expr: PropExpr, n_atoms: int | None = None) -> tuple[list[int], list[int]]:
    """A proposition expression as postfix ``(opcodes, args)``; AND/OR carry their arity."""
    ops: list[int] = []
    args: list[int] = []

    def emit(op: int, arg: int) -> None:
        ops.append(op)
        args.append(arg)

    def go(e: PropExpr) -> None:
        tag = e[0]
        if tag == "atom":
            i = int(e[1])
            if n_atoms is not None and not 0 <= i < n_atoms:
                raise ValueError(f"proposition refers to atom {i}, but there are {n_atoms}")
            emit(P_ATOM, i)
        elif tag == "const":
            emit(P_CONST, 1 if e[1] else 0)
        elif tag == "not":
            go(e[1])
            emit(P_NOT, 0)
        elif tag in ("and", "or"):
            kids = tuple(e[1])
            if not kids:   # empty conjunction is true, empty disjunction false
                emit(P_CONST, 1 if tag == "and" else 0)
                return
            for k in kids:
                go(k)
            emit(P_AND if tag == "and" else P_OR, len(kids))
        else:
            raise ValueError(f"unknown proposition node {tag!r}")

    go(expr)
    return ops, args


def eval_prop(expr: PropExpr, truths) -> bool:
    """Reference (recursive) evaluation of a proposition over atom truths."""
    tag = expr[0]
    if tag == "atom":
        return bool(truths[expr[1]])
    if tag == "const":
        return bool(expr[1])
    if tag == "not":
        return not eval_prop(expr[1], truths)
    if tag == "and":
        return all(eval_prop(k, truths) for k in expr[1])
    if tag == "or":
        return any(eval_prop(k, truths) for k in expr[1])
    raise ValueError(f"unknown proposition node {tag!r}")


def compile_labeling(labeling: Labeling, n_states: int) -> CompiledLabeling:
    """Flatten ``labeling`` for a model with ``n_states`` states."""
    states: list[np.ndarray] = []
    atoms: list[np.ndarray] = []
    coefs: list[np.ndarray] = []
    kind, op, cs, size = [], [], [], []
    for i, at in enumerate(labeling.atoms):
        idx = np.asarray(at.idx, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n_states):
            raise ValueError(f"atom {i} ({at.text or at}) refers to a state outside "
                             f"0..{n_states - 1}")
        if isinstance(at, LinearAtom):
            coef = np.asarray(at.coef, dtype=np.float64)
            if coef.shape != idx.shape:
                raise ValueError(f"atom {i}: idx and coef differ in length")
            # Repeated states add up, as in p·b; zero coefficients need no entry.
            u, inv = np.unique(idx, return_inverse=True)
            cu: np.ndarray = np.bincount(inv, weights=coef, minlength=u.size)
            nz = cu != 0.0
            u, cu = u[nz], cu[nz]
            kind.append(KIND_LINEAR)
        elif isinstance(at, ExtremeAtom):
            if at.kind not in ("max", "min"):
                raise ValueError(f"atom {i}: unknown extreme kind {at.kind!r}")
            u = np.unique(idx)
            cu = np.ones(u.size)
            kind.append(KIND_MAX if at.kind == "max" else KIND_MIN)
        else:
            raise TypeError(f"atom {i}: unknown atom type {type(at).__name__}")
        if at.op not in OP_CODES:
            raise ValueError(f"atom {i}: unknown comparison {at.op!r}")
        op.append(OP_CODES[at.op])
        cs.append(float(at.c))
        size.append(int(u.size))
        states.append(u)
        atoms.append(np.full(u.size, i, dtype=np.int32))
        coefs.append(cu)
    if states:
        st = np.concatenate(states)
        at_ = np.concatenate(atoms)
        co = np.concatenate(coefs)
    else:
        st, at_, co = np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros(0)
    order = np.argsort(st, kind="stable")
    st, at_, co = st[order], at_[order], co[order]
    inv_ptr = np.zeros(n_states + 1, dtype=np.int64)
    np.cumsum(np.bincount(st, minlength=n_states), out=inv_ptr[1:])

    pops: list[int] = []
    pargs: list[int] = []
    starts = [0]
    for e in labeling.props:
        o, a = flatten_prop(e, len(labeling.atoms))
        pops += o
        pargs += a
        starts.append(len(pops))
    return CompiledLabeling(
        n_states=n_states, inv_ptr=inv_ptr, inv_atom=at_.astype(np.int32),
        inv_coef=co.astype(np.float64), atom_kind=np.array(kind, dtype=np.int8),
        atom_op=np.array(op, dtype=np.int8), atom_c=np.array(cs, dtype=np.float64),
        atom_size=np.array(size, dtype=np.int64), prog_op=np.array(pops, dtype=np.int32),
        prog_arg=np.array(pargs, dtype=np.int32), prop_start=np.array(starts, dtype=np.int64),
        eps=float(labeling.eps), action_bits=_action_bits(labeling))


def _action_bits(labeling: Labeling) -> np.ndarray:
    """For each action index, the letter bits of the did(...) propositions it makes true."""
    n = 1 + max((a for acts in labeling.did.values() for a in acts), default=-1)
    bits = np.zeros(n, dtype=np.int64)
    for prop, acts in labeling.did.items():
        for a in acts:
            bits[a] |= 1 << prop
    return bits


def action_letter(cl: CompiledLabeling, a: int) -> int:
    """The letter bits that taking action ``a`` adds to the belief's own (did(...))."""
    return int(cl.action_bits[a]) if a < cl.action_bits.size else 0


def has_did(cl: CompiledLabeling) -> bool:
    """Whether the labeling has did(...) propositions (letters depend on the action)."""
    return bool(cl.action_bits.any())


_OPS = {v: k for k, v in OP_CODES.items()}


def _entries(cl: CompiledLabeling, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every support entry, its inverted-index entries: ``(offsets, lens)``."""
    return row_entries(cl.inv_ptr, idx)


def batch_atom_values(cl: CompiledLabeling, ptr: np.ndarray, idx: np.ndarray,
                      p: np.ndarray) -> np.ndarray:
    """``(C, n_atoms)``: the value of every atom's left-hand side (``p·b``, or the max/min) on
    each of ``C`` beliefs; belief ``c`` is ``idx[ptr[c]:ptr[c+1]], p[same]``.

    Linear values are sums in the order of the support (``bincount`` adds its weights in input
    order), so a belief gets the same bits alone as inside a batch."""
    C = ptr.shape[0] - 1
    n_at = cl.n_atoms
    if C == 0 or n_at == 0:
        return np.zeros((C, n_at))
    offs, lens = _entries(cl, idx)
    ent_belief = np.repeat(np.arange(C, dtype=np.int64), np.diff(ptr))
    key = np.repeat(ent_belief, lens) * n_at + cl.inv_atom[offs].astype(np.int64)
    e_val = np.repeat(p, lens)
    kinds = cl.atom_kind
    flat = np.zeros(C * n_at)
    if np.any(kinds == KIND_LINEAR):
        flat = np.bincount(key, weights=e_val * cl.inv_coef[offs], minlength=C * n_at)
    if np.any(kinds == KIND_MAX):
        # Probabilities are positive, so starting from 0 also gives the 0 of the states of the
        # atom's set outside the support (and of an empty set).
        mx = np.zeros(C * n_at)
        np.maximum.at(mx, key, e_val)
        sel = np.tile(kinds == KIND_MAX, C)
        flat[sel] = mx[sel]
    if np.any(kinds == KIND_MIN):
        mn = np.full(C * n_at, np.inf)
        np.minimum.at(mn, key, e_val)
        cnt = np.bincount(key, minlength=C * n_at)
        size = np.tile(cl.atom_size, C)
        mn[(cnt < size) | (cnt == 0)] = 0.0   # a state of the set has probability 0
        sel = np.tile(kinds == KIND_MIN, C)
        flat[sel] = mn[sel]
    return flat.reshape(C, n_at)


def batch_atom_truths(cl: CompiledLabeling, values: np.ndarray) -> np.ndarray:
    """``(C, n_atoms)``: which atoms hold, from their values (the rule of ``holds``)."""
    truth = np.empty(values.shape, dtype=bool)
    for i in range(cl.n_atoms):
        truth[:, i] = holds(_OPS[int(cl.atom_op[i])], values[:, i], float(cl.atom_c[i]), cl.eps)
    return truth


def batch_programs(cl: CompiledLabeling, truths: np.ndarray) -> np.ndarray:
    """``(C, n_props)``: proposition truths from atom truths, by running the postfix programs
    on every row at once."""
    C = truths.shape[0]
    out = np.zeros((C, cl.n_props), dtype=bool)
    for pi in range(cl.n_props):
        stack: list[np.ndarray] = []
        for k in range(int(cl.prop_start[pi]), int(cl.prop_start[pi + 1])):
            o, arg = int(cl.prog_op[k]), int(cl.prog_arg[k])
            if o == P_ATOM:
                stack.append(truths[:, arg])
            elif o == P_CONST:
                stack.append(np.full(C, bool(arg)))
            elif o == P_NOT:
                stack.append(~stack.pop())
            else:
                args = stack[-arg:]
                del stack[-arg:]
                r = args[0].copy()
                for x in args[1:]:
                    r = (r & x) if o == P_AND else (r | x)
                stack.append(r)
        out[:, pi] = stack[0]
    return out


def batch_letters(cl: CompiledLabeling, ptr: np.ndarray, idx: np.ndarray,
                  p: np.ndarray) -> np.ndarray:
    """The letters ``L(b)`` of many beliefs at once (int64, one per belief; layout as in
    ``batch_atom_values``). ``letter`` is this for a batch of one."""
    props = batch_programs(cl, batch_atom_truths(cl, batch_atom_values(cl, ptr, idx, p)))
    bits = np.left_shift(np.int64(1), np.arange(cl.n_props, dtype=np.int64))
    return (props.astype(np.int64) * bits).sum(axis=1) if cl.n_props \
        else np.zeros(props.shape[0], dtype=np.int64)


def _one(b: SparseBelief) -> np.ndarray:
    return np.array([0, b.idx.shape[0]], dtype=np.int64)


def atom_values(cl: CompiledLabeling, b: SparseBelief) -> np.ndarray:
    """The value of every atom's left-hand side (``p·b``, or the max/min) on ``b``."""
    return batch_atom_values(cl, _one(b), b.idx, b.p)[0]


def atom_truths(cl: CompiledLabeling, b: SparseBelief) -> np.ndarray:
    """Which atoms hold on ``b`` (tolerance rule of ``holds``)."""
    return batch_atom_truths(cl, batch_atom_values(cl, _one(b), b.idx, b.p))[0]


def run_programs(cl: CompiledLabeling, truths: np.ndarray) -> np.ndarray:
    """Proposition truths from one belief's atom truths, by running the postfix programs."""
    return batch_programs(cl, np.asarray(truths, dtype=bool)[None, :])[0]


def prop_truths(cl: CompiledLabeling, b: SparseBelief) -> np.ndarray:
    """Which propositions (in the DFA's order) hold on ``b``."""
    return run_programs(cl, atom_truths(cl, b))


def letter_of(truths: np.ndarray) -> int:
    """The DFA letter: bit ``i`` set iff proposition ``i`` holds."""
    return int(sum(1 << i for i, t in enumerate(truths) if t))


def letter(cl: CompiledLabeling, b: SparseBelief) -> int:
    """The DFA letter ``L(b)``."""
    return int(batch_letters(cl, _one(b), b.idx, b.p)[0])
