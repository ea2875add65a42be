"""Exact belief updates and belief labels: hand cases, dense references, the compiled engine."""
from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drone_fixture import dense_model, drone, drone_dfa, obs_column, tiger
from sciltl.core.labels import ExtremeAtom, Labeling, LinearAtom, holds
from sciltl.core.ltl import And, Eventually, Not, Prop, Until
from sciltl.core.model import Model, obs_from_dense
from sciltl.errors import SciltlError
from sciltl.runtime.belief import (SparseBelief, _segment_sums, initial_belief,
                                   observation_probs, predict, successors, update)
from sciltl.runtime.labeling_eval import (atom_values, batch_atom_values, batch_letters,
                                          compile_labeling, flatten_prop, letter, run_programs)
from sciltl.runtime.mcts import engine as mcts
from sciltl.runtime.product import ACCEPTED, RUNNING, VIOLATED, dfa_distance, initial_state, step
from sciltl.testing.dense import atom_values_dense, dense_O, letter_dense, update_dense
from sciltl.testing.semantics import eval_finite


# -- hand-computed cases ------------------------------------------------------------------------

def test_tiger_listen_hear_left_gives_085():
    m = tiger()
    b = update(m, initial_belief(m), "listen", "hear-left")
    assert b.to_dense(2) == pytest.approx([0.85, 0.15], abs=1e-15)
    b2 = update(m, b, "listen", "hear-left")
    assert b2.prob(0) == pytest.approx(0.85 ** 2 / (0.85 ** 2 + 0.15 ** 2), abs=1e-15)
    b3 = update(m, b, "listen", "hear-right")
    assert b3.to_dense(2) == pytest.approx([0.5, 0.5], abs=1e-15)
    assert observation_probs(m, b, "listen") == pytest.approx([0.745, 0.255], abs=1e-15)


def test_drone_first_step_by_hand():
    """From (0,0), move E: the drone is at (1,0); the 12 non-corner targets move to a uniform
    4-neighbour. P(None) and the posterior over the cells out of the 3×3 view are hand-checked."""
    N = 4
    m, lab, _ = drone(N)
    b0 = initial_belief(m)
    assert b0.support_size == 12
    pred = predict(m, b0, m.actions.index("E"))
    assert pred.p.sum() == pytest.approx(1.0)
    # Target mass per cell after one move, computed straight from the grid.
    cells = [(x, y) for x in range(N) for y in range(N)]
    corners = {(0, 0), (0, 3), (3, 0), (3, 3)}
    mass = {c: 0.0 for c in cells}
    for (x, y) in cells:
        if (x, y) in corners:
            continue
        nb = [(x + dx, y + dy) for dx, dy in ((0, 1), (0, -1), (1, 0), (-1, 0))
              if 0 <= x + dx < N and 0 <= y + dy < N]
        for c in nb:
            mass[c] += 1 / 12 / len(nb)
    in_view = {(x, y) for x in (0, 1, 2) for y in (0, 1)}   # 3×3 around (1,0), on the grid
    p_none = sum(v for c, v in mass.items() if c not in in_view)
    probs = observation_probs(m, b0, "E")
    assert probs[4] == pytest.approx(p_none, abs=1e-12)
    post = update(m, b0, "E", "None")
    for (x, y), v in mass.items():
        s = (1 * N + 0) * N * N + x * N + y
        want = 0.0 if (x, y) in in_view else v / p_none
        assert post.prob(s) == pytest.approx(want, abs=1e-12)


def test_impossible_observation_is_named():
    m = tiger(accuracy=1.0)
    b = update(m, initial_belief(m), "listen", "hear-left")
    with pytest.raises(SciltlError, match="hear-right"):
        update(m, b, "listen", "hear-right")
    with pytest.raises(SciltlError, match="hear-right"):
        update_dense(m, b.to_dense(2), 0, 1)
    with pytest.raises(SciltlError, match="unknown observation 'roar'"):
        update(m, b, "listen", "roar")
    assert mcts.compiled_update(m, b, 0, 1) is None


def test_drone_model_rows_are_distributions():
    for stays, view in itertools.product((False, True), ("3x3", "plus")):
        m = drone(4, stays, view)[0]
        for a in range(m.n_actions):
            sums = np.add.reduceat(m.T_probs[a], m.T_indptr[a][:-1])
            assert np.allclose(sums, 1.0)
        assert np.allclose(dense_O(m).sum(axis=2), 1.0)
        assert m.init.sum() == pytest.approx(1.0)


# -- the hand DFA of the paper objective ----------------------------------------------------------

def test_hand_dfa_matches_ltlf_semantics():
    loc, lan = Prop("located"), Prop("landed")
    phi = And(And(Eventually(loc), Eventually(lan)), Until(Not(lan), loc))
    d = drone_dfa()
    names = ("located", "landed")
    for n in range(1, 7):
        for trace in itertools.product(range(4), repeat=n):
            q = d.init
            for m_ in trace:
                q = d.delta[q, m_]
            letters = [frozenset(names[i] for i in range(2) if m_ >> i & 1) for m_ in trace]
            assert bool(d.accepting[q]) == eval_finite(phi, letters), trace
    assert list(dfa_distance(d)) == [1, 1, 0, 5]   # q0 accepts at once on {located, landed}


# -- random models against the dense reference -----------------------------------------------------

@st.composite
def models_and_beliefs(draw):
    S = draw(st.integers(1, 9))
    A = draw(st.integers(1, 3))
    Z = draw(st.integers(1, 4))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    T = rng.random((A, S, S)) * (rng.random((A, S, S)) < 0.4)
    for a in range(A):
        for s in range(S):
            if T[a, s].sum() == 0:
                T[a, s, rng.integers(S)] = 1.0
    T /= T.sum(axis=2, keepdims=True)
    obs = rng.random((A, S, Z)) * (rng.random((A, S, Z)) < 0.6)
    for a in range(A):
        for s in range(S):
            if obs[a, s].sum() == 0:
                obs[a, s, rng.integers(Z)] = 1.0
    obs /= obs.sum(axis=2, keepdims=True)
    b = rng.random(S) * (rng.random(S) < 0.6)
    if b.sum() == 0:
        b[rng.integers(S)] = 1.0
    b /= b.sum()
    return dense_model(T, obs, b), b


@settings(max_examples=150, deadline=None)
@given(models_and_beliefs())
def test_sparse_and_compiled_updates_match_dense(mb):
    m, b = mb
    sb = SparseBelief.from_dense(b)
    S = m.n_states
    arrays = mcts.model_arrays(m)
    for a in range(m.n_actions):
        probs = observation_probs(m, sb, a)
        assert probs.sum() == pytest.approx(1.0)
        for o in range(m.n_obs):
            comp = mcts.compiled_update(m, sb, a, o, arrays)
            if probs[o] == 0.0:
                with pytest.raises(SciltlError):
                    update(m, sb, a, o)
                assert comp is None
                continue
            ref = update_dense(m, b, a, o)
            got = update(m, sb, a, o)
            assert np.all(got.p > 0) and np.all(np.diff(got.idx) > 0)
            assert np.allclose(got.to_dense(S), ref, atol=1e-12, rtol=0)
            assert np.allclose(comp.to_dense(S), ref, atol=1e-12, rtol=0)
            assert set(got.idx) == set(np.flatnonzero(ref > 0))


OPS = (">", ">=", "<", "<=")


@st.composite
def labelings_and_beliefs(draw):
    S = draw(st.integers(1, 10))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    atoms = []
    for _ in range(draw(st.integers(1, 5))):
        idx = rng.choice(S, size=rng.integers(0, S + 1), replace=False).astype(np.int64)
        if draw(st.booleans()):
            atoms.append(LinearAtom(idx, rng.normal(size=idx.size).round(2),
                                    OPS[rng.integers(4)], round(float(rng.normal()), 2)))
        else:
            if idx.size == 0:
                idx = np.array([rng.integers(S)], dtype=np.int64)
            atoms.append(ExtremeAtom(("max", "min")[rng.integers(2)], idx, OPS[rng.integers(4)],
                                     float(rng.choice([0.0, 0.1, 0.3, 0.5, 0.9, 1.0]))))

    def expr(depth):
        r = rng.integers(6 if depth < 3 else 2)
        if r == 0:
            return ("const", bool(rng.integers(2)))
        if r in (1, 2):
            return ("atom", int(rng.integers(len(atoms))))
        if r == 3:
            return ("not", expr(depth + 1))
        kids = tuple(expr(depth + 1) for _ in range(rng.integers(0, 4)))
        return ("and" if r == 4 else "or", kids)

    props = [expr(0) for _ in range(draw(st.integers(1, 3)))]
    b = rng.random(S) * (rng.random(S) < 0.5)
    if b.sum() == 0:
        b[rng.integers(S)] = 1.0
    b /= b.sum()
    if draw(st.booleans()):    # sometimes a point mass: values exactly at 0 and 1
        b = np.zeros(S)
        b[rng.integers(S)] = 1.0
    return Labeling(atoms, props, [f"p{i}" for i in range(len(props))]), b


@settings(max_examples=200, deadline=None)
@given(labelings_and_beliefs())
def test_labels_match_dense_reference(lb):
    lab, b = lb
    S = b.size
    cl = compile_labeling(lab, S)
    sb = SparseBelief.from_dense(b)
    assert np.allclose(atom_values(cl, sb), atom_values_dense(lab, b), atol=1e-12)
    ref = letter_dense(lab, b)
    assert letter(cl, sb) == ref
    assert mcts.compiled_letter(cl, sb) == ref


def test_extreme_atoms_see_the_zeros_outside_the_support():
    S = 4
    b = np.array([0.6, 0.4, 0.0, 0.0])
    sb = SparseBelief.from_dense(b)
    atoms = [ExtremeAtom("min", np.array([0, 2]), ">", 0.1),     # b[2] = 0: false
             ExtremeAtom("min", np.array([0, 1]), ">", 0.1),     # true
             ExtremeAtom("max", np.array([2, 3]), "<", 0.1),     # both 0: true
             ExtremeAtom("max", np.arange(S), ">", 0.5),         # ‖b‖∞ = 0.6: true
             ExtremeAtom("max", np.arange(S), "<", 0.5)]         # false
    lab = Labeling(atoms, [("atom", i) for i in range(5)], [f"p{i}" for i in range(5)])
    cl = compile_labeling(lab, S)
    want = 0b01110
    assert letter(cl, sb) == want == letter_dense(lab, b) == mcts.compiled_letter(cl, sb)


def test_tolerance_rule_for_landed():
    """``P(drone == (3,3)) >= 1`` holds when rounding leaves the mass a hair below 1."""
    lab = Labeling([LinearAtom(np.array([0, 1]), np.ones(2), ">=", 1.0),
                    LinearAtom(np.array([0, 1]), np.ones(2), ">", 1.0)],
                   [("atom", 0), ("atom", 1)], ["landed", "strict"])
    b = np.array([0.5, 0.5 - 1e-12, 1e-12])
    cl = compile_labeling(lab, 3)
    sb = SparseBelief.from_dense(b)
    assert letter(cl, sb) == 0b01 == mcts.compiled_letter(cl, sb)


def test_flatten_prop_postfix():
    e = ("or", (("atom", 0), ("not", ("atom", 1)), ("and", ())))
    ops, args = flatten_prop(e)
    assert ops == [0, 0, 2, 1, 4] and args == [0, 1, 0, 1, 3]
    lab = Labeling([LinearAtom(np.array([0]), np.ones(1), ">", 2.0)] * 2, [e], ["p"])
    cl = compile_labeling(lab, 1)
    assert run_programs(cl, np.array([False, True])).tolist() == [True]


def test_product_initial_and_step_on_drone():
    m, lab, d = drone(4)
    cl = compile_labeling(lab, m.n_states)
    x = initial_state(m, cl, d)
    assert (x.q, x.status, x.letter) == (0, "running", 0)
    y = step(m, cl, d, x, "E", "None")
    assert y.status == "running" and y.belief.support_size < 12


def test_product_statuses_are_the_run_vocabulary():
    """Landing before locating is the trap: the product says ``violated``."""
    m, lab, d = drone(4)
    cl = compile_labeling(lab, m.n_states)
    x = initial_state(m, cl, d)
    assert x.status == RUNNING
    assert step(m, cl, d, x, "E", "None").status == RUNNING
    from sciltl.runtime.product import status_of
    assert status_of(d, d.trap) == VIOLATED == "violated"
    assert status_of(d, int(np.flatnonzero(d.accepting)[0])) == ACCEPTED
    with pytest.raises(ValueError, match="already stopped"):
        step(m, cl, d, replace(x, status=VIOLATED), "E", "None")


# -- one tolerance rule ---------------------------------------------------------------------------

def test_holds_on_arrays_is_holds_on_each_number():
    eps = 1e-9
    values = np.array([0.5 - 2e-9, 0.5 - 1e-9, 0.5 - 5e-10, 0.5, 0.5 + 5e-10, 0.5 + 1e-9,
                       0.5 + 2e-9, -np.inf, np.inf])
    for op in OPS:
        got = holds(op, values, 0.5, eps)
        assert got.dtype == bool and got.shape == values.shape
        assert got.tolist() == [holds(op, float(v), 0.5, eps) for v in values], op
        assert isinstance(holds(op, 0.5, 0.5, eps), bool)
    # Non-strict comparisons get eps of slack, strict ones need eps of margin.
    assert holds(">=", 1 - 5e-10, 1.0) and not holds(">", 1 + 5e-10, 1.0)
    assert holds("<=", 1 + 5e-10, 1.0) and not holds("<", 1 - 5e-10, 1.0)
    for bad in ("==", "=>", ""):
        with pytest.raises(ValueError, match="unknown comparison"):
            holds(bad, values, 0.5)
        with pytest.raises(ValueError, match="unknown comparison"):
            holds(bad, 0.5, 0.5)


@settings(max_examples=100, deadline=None)
@given(labelings_and_beliefs(), st.integers(0, 2 ** 32 - 1))
def test_a_belief_labels_alike_alone_and_in_a_batch(lb, seed):
    """``letter`` is ``batch_letters`` for a batch of one: atom values equal to the last bit
    whatever else is in the batch."""
    lab, b = lb
    S = b.size
    cl = compile_labeling(lab, S)
    rng = np.random.default_rng(seed)
    beliefs = [SparseBelief.from_dense(b)]
    for _ in range(int(rng.integers(1, 6))):
        x = rng.random(S) * (rng.random(S) < 0.6)
        if x.sum() == 0:
            x[rng.integers(S)] = 1.0
        beliefs.insert(int(rng.integers(len(beliefs) + 1)), SparseBelief.from_dense(x / x.sum()))
    ptr = np.cumsum([0] + [x.support_size for x in beliefs])
    idx = np.concatenate([x.idx for x in beliefs])
    p = np.concatenate([x.p for x in beliefs])
    vals = batch_atom_values(cl, ptr, idx, p)
    for k, x in enumerate(beliefs):
        assert np.array_equal(vals[k], atom_values(cl, x))
    assert batch_letters(cl, ptr, idx, p).tolist() == [letter(cl, x) for x in beliefs]


# -- one belief update, and what it must stay bit for bit ----------------------------------------

def _update_before_the_refactor(model: Model, b: SparseBelief, a: int, o: int):
    """``belief.update`` as it was written before the batched ``successors`` (predict, joint,
    ``np.sum`` normalisation): the closed-loop runs and the compiled MCTS copy were pinned to
    these bits, so the one implementation must give exactly them."""
    indptr = model.T_indptr[a]
    starts = indptr[b.idx]
    lens = indptr[b.idx + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return None
    offs = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(total)
    succ = model.T_indices[a][offs].astype(np.int64)
    w = np.repeat(b.p, lens) * model.T_probs[a][offs]
    uniq, inv = np.unique(succ, return_inverse=True)
    mass = np.bincount(inv, weights=w, minlength=uniq.size)
    keep = mass > 0.0
    pidx, pp = uniq[keep], mass[keep]
    joint = pp * obs_column(model, a, o)[pidx]
    norm = float(joint.sum())
    if not norm > 0.0:
        return None
    keep = joint > 0.0
    return SparseBelief(pidx[keep], joint[keep] / norm)


def _sparse_model(rng, S: int, A: int, Z: int, fanout: int) -> Model:
    """A random model with ``fanout`` successors per state: large supports, cheap to build."""
    indptr = np.tile(np.arange(0, S * fanout + 1, fanout, dtype=np.int64), (A, 1))
    idx = [rng.integers(0, S, size=S * fanout).astype(np.int32) for _ in range(A)]
    probs = []
    for _ in range(A):
        w = rng.random((S, fanout)) ** 3
        probs.append((w / w.sum(axis=1, keepdims=True)).ravel())
    obs = rng.random((A, S, Z)) * (rng.random((A, S, Z)) < 0.5)
    obs[:, :, 0] += 1e-3
    obs /= obs.sum(axis=2, keepdims=True)
    init = np.zeros(S)
    init[0] = 1.0
    return Model("sparse", ("s",), (tuple(range(S)),), np.arange(S, dtype=np.int32)[:, None],
                 tuple(f"a{i}" for i in range(A)), tuple(f"o{i}" for i in range(Z)), indptr,
                 idx, probs, **obs_from_dense(obs), init=init)


def test_update_is_bit_for_bit_what_it_was():
    """Random models up to 20,000 states and beliefs up to 5,000 states, and long drone
    histories: ``update`` (through ``successors``) gives exactly the old bits."""
    rng = np.random.default_rng(11)
    cases = []
    for S, n, fan in ((8, 5, 3), (60, 40, 4), (500, 300, 6), (5000, 2000, 4), (20000, 5000, 3)):
        m = _sparse_model(rng, S, 2, 4, fan)
        for _ in range(3):
            sup = np.sort(rng.choice(S, size=n, replace=False))
            p = rng.random(n) ** 4
            cases.append((m, SparseBelief(sup.astype(np.int64), p / p.sum())))
    m, _, _ = drone(4)
    b = initial_belief(m)
    for _ in range(40):
        cases.append((m, b))
        a = int(rng.integers(m.n_actions))
        probs = observation_probs(m, b, a)
        b = update(m, b, a, int(rng.choice(m.n_obs, p=probs / probs.sum())))
    n = 0
    for m, b in cases:
        for a in range(m.n_actions):
            for o in range(m.n_obs):
                want = _update_before_the_refactor(m, b, a, o)
                if want is None:
                    with pytest.raises(SciltlError):
                        update(m, b, a, o)
                    continue
                got = update(m, b, a, o)
                assert np.array_equal(got.idx, want.idx) and np.array_equal(got.p, want.p)
                n += 1
    assert n > 300


@settings(max_examples=100, deadline=None)
@given(models_and_beliefs())
def test_update_is_bit_for_bit_what_it_was_on_random_models(mb):
    m, b = mb
    sb = SparseBelief.from_dense(b)
    for a in range(m.n_actions):
        for o in range(m.n_obs):
            want = _update_before_the_refactor(m, sb, a, o)
            if want is not None:
                got = update(m, sb, a, o)
                assert np.array_equal(got.idx, want.idx) and np.array_equal(got.p, want.p)


def test_a_batch_of_beliefs_updates_like_each_alone():
    """``successors`` over many beliefs: every child is ``update`` of its parent to the last
    bit, the probabilities are those of ``observation_probs``, zero-probability children
    are left out."""
    rng = np.random.default_rng(5)
    m = _sparse_model(rng, 3000, 2, 5, 4)
    beliefs = []
    for n in (1, 3, 9, 50, 400, 1500):
        sup = np.sort(rng.choice(m.n_states, size=n, replace=False)).astype(np.int64)
        p = rng.random(n)
        beliefs.append(SparseBelief(sup, p / p.sum()))
    ptr = np.cumsum([0] + [b.support_size for b in beliefs])
    idx = np.concatenate([b.idx for b in beliefs])
    p = np.concatenate([b.p for b in beliefs])
    for a in range(m.n_actions):
        ch = successors(m, ptr, idx, p, a)
        assert np.all(np.diff(ch.parent * m.n_obs + ch.obs) > 0)   # by belief, then observation
        for k in range(len(ch)):
            b = beliefs[int(ch.parent[k])]
            want = update(m, b, a, int(ch.obs[k]))
            lo, hi = ch.ptr[k], ch.ptr[k + 1]
            assert np.array_equal(ch.idx[lo:hi], want.idx) and np.array_equal(ch.p[lo:hi], want.p)
            assert ch.prob[k] == observation_probs(m, b, a)[ch.obs[k]] > 0
        got = {(int(k), int(o)) for k, o in zip(ch.parent, ch.obs)}
        for k, b in enumerate(beliefs):
            probs = observation_probs(m, b, a)
            assert {o for kk, o in got if kk == k} == set(np.flatnonzero(probs > 0).tolist())


def test_segment_sums_are_np_sum_bit_for_bit():
    """What ``successors`` relies on to normalise like ``np.sum`` (``np.add.reduceat`` alone
    starts from a segment's first element and can differ in the last bit)."""
    rng = np.random.default_rng(2)
    for trial in range(300):
        lens = rng.integers(1, (3, 20, 300, 5000, 40000)[trial % 5], size=rng.integers(1, 12))
        x = rng.random((2, int(lens.sum()))) ** rng.integers(1, 6)
        x[rng.random(x.shape) < 0.3] = 0.0
        first = np.concatenate([[0], np.cumsum(lens)[:-1]])
        got = _segment_sums(x, first)
        for k in range(lens.size):
            for row in range(2):
                seg = np.ascontiguousarray(x[row, first[k]:first[k] + lens[k]])
                assert got[row, k] == seg.sum()
