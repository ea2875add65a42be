"""MCTS on the product belief MDP (SEMANTICS §8, the paper's Algorithm 1): the Python side.

The tree lives in preallocated arrays: per node its DFA state, status, visit count, the slice of
a shared pool that holds its exact belief (support indices and probabilities), the observation
that led to it and its next sibling; per (node, action) the visit count, the running mean of the
return and the first child. Children of an action are a linked list of observation nodes, so a
model with many observations costs only the children actually seen. When an array is full the
compiled search stops before the next simulation, the Python side doubles it and the search goes
on: nothing in the hot loop allocates.

A simulation samples ``s ~ B(root)``, descends by UCB1 (untried actions first, ties broken at
random), samples ``s' ~ T(s, a, ·)`` and ``o ~ O(a, s', ·)``, adds one node with its exact
belief, then rolls out to ``d_max`` actions from the root, updating the exact belief and the DFA
state at every step. A step's letter is the new belief's OR the did(...) bits of the action taken
(``product.step``'s letter; the root's DFA state is the caller's). The return is 1 if the DFA
reaches acceptance within ``d_max`` actions (the path ends there), 0 on the trap or at the depth
limit.

This module builds the arrays (``model_arrays``, ``labeling_arrays``, ``_scratch``, ``_tree``)
and holds ``MCTSEngine``; the compiled code is in ``kernels``. Importing it imports numba
(compiled functions are cached on disk; the first call in a fresh checkout compiles them, which
takes a while once). ``sciltl.runtime`` does not import it.
"""
from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.graph import by_target, row_entries, steps_back
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.labeling_eval import (
    P_ATOM, P_CONST, P_NOT, P_OR, CompiledLabeling, compile_labeling)
from sciltl.runtime.limits import (EVERY_STEP, INIT_NAMES, LOOKAHEAD_POSTERIORS,
                                   MAX_TREE_NODES, ROLLOUT_NAMES)
import sciltl.runtime.mcts.aot as aot
import sciltl.runtime.mcts.kernels as _kernels
from sciltl.runtime.mcts.kernels import (
    ST_ACCEPT, ST_RUNNING, ST_STUCK, ST_TRAP, DFAArrays, HeurArrays, LabelArrays, ModelArrays,
    Scratch, Tree)
from sciltl.runtime.product import dfa_distance

_BUNDLES: dict[str, type] = {c.__name__: c for c in (ModelArrays, LabelArrays, DFAArrays,
                                                     HeurArrays, Scratch, Tree)}


def _entry(name: str) -> Callable:
    """The entry kernel ``name``: the ahead-of-time module's, its arguments checked, when the
    package runs it (``aot.chosen()``), else numba's JIT function."""
    module = aot.chosen()[0]
    if module is None:
        return getattr(_kernels, name)
    return aot.checked(name, getattr(module, name), _BUNDLES)


_allowed = _entry("_allowed")
_bupdate = _entry("_bupdate")
_letter = _entry("_letter")
_lookahead = _entry("_lookahead")
_lookahead2 = _entry("_lookahead2")
_new_root = _entry("_new_root")
_reroot = _entry("_reroot")
_rollouts = _entry("_rollouts")
_search = _entry("_search")

__all__ = ["INITS", "ROLLOUTS", "ST_ACCEPT", "ST_RUNNING", "ST_STUCK", "ST_TRAP", "InitHook",
           "MCTSEngine", "compiled_letter", "compiled_update", "dfa_arrays", "heur_arrays",
           "labeling_arrays", "model_arrays", "seed_state"]

# The kernels' codes of the rollout policies (0 uniform, 1 greedy, 2 lookahead) and of the
# built-in node initialisations (the paper's ⟨V̂_init, N_init⟩ hook: 0 none, Algorithm 1; 1 the
# one-step spec-guided lookahead, kernels._init_node; 2 the same, two steps at the root), in
# the order of the names the settings and the command line take.
ROLLOUTS = {name: code for code, name in enumerate(ROLLOUT_NAMES)}
INITS = {name: code for code, name in enumerate(INIT_NAMES)}
# A node initialisation given from Python: (belief, DFA state) -> (V̂_init per action, N_init
# per action), or None to leave the node as Algorithm 1 does.
InitHook = Callable[[SparseBelief, int], "tuple[np.ndarray, np.ndarray] | None"]
# sqrt(log N) and 1/sqrt(n) for small counts, looked up by UCB1 (index 0 unused: max(N, 1)).
_NTAB = 1 << 14
# The kernels keep the observation table densely too (``ModelArrays.Ot``: one load per
# successor instead of a row scan, 2-3x the simulations on the drone) while it holds at most
# DENSE_O_LIMIT entries (32 MiB: the size of every model that loaded before sparse storage),
# or at most DENSE_O_MAX (128 MiB) and DENSE_O_RATIO times the stored entries (the drone at
# N = 32: 5.2M entries, as many as stored; RockSample(11,11)'s would be 120 times as many).
DENSE_O_LIMIT = 1 << 22
DENSE_O_MAX = 1 << 24
DENSE_O_RATIO = 8
_SQLOG = np.sqrt(np.log(np.maximum(np.arange(_NTAB), 1).astype(np.float64)))
_RSQ = 1.0 / np.sqrt(np.maximum(np.arange(_NTAB), 1).astype(np.float64))
_MASK64 = (1 << 64) - 1


def seed_state(seed: int) -> np.ndarray:
    """A xoshiro256** state (``kernels._next_u64``) from an integer seed, by splitmix64 (as
    its authors recommend)."""
    x = int(seed) & _MASK64
    out = np.empty(4, dtype=np.uint64)
    for i in range(4):
        x = (x + 0x9E3779B97F4A7C15) & _MASK64
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        out[i] = z ^ (z >> 31)
    return out


# ---------------------------------------------------------------------------------------------
# The bundles the kernels read.

def _fit(bundle: Any) -> Any:
    """``bundle`` with every array writable, aligned and C-contiguous, as the compiled kernels
    take them: a copy where one is not (an array that came through Dask's pickling can be an
    unaligned view of a message buffer, which the ahead-of-time kernels refuse)."""
    bad = {f: np.require(v, requirements=["C", "A", "W"]) for f, v in zip(bundle._fields, bundle)
           if isinstance(v, np.ndarray)
           and not (v.flags.c_contiguous and v.flags.aligned and v.flags.writeable)}
    return bundle._replace(**bad) if bad else bundle


def model_arrays(model: Model) -> ModelArrays:
    """The model as the kernels read it: transitions flattened into one CSR (and padded)."""
    A, S = model.n_actions, model.n_states
    T_ptr, T_idx, T_p = _flat_csr(model.T_indptr, model.T_indices, model.T_probs)
    O_ptr, O_idx, O_p = _flat_csr(model.O_indptr, model.O_indices, model.O_probs)
    # One observation matrix per distinct one (a model whose sensor ignores the action, like
    # the drone's, keeps one: a fifth of the memory).
    o_act = np.zeros(A, np.int64)
    keep: list[int] = []
    for a in range(A):
        for i, b in enumerate(keep):
            if _same_rows(model, a, b):
                o_act[a] = i
                break
        else:
            o_act[a] = len(keep)
            keep.append(a)
    Z = model.n_obs
    # O[a, :, o] contiguous when small: an update then reads one likelihood per successor
    # instead of scanning its row; beyond the limit the kernels read the CSR (same bits).
    cells = len(keep) * Z * S
    dense_o = cells <= DENSE_O_LIMIT or (cells <= DENSE_O_MAX
                                         and cells <= DENSE_O_RATIO * max(model.obs_nnz, 1))
    if dense_o:
        Ot = np.zeros((len(keep), Z, S))
        for i, a in enumerate(keep):
            rows = np.repeat(np.arange(S), np.diff(model.O_indptr[a]))
            Ot[i, model.O_indices[a], rows] = model.O_probs[a]
    else:
        Ot = np.zeros((0, Z, 0))
    if model.available is None:
        avail = np.ones((1, 1), dtype=np.uint8)
        has = False
    else:
        avail = np.ascontiguousarray(np.asarray(model.available, dtype=np.uint8))
        has = True
    E_idx, E_p, E_lo, E_hi, ell = _padded(T_ptr, T_idx, T_p, A, S)
    return _fit(ModelArrays(T_ptr=T_ptr, T_idx=T_idx, T_p=T_p, E_idx=E_idx, E_p=E_p, E_lo=E_lo,
                       E_hi=E_hi, ell=ell, O_ptr=O_ptr, O_idx=O_idx, O_p=O_p, Ot=Ot,
                       dense_o=bool(dense_o), o_act=o_act, n_obs=int(Z), avail=avail,
                       has_avail=has))


def _flat_csr(indptr: np.ndarray, indices: list[np.ndarray],
              probs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-action CSR rows as one CSR over all actions: ``(ptr (A, S+1), idx int32, p)``."""
    A = len(indices)
    offs = np.cumsum([0] + [len(x) for x in indices])
    ptr = (np.asarray(indptr, dtype=np.int64) + offs[:-1, None]).astype(np.int64)
    idx = np.concatenate([np.asarray(x, dtype=np.int32) for x in indices]) \
        if A else np.zeros(0, np.int32)
    p = np.concatenate([np.asarray(x, dtype=np.float64) for x in probs]) if A else np.zeros(0)
    return ptr, idx, p


def _same_rows(model: Model, a: int, b: int) -> bool:
    """Whether actions ``a`` and ``b`` have the same observation probabilities."""
    return bool(np.array_equal(model.O_indptr[a], model.O_indptr[b])
                and np.array_equal(model.O_indices[a], model.O_indices[b])
                and np.array_equal(model.O_probs[a], model.O_probs[b]))


def _padded(T_ptr: np.ndarray, T_idx: np.ndarray, T_p: np.ndarray, A: int, S: int) -> tuple:
    """The transitions with every row padded to the longest one (ELL layout), with each row's
    lowest and highest successor, when padding costs at most half again the entries; else
    empty arrays and ``ell = False``. A pad repeats the row's first successor with
    probability 0 (a row without successors is padded with state 0: nothing reaches it with
    positive mass)."""
    deg = np.diff(T_ptr, axis=1) if A else np.zeros((0, S), np.int64)
    K = int(deg.max()) if deg.size else 0
    nnz = int(deg.sum())
    if K == 0 or A * S * K > 1.5 * nnz + 64 or S >= 2 ** 31:
        return (np.zeros((1, 1, 1), np.uint32), np.zeros((1, 1, 1)), np.zeros((1, 1), np.int64),
                np.zeros((1, 1), np.int64), False)
    # One action at a time: the temporaries (positions, masks) are S·K, not A·S·K (the drone
    # at N = 32: 0.2 GB, not 1 GB, on top of the model).
    E_idx = np.zeros((A, S, K), np.uint32)
    E_p = np.zeros((A, S, K))
    E_lo = np.empty((A, S), np.int64)
    E_hi = np.empty((A, S), np.int64)
    slot = np.arange(K)
    for a in range(A):
        d = deg[a]
        real = slot[None, :] < d[:, None]
        pos = T_ptr[a, :S, None] + np.where(real, slot[None, :], 0)
        np.minimum(pos, max(len(T_idx) - 1, 0), out=pos)
        first = T_idx[pos] if len(T_idx) else np.zeros(pos.shape, np.int32)
        E_idx[a] = np.where(real | (d[:, None] > 0), first, 0)
        E_p[a] = np.where(real, T_p[pos] if len(T_p) else 0.0, 0.0)
        del pos, first
        succ = E_idx[a].astype(np.int64)
        E_lo[a] = np.where(real, succ, S).min(axis=1)
        E_hi[a] = np.where(real, succ, -1).max(axis=1)
        # Rows without successors leave the range as it is.
        E_lo[a, d == 0] = S
        E_hi[a, d == 0] = -1
    return (np.ascontiguousarray(E_idx), np.ascontiguousarray(E_p), E_lo, E_hi, True)


def labeling_arrays(cl: CompiledLabeling, n_actions: int | None = None) -> LabelArrays:
    """The labeling as the kernels read it, for a model of ``n_actions`` actions (default:
    as many as its did(...) names).

    Extreme atoms over all states are flagged (``atom_all``) and left out of the inverted
    index; ``prop_atom[i]`` is the atom that proposition ``i`` is when it is a bare atom (-1
    otherwise), and ``simple`` says that all are, so no program needs to run. ``act_bits``
    holds every action's did(...) bits (zeros for a spec without did), so that a kernel ORs
    them into a step's letter without a branch; ``ValueError`` when the labeling names an
    action the model lacks."""
    S = cl.n_states
    nb = int(cl.action_bits.size)
    A = nb if n_actions is None else int(n_actions)
    if nb > A and cl.action_bits[A:].any():
        raise ValueError(f"the labeling's did(...) names action {nb - 1}, but the model has "
                         f"{A} actions")
    act_bits = np.zeros(max(A, 1), np.int64)
    act_bits[:min(nb, A)] = cl.action_bits[:A]
    atom_all = (cl.atom_kind != 0) & (cl.atom_size == S)
    keep = ~atom_all[cl.inv_atom] if cl.inv_atom.size else np.zeros(0, np.bool_)
    state_of = np.repeat(np.arange(S), np.diff(cl.inv_ptr))
    inv_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(state_of[keep], minlength=S), out=inv_ptr[1:])
    P = cl.n_props
    prop_atom = np.full(P, -1, dtype=np.int32)
    for i in range(P):
        a, b = int(cl.prop_start[i]), int(cl.prop_start[i + 1])
        if b - a == 1 and int(cl.prog_op[a]) == 0:
            prop_atom[i] = cl.prog_arg[a]
    simple = bool((prop_atom >= 0).all())
    return _fit(LabelArrays(
        inv_ptr=inv_ptr, inv_atom=np.ascontiguousarray(cl.inv_atom[keep]),
        inv_coef=np.ascontiguousarray(cl.inv_coef[keep]), atom_kind=cl.atom_kind,
        atom_op=cl.atom_op, atom_c=cl.atom_c, atom_size=cl.atom_size, atom_all=atom_all,
        any_all=bool(atom_all.any()), prog_op=cl.prog_op, prog_arg=cl.prog_arg,
        prop_start=cl.prop_start, prop_atom=prop_atom, simple=simple, eps=float(cl.eps),
        act_bits=act_bits, did_mask=int(np.bitwise_or.reduce(act_bits))))


def dfa_arrays(dfa: DFA) -> DFAArrays:
    """The DFA as the kernels read it, with each state's distance to acceptance."""
    return _fit(DFAArrays(delta=np.ascontiguousarray(dfa.delta, dtype=np.int32),
                     accepting=np.ascontiguousarray(dfa.accepting, dtype=np.bool_),
                     trap=int(dfa.trap), dist=dfa_distance(dfa)))


def _entries_by_atom(cl: CompiledLabeling) -> list[np.ndarray]:
    """Per atom, its entries in the inverted index (one sort, not a scan per atom: a
    quantifier can make thousands of atoms over millions of entries)."""
    order = np.argsort(cl.inv_atom, kind="stable")
    ends = np.cumsum(np.bincount(cl.inv_atom, minlength=cl.n_atoms))
    return np.split(order, ends[:-1]) if cl.n_atoms else []


def _entry_states(cl: CompiledLabeling) -> np.ndarray:
    """The state each entry of the inverted index belongs to."""
    return np.repeat(np.arange(cl.n_states), np.diff(cl.inv_ptr))


def _set_atoms(cl: CompiledLabeling, members: list[np.ndarray]) -> np.ndarray:
    """Per atom, whether it says ``P(set) > c`` (or ``>=``) with coefficients 1 and ``c > 0``
    over a nonempty set (``members``: ``_entries_by_atom``): the atoms the marginal groups,
    the reach and the sensing potentials read."""
    out = np.zeros(max(cl.n_atoms, 1), np.bool_)
    for i in range(cl.n_atoms):
        coef = cl.inv_coef[members[i]]
        out[i] = (int(cl.atom_kind[i]) == 0 and int(cl.atom_op[i]) <= 1
                  and float(cl.atom_c[i]) > 0.0 and len(coef) > 0
                  and bool(np.all(coef == 1.0)))
    return out


def marginal_max_groups(cl: CompiledLabeling) -> list[list[int]]:
    """The atoms that together say ``max_x P(X = x) > c``: the operands of an ``or`` (nested
    ones flattened) that are all ``P(set) > c`` (or ``>=``) with coefficients 1, one
    threshold, pairwise disjoint sets, at least two of them, as a quantifier ``any x: P(X ==
    x) > c`` gives. Each group is a max over a marginal, as an extreme atom is one over
    states: the heuristic measures both alike (``heur_arrays``)."""
    members = _entries_by_atom(cl)
    owner = _entry_states(cl)
    plain = _set_atoms(cl, members)

    groups: list[list[int]] = []
    for pi in range(cl.n_props):
        stack: list[list[int] | None] = []
        for k in range(int(cl.prop_start[pi]), int(cl.prop_start[pi + 1])):
            op, arg = int(cl.prog_op[k]), int(cl.prog_arg[k])
            if op == P_ATOM:
                stack.append([arg] if plain[arg] else None)
            elif op == P_CONST:
                stack.append(None)
            elif op == P_NOT:
                stack[-1] = None
            else:
                top = stack[len(stack) - arg:]
                del stack[len(stack) - arg:]
                if op == P_OR and all(t is not None for t in top):
                    stack.append([a for t in top for a in t])   # type: ignore[union-attr]
                else:
                    groups.extend(t for t in top if t is not None and len(t) > 1)
                    stack.append(None)
        groups.extend(t for t in stack if t is not None and len(t) > 1)
    out = []
    for g in groups:
        c = {float(cl.atom_c[i]) for i in g}
        states = np.concatenate([owner[members[i]] for i in g])
        if len(c) == 1 and len(np.unique(states)) == len(states):
            out.append(sorted(set(g)))
    return out


REACH_GAMMA = 0.9            # a reach atom's potential: this factor per step from its set
# A guided rollout step whose best action is expected to change the belief's soft value by less
# than this takes a uniformly random action instead: the guidance says nothing there (on
# twotargets each further look at a cell found empty gains a tenth of the last one, 9.4e-3,
# 9.7e-4, 9.7e-5, and a move 0), and a random step explores where the greedy one would stay
# (docs/quality.md, sixth round; 1e-3 lost probe).
PROGRESS_TOL = 3e-4
# A false sensing atom's fuzzy truth is at least this times its set's mass where an action can
# confirm it (times REACH_GAMMA per step from there), at most 0.5: on twotargets, at 0.25 a
# look again at a cell found empty (a 4% chance to finish now) still beat the move on to the
# next cell with two steps left (exact: 0.047 against 0.429); 0 turns the potentials off.
SENSE_WEIGHT = 1.0
SENSE_TOL = 1e-9             # observation rows closer than this tell nothing apart
REACH_MAX_ENTRIES = 1 << 22  # R·S of the potentials (32 MiB), at most: atoms past it get none
REACH_MAX_EDGES = 1 << 24    # transitions walked by all the atoms' searches together, at most


def _n_edges(model: Model) -> int:
    return sum(len(ix) for ix in model.T_indices)


def _transitions(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """The model's transitions of positive probability (any action) grouped by target state
    (``graph.by_target``), for ``steps_back``: per state, the fewest transitions to a set."""
    S = model.n_states
    src = np.concatenate([np.repeat(np.arange(S), np.diff(model.T_indptr[a]))
                          for a in range(model.n_actions)])
    dst = np.concatenate([np.asarray(ix, np.int64) for ix in model.T_indices])
    keep = np.concatenate([np.asarray(pr) > 0 for pr in model.T_probs])
    return by_target(src[keep], dst[keep], S)


def reach_potentials(model: Model, cl: CompiledLabeling, skip: set[int],
                     graph: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reach atoms (``P(set) > c`` with coefficients 1, ``c > 0``, whose set other states
    can move into) and per such atom ``REACH_GAMMA^d(s)``, ``d`` the fewest steps from ``s``
    to its set: a belief's mass near the set counts toward it, discounted, where its plain
    value ``P(set)`` gives no direction until mass arrives (``P(pos == 0) >= 1`` reads 0 one
    cell away as six). ``graph``: ``_transitions(model)``, when the caller has it. Returns
    ``(row per atom or -1, W, closed)``, ``closed`` the atoms searched whose set nothing
    moves into."""
    S = cl.n_states
    rows = np.full(max(cl.n_atoms, 1), -1, np.int64)
    closed = np.zeros(max(cl.n_atoms, 1), np.bool_)
    W: list[np.ndarray] = []
    edges = _n_edges(model)
    if edges > REACH_MAX_EDGES or cl.n_atoms == 0:
        return rows, np.zeros((0, S)), closed    # checked before the edge arrays are built
    members = _entries_by_atom(cl)
    owner = _entry_states(cl)
    eligible = _set_atoms(cl, members)
    searched = 0
    grouped = graph             # else built for the first search
    for i in range(cl.n_atoms):
        if i in skip or not eligible[i]:
            continue
        # both budgets are checked before the search and the row they would pay for
        if (len(W) + 1) * S > REACH_MAX_ENTRIES or (searched + 1) * edges > REACH_MAX_EDGES:
            break
        searched += 1
        target = np.zeros(S, np.bool_)
        target[owner[members[i]]] = True
        if grouped is None:
            grouped = _transitions(model)
        d = steps_back(grouped, target)
        if not np.any(d > 0):
            closed[i] = True    # nothing moves into the set: the plain value is all there is
            continue
        rows[i] = len(W)
        W.append(np.where(d >= 0, REACH_GAMMA ** np.maximum(d, 0), 0.0))
    return rows, (np.stack(W) if W else np.zeros((0, S))), closed


def _group_ids(values: np.ndarray, cols: list[int]) -> np.ndarray:
    """Per state, the index of its record restricted to the variables ``cols`` (one id per
    distinct restricted record; all 0 for no column)."""
    if not cols:
        return np.zeros(values.shape[0], np.int64)
    return np.unique(values[:, cols], axis=0, return_inverse=True)[1].reshape(-1)


def _varies(gid: np.ndarray, member: np.ndarray) -> bool:
    """Whether some group of ``gid`` holds both members and non-members."""
    n = np.bincount(gid)
    k = np.bincount(gid, weights=member.astype(np.float64), minlength=len(n))
    return bool(np.any((k > 0) & (k < n)))


def _sensing_states(model: Model, member: np.ndarray, cols: list[int]) -> np.ndarray | None:
    """The states of the set ``member`` from which one action can confirm it: some successor
    ``s2`` (in the set) of an action ``a`` whose observation row ``O[a, s2]`` differs from
    that of *every* state outside the set that agrees with ``s2`` on the variables outside
    ``cols`` (the atom's variables), so that what it sees there tells it from each
    alternative. Differing from some alternative is not enough: a look at a cell found empty
    tells the targets behind it from the one in it, again and again. None when the pairs to
    compare are past ``REACH_MAX_EDGES``."""
    S = model.n_states
    others = [v for v in range(model.values.shape[1]) if v not in cols]
    gid = _group_ids(model.values, others)
    G = int(gid.max()) + 1
    mem = np.flatnonzero(member)
    opp = np.flatnonzero(~member)
    opp = opp[np.argsort(gid[opp], kind="stable")]
    co = np.bincount(gid[opp], minlength=G)
    ostart = np.concatenate([[0], np.cumsum(co)])[:-1]
    per = co[gid[mem]]                      # the alternatives of each member
    npairs = int(per.sum())
    # Each pair compares the two observation rows of every action: at least one entry each.
    if npairs * model.n_actions > REACH_MAX_EDGES:
        return None                         # checked before the pairs are built
    lens = [np.diff(model.O_indptr[a]) for a in range(model.n_actions)]
    keep = per > 0
    mem, per = mem[keep], per[keep]
    out = np.zeros(S, np.bool_)
    if not len(mem):
        return out
    if sum(int(per @ ln[mem]) for ln in lens) > REACH_MAX_EDGES:
        return None                         # the members' side of the comparisons
    pm = np.repeat(mem, per)
    first = np.concatenate([[0], np.cumsum(per)])[:-1]
    po = opp[np.repeat(ostart[gid[mem]] - first, per) + np.arange(npairs)]
    if sum(int(ln[po].sum()) for ln in lens) > REACH_MAX_EDGES:
        return None
    for a in range(model.n_actions):
        differ = _rows_differ(model, a, pm, po, SENSE_TOL)
        disc = np.zeros(S, np.bool_)
        disc[mem] = np.logical_and.reduceat(differ, first)
        if not disc.any():
            continue
        ptr = model.T_indptr[a]
        src = np.repeat(np.arange(S), np.diff(ptr))
        dst = np.asarray(model.T_indices[a], np.int64)
        hit = disc[dst] & (np.asarray(model.T_probs[a]) > 0) & member[src]
        out[src[hit]] = True
    return out


def _rows_differ(model: Model, a: int, pm: np.ndarray, po: np.ndarray,
                 tol: float) -> np.ndarray:
    """Per pair ``k``, whether ``|O(a, pm[k], o) - O(a, po[k], o)| > tol`` for some ``o``, from
    the two CSR rows (the difference of a dense table's rows, exactly: ``x + (-y)`` is
    ``x - y``, and an observation in one row only is its probability)."""
    ptr, ix, p = model.O_indptr[a], model.O_indices[a], model.O_probs[a]
    Z = max(model.n_obs, 1)
    keys, vals = [], []
    for rows, sign in ((pm, 1.0), (po, -1.0)):
        offs, ln = row_entries(ptr, rows)
        keys.append(np.repeat(np.arange(rows.size, dtype=np.int64), ln) * Z + ix[offs])
        vals.append(sign * p[offs])
    key = np.concatenate(keys)
    uk, inv = np.unique(key, return_inverse=True)
    d = np.bincount(inv.ravel(), weights=np.concatenate(vals), minlength=uk.size)
    out = np.zeros(pm.size, np.bool_)
    out[uk[np.abs(d) > tol] // Z] = True
    return out


def sense_potentials(model: Model, cl: CompiledLabeling, atoms: list[int],
                     taken: int = 0, closed: frozenset[int] = frozenset(),
                     graph: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The sensing potentials of ``atoms`` (``P(set) > c`` atoms whose set nothing moves
    into, and the members of marginal groups): per atom ``REACH_GAMMA^d(s)``, ``d`` the
    fewest steps from ``s``, a state of the set, to one where some action confirms it
    (``_sensing_states``), 0 outside the set. A belief's mass there raises the atom's fuzzy
    truth (``SENSE_WEIGHT``, ``kernels._soft_value``): on twotargets, once A is found, the
    cells where B can be seen are two moves away and no single step changes what the belief
    knows, so nothing else points a rollout there. A row that is 1 on the whole set
    (confirmed from anywhere, as on the drone and rocks) or 0 orders no two beliefs and is
    left out.
    ``taken``: rows of ``REACH_MAX_ENTRIES`` the reach potentials already use; ``closed``:
    the atoms that get one only if nothing moves into their set (those the reach
    potentials passed over, as their budget may have); ``graph``: ``_transitions(model)``,
    when the caller has it. Returns ``(row per atom or -1, W)``."""
    S = cl.n_states
    rows = np.full(max(cl.n_atoms, 1), -1, np.int64)
    W: list[np.ndarray] = []
    if not atoms or not SENSE_WEIGHT > 0.0:
        return rows, np.zeros((0, S))
    per = model.obs_nnz                   # one atom's pass over O
    edges = _n_edges(model)
    if per > REACH_MAX_EDGES or edges > REACH_MAX_EDGES:
        return rows, np.zeros((0, S))    # checked before any array of the search is built
    members = _entries_by_atom(cl)
    owner = _entry_states(cl)
    nv = model.values.shape[1]
    ids = [_group_ids(model.values, [u for u in range(nv) if u != v]) for v in range(nv)]
    grouped = _transitions(model) if graph is None else graph
    eligible = _set_atoms(cl, members)
    found: dict[tuple, int] = {}        # (variables, set) -> its row (-1: none)
    work = 0
    for i in atoms:
        # every atom's set and its variables cost S per variable (a quantifier can make
        # thousands of atoms), each new (variables, set) a pass over O and the edges
        if work + S * (nv + 1) > REACH_MAX_EDGES:
            break
        work += S * (nv + 1)
        if not eligible[i]:
            continue
        member = np.zeros(S, np.bool_)
        member[owner[members[i]]] = True
        cols = [v for v in range(nv) if _varies(ids[v], member)]
        if not cols:
            continue
        key = (tuple(cols), member.tobytes(), i in closed)
        if key not in found:
            if (taken + len(W) + 1) * S > REACH_MAX_ENTRIES \
                    or work + per + 2 * edges > REACH_MAX_EDGES:
                break
            work += per + 2 * edges
            found[key] = -1
            if i in closed and np.any(steps_back(grouped, member) > 0):
                continue                # a reach atom's set: not this potential's to read
            Y = _sensing_states(model, member, cols)
            if Y is not None and Y.any():
                d = np.where(member, steps_back(grouped, Y), -1)
                if np.any(d > 0):       # else every member can be confirmed where it is
                    found[key] = len(W)
                    W.append(np.where(d >= 0, REACH_GAMMA ** np.maximum(d, 0), 0.0))
        rows[i] = found[key]
    return rows, (np.stack(W) if W else np.zeros((0, S)))


def heur_arrays(cl: CompiledLabeling, dfa: DFA, model: Model | None = None) -> HeurArrays:
    """What the spec-guided heuristic reads: each DFA state's good letters (those that lower
    its distance to acceptance), each atom's range of values, and (given the ``model``) the
    reach potentials of ``reach_potentials``."""
    dist = dfa_distance(dfa)
    Q = dfa.n_states
    delta = np.asarray(dfa.delta)
    ptr = np.zeros(Q + 1, np.int64)
    lets: list[int] = []
    for q in range(Q):
        if dist[q] <= Q and not dfa.accepting[q]:
            good = np.nonzero(dist[delta[q]] < dist[q])[0]
            lets.extend(int(m) for m in good)
        ptr[q + 1] = len(lets)
    finite = dist[dist <= Q]
    na = cl.n_atoms
    lo = np.zeros(max(na, 1))
    hi = np.ones(max(na, 1))
    lg = np.zeros(max(na, 1), np.bool_)
    S = cl.n_states
    for i in range(na):
        kind = int(cl.atom_kind[i])
        size = max(int(cl.atom_size[i]), 1)
        if kind == 1:        # a max over states: from 1/size (spread evenly) to 1
            lo[i], hi[i], lg[i] = 1.0 / size, 1.0, True
        elif kind == 2:      # a min: from 0 to 1/size
            lo[i], hi[i] = 0.0, 1.0 / size
        else:                # p·b: between the least and the largest coefficient
            coef = cl.inv_coef[cl.inv_atom == i]
            n_named = len(coef)
            cmin = float(coef.min()) if n_named else 0.0
            cmax = float(coef.max()) if n_named else 0.0
            if n_named < S:  # states it does not name count with 0
                cmin, cmax = min(cmin, 0.0), max(cmax, 0.0)
            lo[i], hi[i] = cmin, cmax
    # A group saying max_x P(X = x) > c: each member on the log scale from 1/k (the
    # marginal spread evenly over its k values) to 1, like a max atom. On the linear scale
    # the expected largest marginal after a noiseless test is the same for every split of
    # the suspects, so the lookahead could not tell the middle probe from an end one
    # (bench/problems/probe.sciltl: all eleven probes valued 0.363); on the log scale it can.
    grouped: set[int] = set()
    for grp in marginal_max_groups(cl) if na else []:
        for i in grp:
            lo[i], hi[i], lg[i] = 1.0 / len(grp), 1.0, True
            grouped.add(i)
    c = np.asarray(cl.atom_c, np.float64) if na else np.zeros(1)
    sense = np.zeros(max(na, 1))
    if model is not None:
        # one transition graph for both potentials, built only if some atom can read one
        eligible = _set_atoms(cl, _entries_by_atom(cl)) if na else np.zeros(1, np.bool_)
        graph = _transitions(model) if eligible.any() and _n_edges(model) <= REACH_MAX_EDGES \
            else None
        reach, W, closed = reach_potentials(model, cl, grouped, graph)
        plain = [i for i in range(na) if reach[i] < 0 and eligible[i]]
        # those the reach potentials did not search (their budget) are checked there
        unsearched = frozenset(i for i in plain if i not in grouped and not closed[i])
        srows, SW = sense_potentials(model, cl, plain, W.shape[0], unsearched, graph)
        got = srows >= 0
        reach = np.where(got, srows + W.shape[0], reach)
        sense[got] = SENSE_WEIGHT
        W = np.concatenate([W, SW]) if SW.shape[0] else W
    else:
        reach, W = np.full(max(na, 1), -1, np.int64), np.zeros((0, cl.n_states))

    def g(x: np.ndarray) -> np.ndarray:
        return np.where(lg, np.log(np.maximum(x, 1e-300)), x)
    return _fit(HeurArrays(good_ptr=ptr, good_let=np.asarray(lets, np.int64).reshape(-1),
                      dmax=int(finite.max()) if finite.size else 0, atom_lo=lo, atom_hi=hi,
                      atom_log=lg, g_lo=g(lo), g_c=g(c), g_hi=g(hi), reach=reach, W=W,
                      sense=sense, gamma=float(REACH_GAMMA), progress=float(PROGRESS_TOL)))


def _scratch(S: int, A: int, cl: CompiledLabeling, Z: int, okey: int = 1) -> Scratch:
    """The work arrays for ``S`` states, ``A`` actions, ``Z`` observations and the labeling
    ``cl`` (``_lookahead`` writes ``A·Z`` soft values: a scratch for ``_letter`` alone may
    pass 1 and 1); ``okey``: room for a prediction's (observation, state) pairs, for a model
    without the dense ``Ot``."""
    na = max(cl.n_atoms, 1)
    return Scratch(acc=np.zeros(S), ones=np.ones(S), rb_idx=np.zeros(2 * S, np.int32),
                   rb_p=np.zeros(2 * S), val=np.zeros(na), cnt=np.zeros(na, np.int64),
                   truth=np.zeros(na, np.bool_),
                   stack=np.zeros(max(len(cl.prog_op), 1) + 1, np.bool_),
                   ok=np.zeros(A, np.uint8), cand=np.zeros(A, np.int32),
                   pidx=np.zeros(S, np.int32), pp=np.zeros(S), tau=np.zeros(na),
                   mu=np.zeros(cl.n_props), fstack=np.zeros(max(len(cl.prog_op), 1) + 1),
                   la=np.zeros(max(A, 1)), vr=np.zeros(na), cidx=np.zeros(S, np.int32),
                   sv=np.zeros(max(A * Z, 1)), okey=np.zeros(max(okey, 1), np.int64))


def _tree(nodes: int, pool: int, A: int) -> Tree:
    """An empty tree with room for ``nodes`` nodes and ``pool`` belief entries."""
    return Tree(node_q=np.zeros(nodes, np.int32), node_status=np.zeros(nodes, np.int8),
                node_N=np.zeros(nodes, np.int64), node_boff=np.zeros(nodes, np.int64),
                node_blen=np.zeros(nodes, np.int32), node_obs=np.zeros(nodes, np.int32),
                node_sib=np.zeros(nodes, np.int32), act_N=np.zeros(nodes * A, np.int64),
                act_V=np.zeros(nodes * A), act_child=np.zeros(nodes * A, np.int32),
                act_ok=np.zeros(nodes * A, np.uint8), act_R=np.zeros(nodes * A),
                act_n=np.zeros(nodes * A, np.int32), pool_idx=np.zeros(pool, np.int32),
                pool_p=np.zeros(pool), fill=np.zeros(3, np.int64))


_NODE_FIELDS = ("node_q", "node_status", "node_N", "node_boff", "node_blen", "node_obs",
                "node_sib")
_ACT_FIELDS = ("act_N", "act_V", "act_child", "act_ok", "act_R", "act_n")


def _grow(tree: Tree, A: int, nodes: int, pool: int) -> Tree:
    """A copy of ``tree`` with room for ``nodes`` nodes and ``pool`` belief entries."""
    new = _tree(nodes, pool, A)
    n_used, p_used = int(tree.fill[0]), int(tree.fill[1])
    for f in _NODE_FIELDS:
        getattr(new, f)[:n_used] = getattr(tree, f)[:n_used]
    for f in _ACT_FIELDS:
        getattr(new, f)[:n_used * A] = getattr(tree, f)[:n_used * A]
    new.pool_idx[:p_used] = tree.pool_idx[:p_used]
    new.pool_p[:p_used] = tree.pool_p[:p_used]
    new.fill[:] = tree.fill
    return new


# ---------------------------------------------------------------------------------------------
# The engine.

class MCTSEngine:
    """The search tree and its settings for one product belief MDP.

    ``reset(belief, q)`` starts a tree at a product state, ``search`` runs simulations and
    returns ``argmax_a V̂(root, a)``, ``advance`` moves the root after a real step (keeping the
    subtree when ``reuse`` is on).

    ``init`` is the node initialisation ⟨V̂_init, N_init⟩ of the paper: ``"none"``
    (Algorithm 1: a new node's actions start unvisited), ``"lookahead"`` (the built-in
    spec-guided prior, ``n_init`` pseudo-visits each), ``"lookahead2"`` (the same, with the
    two-step value at the root of each search), or a Python callable on
    ``(belief, q)`` returning the values and counts per action (``InitHook``), applied to
    every new node; a callable makes the search run one simulation per compiled call.

    ``backup_lambda`` is the weight of a simulation's sampled return in what each tree step
    passes up to the one above it: 1 is Algorithm 1's mean of returns; below 1 the rest is the
    best simulated mean of the actions at the step's node (MaxMCTS(λ)), so that the
    exploration of bad actions below a node does not hide what its best one is worth.

    ``shared``: an engine of the same model, labeling and DFA whose read-only arrays (model,
    labeling, DFA, heuristic) this one reads too (``parallel.ParallelEngine``'s trees); the
    tree, scratch arrays and generator stay this engine's own."""

    def __init__(self, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                 depth: int = 20, c: float = 1.0, rollout: str = "uniform", seed: int = 0,
                 greedy_eps: float = 0.25, capacity: int = 4096,
                 init: "str | InitHook" = "none", n_init: int = 2,
                 lookahead_eps: float = 0.0, lookahead_steps: int = EVERY_STEP,
                 backup_lambda: float = 1.0, shared: "MCTSEngine | None" = None) -> None:
        if rollout not in ROLLOUTS:
            raise ValueError(f"unknown rollout policy {rollout!r}; choose from {sorted(ROLLOUTS)}")
        if depth < 1:
            raise ValueError("depth (d_max) must be at least 1")
        if isinstance(init, str) and init not in INITS:
            raise ValueError(f"unknown node initialisation {init!r}; choose from {sorted(INITS)}")
        if n_init < 0:
            raise ValueError("n_init must be at least 0")
        if not 0.0 <= backup_lambda <= 1.0:
            raise ValueError(f"backup_lambda must be in [0, 1], not {backup_lambda!r}")
        self.backup_lambda = float(backup_lambda)
        self.init = init
        self.n_init = int(n_init)
        self._init_code = INITS[init] if isinstance(init, str) else 0
        self._hook = None if isinstance(init, str) else init
        self.model = model
        self.cl = labeling if isinstance(labeling, CompiledLabeling) \
            else compile_labeling(labeling, model.n_states)
        self.dfa = dfa
        self.depth = int(depth)
        self._dmax = self.depth      # the depth of the searches the root is for (reset)
        self.c = float(c)
        self.rollout = rollout
        self.greedy_eps = float(greedy_eps)
        self.lookahead_eps = float(lookahead_eps)
        # the kernels take one chance of a uniform step, that of the rollout policy in use
        self._eps = self.lookahead_eps if rollout == "lookahead" else self.greedy_eps
        self.lookahead_steps = int(lookahead_steps)
        if self.lookahead_steps == EVERY_STEP:     # as many as the posterior budget allows
            self.lookahead_steps = max(3, LOOKAHEAD_POSTERIORS
                                       // max(1, model.n_actions * model.n_obs))
        self.A = model.n_actions
        self.S = model.n_states
        self._model: ModelArrays
        self._lab: LabelArrays
        self._dfa: DFAArrays
        self._heur: HeurArrays
        if shared is not None:
            self._model, self._lab = shared._model, shared._lab
            self._dfa, self._heur = shared._dfa, shared._heur
        else:
            self._model = model_arrays(model)
            self._lab = labeling_arrays(self.cl, self.A)
            self._dfa = dfa_arrays(dfa)
            self._heur = heur_arrays(self.cl, dfa, model)
        okey = 1
        if not self._model.dense_o and self._model.O_ptr.size:
            okey = self.S * int(np.diff(self._model.O_ptr, axis=1).max())
        self._scr = _scratch(self.S, self.A, self.cl, model.n_obs, okey)
        self._path = np.zeros(self.depth + 2, np.int64)
        self._cdf = np.zeros(self.S)
        self._rng = seed_state(seed)
        self._cap_nodes = max(int(capacity), 16)
        self._cap_pool = 2 * self.S + 16 * self._cap_nodes
        self._tree = _tree(self._cap_nodes, self._cap_pool, self.A)
        self.total_sims = 0
        self.last_sims = 0
        self.last_wins = 0       # simulations of the last search that reached acceptance

    # -- the tree ----------------------------------------------------------------------------
    def reset(self, belief: SparseBelief, q: int, dmax: int | None = None) -> None:
        """A fresh tree whose root is the product state ``(belief, q)``, for searches of depth
        ``dmax`` (default ``depth``: the root's prior counts the steps the search has)."""
        self._dmax = self._depth_for(dmax)
        n = belief.support_size
        if self._cap_pool < n + self.S:
            self._cap_pool = 2 * (n + self.S)
            self._tree = _tree(self._cap_nodes, self._cap_pool, self.A)
        self._tree.pool_idx[:n] = belief.idx
        self._tree.pool_p[:n] = belief.p
        _new_root(int(q), n, self._init_code, self.n_init, self._dmax, self._model, self._lab,
                  self._dfa, self._heur, self._scr, self._tree)
        if self._hook is not None:
            self._apply_hook(0)

    def node_belief(self, node: int = 0) -> SparseBelief:
        """The belief at a tree node (a copy; node 0 is the root)."""
        t = self._tree
        off, n = int(t.node_boff[node]), int(t.node_blen[node])
        return SparseBelief(t.pool_idx[off:off + n].astype(np.int64), t.pool_p[off:off + n].copy())

    def _depth_for(self, dmax: int | None) -> int:
        return self.depth if dmax is None else max(1, min(int(dmax), self.depth))

    def advance(self, a: int, o: int, belief: SparseBelief, q: int, reuse: bool,
                dmax: int | None = None) -> bool:
        """Move the root to the real successor ``(belief, q)`` reached by ``(a, o)``.

        With ``reuse`` the subtree under the matching child is kept (when it exists and its DFA
        state agrees); otherwise, or when it does not, the tree starts afresh. Returns whether
        the subtree was kept."""
        if reuse:
            child = self._find_child(0, a, o)
            if child >= 0 and int(self._tree.node_q[child]) == int(q):
                out = _tree(self._cap_nodes, self._cap_pool, self.A)
                queue = np.zeros(int(self._tree.fill[0]), np.int64)
                _reroot(child, self.A, self._tree, out, queue)
                self._tree = out
                self._dmax = self._depth_for(dmax)
                return True
        self.reset(belief, q, dmax)
        return False

    def _find_child(self, node: int, a: int, o: int) -> int:
        t = self._tree
        v = int(t.act_child[node * self.A + a])
        while v >= 0 and int(t.node_obs[v]) != o:
            v = int(t.node_sib[v])
        return v

    # -- search ------------------------------------------------------------------------------
    def _apply_hook(self, node: int) -> None:
        """Initialise ``node``'s allowed actions from the Python hook."""
        t = self._tree
        if int(t.node_status[node]) != ST_RUNNING:
            return
        assert self._hook is not None
        got = self._hook(self.node_belief(node), int(t.node_q[node]))
        if got is None:
            return
        vals = np.asarray(got[0], dtype=np.float64).reshape(-1)
        cnts = np.asarray(got[1], dtype=np.int64).reshape(-1)
        if vals.shape != (self.A,) or cnts.shape != (self.A,) or (cnts < 0).any():
            raise ValueError(f"the node initialisation must return {self.A} values and "
                             f"{self.A} non-negative counts")
        k = slice(node * self.A, (node + 1) * self.A)
        ok = t.act_ok[k] == 1
        t.act_V[k][ok] = vals[ok]
        t.act_N[k][ok] = cnts[ok]
        t.node_N[node] += int(cnts[ok].sum())

    def prior_counts(self) -> np.ndarray:
        """The pseudo-visits the root's actions started with (0 without a prior): ``act_N``
        counts them beside the simulations, ``act_n`` the simulations alone, so the difference
        holds for a built-in prior, a hook, and a root kept by ``advance(reuse=True)`` alike."""
        k = slice(0, self.A)
        return (self._tree.act_N[k] - self._tree.act_n[k]).astype(np.int64)

    def real_visits(self) -> np.ndarray:
        """The simulations through each root action (a prior's pseudo-visits left out)."""
        return self._tree.act_n[:self.A].astype(np.int64)

    def search(self, sims: int | None = 2000, time_budget: float | None = None,
               dmax: int | None = None) -> int:
        """Run ``sims`` simulations (or as many as fit in ``time_budget`` seconds) and return
        the chosen root action. ``dmax`` (at most ``depth``) limits this search's depth, e.g.
        to the steps left before a horizon. Bit-for-bit reproducible for a simulation count; a
        time budget makes the count, hence the run, depend on the machine."""
        if sims is None and time_budget is None:
            raise ValueError("give a number of simulations or a time budget")
        dm = self._depth_for(dmax)
        room = sims if sims is not None else MAX_TREE_NODES // 2
        if self.n_nodes > 1 and self.n_nodes + room > MAX_TREE_NODES:
            # A subtree kept by advance(reuse=True) must not carry the tree past its limit
            # (check_limits holds sims + 1 to it), nor leave a time budget less than half of
            # it to fill: the search starts afresh instead.
            self.reset(self.node_belief(0), int(self._tree.node_q[0]), dm)
        self._dmax = dm
        done = 0
        wins0 = int(self._tree.fill[2])
        t0 = time.perf_counter()
        while True:
            if time_budget is not None:
                spent = time.perf_counter() - t0
                if spent >= time_budget:
                    break
                # The first chunk is small (a search whose simulations cost more must not
                # overrun the budget: with 256, the lookahead overran the old search's by
                # 2-4x); later ones fill half the time left at the rate measured so far. Fixed
                # chunks of 32 spent two thirds of a cheap search's budget entering the kernel
                # (~0.1 ms per call for its bundles: diagnose ran 720 simulations in 3 ms, and
                # 2,000 in 2.5 ms at a fixed count).
                want = 32 if done == 0 else max(32, int(0.5 * (time_budget - spent)
                                                        * done / spent))
                if sims is not None:
                    want = min(want, sims - done)
                # A time budget alone must not grow the tree without bound: stop at the cap.
                want = min(want, MAX_TREE_NODES - 1 - self.n_nodes)
            else:
                assert sims is not None     # one of the two is given: checked above
                want = sims - done
            if want <= 0:
                break
            if self._hook is not None:
                want = 1    # the new node must get its prior before the next simulation
            n0 = int(self._tree.fill[0])
            ran = _search(want, dm, self.c, self.backup_lambda, ROLLOUTS[self.rollout], self._eps,
                          self.lookahead_steps, self._init_code, self.n_init, self._model,
                          self._lab, self._dfa, self._heur, self._scr, self._tree, self._path,
                          self._cdf, _SQLOG, _RSQ, self._rng)
            done += ran
            if self._hook is not None:
                for node in range(n0, int(self._tree.fill[0])):
                    self._apply_hook(node)
            if ran < want:
                if self.root_status != ST_RUNNING:
                    break
                self._make_room()
        self.last_sims = done
        self.last_wins = int(self._tree.fill[2]) - wins0
        self.total_sims += done
        return self.best_action()

    def _make_room(self) -> None:
        n_used, p_used = int(self._tree.fill[0]), int(self._tree.fill[1])
        nodes, pool = self._cap_nodes, self._cap_pool
        if n_used + 1 > nodes:
            nodes *= 2
        if p_used + self.S > pool:
            pool = max(2 * pool, p_used + 2 * self.S)
        self._tree = _grow(self._tree, self.A, nodes, pool)
        self._cap_nodes, self._cap_pool = nodes, pool

    def rollout_mean(self, belief: SparseBelief, q: int, state: int, steps: int,
                     n: int = 1000) -> float:
        """Mean return of ``n`` rollouts of at most ``steps`` actions from ``(belief, q)`` with
        hidden state ``state`` (draws from the engine's generator)."""
        tot = _rollouts(int(n), int(state), belief.idx.astype(np.int32), belief.p.copy(),
                        belief.support_size, int(q), int(steps), ROLLOUTS[self.rollout],
                        self._eps, self.lookahead_steps, self._model, self._lab, self._dfa,
                        self._heur,
                        self._scr, self._rng)
        return float(tot) / n

    def lookahead(self, belief: SparseBelief, q: int, steps: int = 1,
                  dmax: int | None = None) -> np.ndarray:
        """The built-in prior at ``(belief, q)`` for a search of depth ``dmax`` (default
        ``depth``): per action the expected spec-guided value one
        step ahead (-1 for an action not allowed); with ``steps=2`` the two-step value that
        ``init="lookahead2"`` gives a root (1 at acceptance after the action, 0 at the trap,
        else the best one-step value of the posterior's allowed actions)."""
        if steps not in (1, 2):
            raise ValueError(f"lookahead steps must be 1 or 2, not {steps!r}")
        idx = belief.idx.astype(np.int32)
        left = self._depth_for(dmax) - 1
        if self._model.has_avail:
            _allowed(idx, 0, belief.support_size, self._model.avail, True, self._scr.ok)
        if steps == 2:
            return _lookahead2(idx, belief.p.copy(), np.int64(0), belief.support_size, int(q),
                               self._model, self._lab, self._dfa, self._heur, self._scr,
                               np.empty(self.A), left)
        return _lookahead(idx, belief.p.copy(), 0, belief.support_size, 1.0, int(q),
                          self._model, self._lab, self._dfa, self._heur, self._scr,
                          left).copy()

    # -- results -----------------------------------------------------------------------------
    @property
    def root_status(self) -> int:
        """The root's ``ST_*`` code."""
        return int(self._tree.node_status[0])

    @property
    def n_nodes(self) -> int:
        """Nodes in the tree (one per simulation that expanded, plus the root)."""
        return int(self._tree.fill[0])

    @property
    def capacity(self) -> int:
        """Nodes the tree's arrays hold before they grow (by doubling)."""
        return int(self._cap_nodes)

    @property
    def tree_nbytes(self) -> int:
        """Bytes held by the tree's arrays (nodes, children, belief pool)."""
        return int(sum(a.nbytes for a in self._tree))

    def action_counts(self) -> np.ndarray:
        """``N(root, a)`` per action."""
        return self._tree.act_N[:self.A].copy()

    def action_values(self) -> np.ndarray:
        """``V̂(root, a)`` per action (nan for actions never tried or not allowed)."""
        n = self._tree.act_N[:self.A]
        v = self._tree.act_V[:self.A].copy()
        v[(n == 0) | (self._tree.act_ok[:self.A] == 0)] = np.nan
        return v

    def best_action(self) -> int:
        """``argmax_a V̂(root, a)`` over tried actions; ties go to more visits, then lower index
        (with a built-in prior, first to the larger one-step lookahead: ``tie_values``).
        An action known only from its prior's pseudo-visits counts as untried.

        Before any simulation: the first allowed action (-1 if none)."""
        return self._best(self.real_visits(), self._tree.act_V[:self.A],
                          self._tree.act_ok[:self.A] == 1, self.tie_values)

    def tie_values(self) -> np.ndarray | None:
        """The spec-guided search's tie-break at the root: its one-step lookahead per action
        (None for Algorithm 1, a Python hook, or a root that has stopped). Estimates tie
        exactly when every simulation through the actions accepted; the search can no longer
        tell them apart (on the drone, once the target is located, every move still lands
        within the depth), and taking the lower index left the drone hovering next to the
        landing corner until the horizon came close: 89 steps per run against 18. The
        lookahead says which one makes progress now (it reads 1 for the step that lands)."""
        t = self._tree
        if self._init_code < 1 or int(t.node_status[0]) != ST_RUNNING:
            return None
        boff, n = int(t.node_boff[0]), int(t.node_blen[0])
        if self._model.has_avail:
            _allowed(t.pool_idx, boff, n, self._model.avail, True, self._scr.ok)
        return _lookahead(t.pool_idx, t.pool_p, boff, n, 1.0, int(t.node_q[0]), self._model,
                          self._lab, self._dfa, self._heur, self._scr, self._dmax - 1).copy()

    @staticmethod
    def _best(n: np.ndarray, v: np.ndarray, ok: np.ndarray,
              tie: Callable[[], np.ndarray | None] | None = None) -> int:
        """``best_action``'s rule on a root's real visits ``n``, values ``v``, allowed ``ok``;
        ``tie`` gives the values that break an exact tie of the best estimates (computed only
        when there is one)."""
        tried = [a for a in range(len(n)) if ok[a] and n[a] > 0]
        tv = None
        if tie is not None and tried:
            top = max(float(v[a]) for a in tried)
            if sum(float(v[a]) == top for a in tried) > 1:
                tv = tie()
        best, key = -1, None
        for a in range(len(n)):
            if not ok[a]:
                continue
            t = float(tv[a]) if tv is not None else 0.0
            k = (1, float(v[a]), t, int(n[a])) if n[a] > 0 else (0, 0.0, 0.0, 0)
            if key is None or k > key:
                best, key = a, k
        return best

    @property
    def root_value(self) -> float:
        """The estimate of the chosen action, ``max_a V̂(root, a)`` (0 before any search)."""
        a = self.best_action()
        if a < 0 or int(self._tree.act_n[a]) <= 0:
            return 0.0
        return float(self._tree.act_V[a])

    def root_stats(self) -> dict:
        """The root after the last search: per action its real visits (pseudo-visits of a
        prior left out) and value estimate (None where never tried or not allowed), the
        root value, the simulations and how many of them reached acceptance."""
        return self._stats(self.real_visits(), self._tree.act_V[:self.A],
                           self._tree.act_ok[:self.A] == 1, self.root_value, self.last_sims,
                           self.last_wins)

    @staticmethod
    def _stats(n: np.ndarray, v: np.ndarray, ok: np.ndarray, value: float, sims: int,
               wins: int) -> dict:
        """``root_stats`` from a root's real visits, values and allowed actions."""
        return {"visits": [int(x) if o else 0 for x, o in zip(n, ok)],
                "values": [float(x) if o and k > 0 else None for x, o, k in zip(v, ok, n)],
                "value": value, "sims": int(sims), "accepting_sims": int(wins)}


# ---------------------------------------------------------------------------------------------
# Hooks for tests: the compiled belief update and labels on a SparseBelief.

def compiled_update(model: Model, b: SparseBelief, a: int, o: int,
                    arrays: ModelArrays | None = None) -> SparseBelief | None:
    """The engine's own posterior, support ascending (None for an impossible observation)."""
    if arrays is None:
        arrays = model_arrays(model)
    S = model.n_states
    acc = np.zeros(S)
    didx, dp = np.zeros(S, np.int32), np.zeros(S)
    n = _bupdate(b.idx.astype(np.int32), b.p, 0, b.support_size, a, o, arrays, acc, didx, dp, 0)
    if n == 0:
        return None
    order = np.argsort(didx[:n])
    return SparseBelief(didx[:n][order].astype(np.int64), dp[:n][order].copy())


def compiled_letter(cl: CompiledLabeling, b: SparseBelief) -> int:
    """The engine's letter of ``b``."""
    return int(_letter(b.idx.astype(np.int32), b.p, 0, b.support_size, 0, cl.n_states - 1,
                       1.0, 0.0, 0.0, False, labeling_arrays(cl), _scratch(cl.n_states, 1, cl, 1)))
