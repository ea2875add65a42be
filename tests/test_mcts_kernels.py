"""The MCTS engine's compiled kernels against their Python references.

numba cannot call the reference implementations, so ``sciltl.runtime.mcts.kernels`` keeps
compiled copies: ``_holds`` of ``sciltl.core.labels.holds`` (the tolerance rule, SEMANTICS §4),
``_update``/``_bupdate`` of ``sciltl.runtime.belief.update`` and ``_letter`` of
``sciltl.runtime.labeling_eval.letter``. These tests hold each copy to its reference on the
beliefs a run really reaches (the drone of ``examples/drone.sciltl`` through the real pipeline,
other examples, the test fixtures), bit for bit where the copy promises it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drone_fixture import dense_model, drone_model, obs_column, tiger
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.core.labels import DEFAULT_EPS, holds
from sciltl.core.model import Model
from sciltl.runtime.belief import SparseBelief, allowed_actions, initial_belief, predict, update
from sciltl.runtime.labeling_eval import OP_CODES, atom_values, compile_labeling, letter
from sciltl.runtime.mcts import compiled_letter, compiled_update, engine
from sciltl.runtime.mcts.aot_build import jit_kernels

# The single kernels called here are numba's (with the ahead-of-time module in use, the
# package's kernels module holds them as plain Python: tests/test_aot.py holds the two equal).
kernels = jit_kernels()

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _compiled(name: str, **sets: str):
    c = compile_file(EXAMPLES / f"{name}.sciltl", sets=sets or None)
    m = c.program.model
    return m, compile_labeling(lower(c.abstraction), m.n_states)


def walk(m: Model, runs: int, steps: int, seed: int) -> list[tuple[SparseBelief, int, int]]:
    """``(belief, action, observation)`` triples of simulated runs: a hidden state drawn from
    the model, an allowed action at random, the observation it really produces, the exact
    reference update."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(runs):
        b = initial_belief(m)
        s = int(rng.choice(m.n_states, p=m.init))
        for _ in range(steps):
            a = int(rng.choice(allowed_actions(m, b)))
            row = slice(int(m.T_indptr[a][s]), int(m.T_indptr[a][s + 1]))
            s = int(rng.choice(m.T_indices[a][row], p=m.T_probs[a][row]))
            obs, p = m.obs_row(a, s)       # the same draw as over the dense row
            o = int(obs[rng.choice(obs.size, p=p)])
            out.append((b, a, o))
            b = update(m, b, a, o)
    return out


def _update_models():
    """The models the update is checked on: the drone example and test fixtures."""
    return {"drone example": _compiled("drone")[0],
            "drone 8x8, target may stay, plus view": _compiled(
                "drone", N="8", STAY="true", DIAG="false")[0],
            "fixture drone, target may stay": drone_model(4, target_stays=True, view="plus"),
            "fixture tiger": tiger(),
            "rover example": _compiled("rover")[0]}


@pytest.fixture(scope="module")
def update_cases():
    out = []
    for k, (name, m) in enumerate(_update_models().items()):
        triples = walk(m, runs=15, steps=25, seed=k)
        out.append((name, m, engine.model_arrays(m), triples))
    return out


# -- the tolerance rule ---------------------------------------------------------------------

def _edge_values(c: float, eps: float) -> list[float]:
    """Values exactly at, just inside and just outside ``c ± eps`` (one ulp), and ``c``."""
    out = [c]
    for edge in (c - eps, c + eps):
        out += [edge, np.nextafter(edge, -np.inf), np.nextafter(edge, np.inf)]
    return out


@pytest.mark.parametrize("op", sorted(OP_CODES))
@pytest.mark.parametrize("c,eps", [(0.9, DEFAULT_EPS), (1.0, DEFAULT_EPS), (0.0, DEFAULT_EPS),
                                   (0.5, 0.0), (-0.3, 1e-3), (0.25, 0.125)])
def test_compiled_holds_is_the_reference_rule(op, c, eps):
    code = OP_CODES[op]
    for v in _edge_values(c, eps):
        assert bool(kernels._holds(code, v, c, eps)) == holds(op, v, c, eps), (op, v, c, eps)


def test_op_codes_are_the_kernels_branches():
    """``_holds`` branches on codes 0, 1, 2 and takes anything else for the last one."""
    assert sorted(OP_CODES.values()) == [0, 1, 2, 3]


# -- the exact belief update ----------------------------------------------------------------

def _kernel_unnormalized(arrays, m: Model, b: SparseBelief, a: int, o: int):
    """The kernel's one pass (``_update``): the positive ``v(j)`` by state, and its total."""
    S = m.n_states
    acc = np.zeros(S)
    didx, dp = np.zeros(S, np.int32), np.zeros(S)
    n, tot, _, _ = kernels._update(b.idx.astype(np.int32), b.p, 0, b.support_size, 1.0, a, o,
                                   arrays, acc, didx, dp, 0)
    assert not acc.any()                   # left all zero for the next update
    order = np.argsort(didx[:n])
    return didx[:n][order].astype(np.int64), dp[:n][order], tot


def test_update_support_and_unnormalized_posterior_are_the_reference_bits(update_cases):
    """Per successor the kernel forms the same products as ``belief.update`` and adds them in
    the same order: the support and ``O(a, j, o) · Σ_s b(s) T(s, a, j)`` agree bit for bit;
    the normalized posterior is those values over the kernel's own total."""
    for name, m, arrays, triples in update_cases:
        for b, a, o in triples:
            pred = predict(m, b, a)
            joint = pred.p * obs_column(m, a, o)[pred.idx]
            keep = joint > 0.0
            idx, v, tot = _kernel_unnormalized(arrays, m, b, a, o)
            assert np.array_equal(idx, pred.idx[keep]), name
            assert np.array_equal(v, joint[keep]), name
            ref = update(m, b, a, o)
            got = compiled_update(m, b, a, o, arrays)
            assert np.array_equal(got.idx, ref.idx), name
            assert np.array_equal(got.p, joint[keep] / tot), name
            # The totals are summed in different orders (see the next test): a few ulps.
            assert tot == pytest.approx(float(joint.sum()), rel=8 * np.finfo(float).eps)
            assert np.allclose(got.p, ref.p, rtol=8 * np.finfo(float).eps, atol=0), name


@pytest.mark.xfail(strict=True, reason=(
    "not bit for bit today: belief.update normalizes by numpy's pairwise joint.sum() over the "
    "predicted support in index order, the kernel by its read-back's total (four lanes over "
    "the index range, or the order the edges reach the successors); the totals, hence the "
    "posteriors, differ by up to a few ulps on a third of the drone's steps or more. Making "
    "them agree changes either the reference or every MCTS tree"))
def test_normalized_update_is_the_reference_bit_for_bit(update_cases):
    for name, m, arrays, triples in update_cases:
        for b, a, o in triples:
            got = compiled_update(m, b, a, o, arrays)
            ref = update(m, b, a, o)
            assert np.array_equal(got.idx, ref.idx) and np.array_equal(got.p, ref.p), name


def test_impossible_observation_gives_no_posterior():
    m = tiger(accuracy=1.0)                # a perfect ear: O(listen) = [[1, 0], [0, 1]]
    b = update(m, initial_belief(m), 0, 0)
    assert compiled_update(m, b, 0, 1) is None


def test_padded_and_csr_rows_and_both_read_backs_agree():
    """The update's padded (ELL) and CSR scatters give the same posterior bit for bit, and the
    edge-walking read-back (successors spread over a wide index range) agrees with the exact
    update."""
    m = drone_model(4)
    arrays = engine.model_arrays(m)
    assert arrays.ell is True                      # the drone's rows pad cheaply
    csr = arrays._replace(ell=False)
    rng = np.random.default_rng(0)
    for _ in range(20):
        b = rng.random(m.n_states) * (rng.random(m.n_states) < 0.1)
        b[rng.integers(m.n_states)] += 1.0
        sb = SparseBelief.from_dense(b / b.sum())
        a = int(rng.integers(m.n_actions))
        for o in range(m.n_obs):
            u1 = compiled_update(m, sb, a, o, arrays)
            u2 = compiled_update(m, sb, a, o, csr)
            assert (u1 is None) == (u2 is None)
            if u1 is not None:
                assert np.array_equal(u1.idx, u2.idx) and np.array_equal(u1.p, u2.p)
    # Successors far apart: s -> {0, S - 1 - s}; the range read-back would scan nearly all.
    S = 400
    T = np.zeros((1, S, S))
    for s in range(S):
        T[0, s, 0] += 0.5
        T[0, s, S - 1 - s] += 0.5
    O = np.ones((1, S, 1))
    wide = dense_model(T, O, np.full(S, 1.0 / S))
    sb = SparseBelief(np.array([3, 150]), np.array([0.25, 0.75]))
    got = compiled_update(wide, sb, 0, 0)
    want = update(wide, sb, 0, 0)
    assert np.array_equal(got.idx, want.idx) and np.allclose(got.p, want.p, atol=1e-15)


def test_read_back_lanes_match_a_plain_reference():
    """The four-lane read-back: every range length (the lanes and the tail), zeros among the
    entries, likelihoods that zero some out; the compacted entries, total, max and min are
    those of a plain loop, and the accumulator is left all zero."""
    rng = np.random.default_rng(3)
    S = 64
    for width in range(1, 23):
        for _ in range(5):
            lo = int(rng.integers(0, S - width + 1))
            hi = lo + width - 1
            acc = np.zeros(S)
            acc[lo:hi + 1] = rng.random(width) * (rng.random(width) < 0.7)
            Ow = rng.random(S) * (rng.random(S) < 0.8)
            want = acc[lo:hi + 1] * Ow[lo:hi + 1]
            keep = np.flatnonzero(want > 0)
            didx, dp = np.zeros(2 * S, np.int32), np.zeros(2 * S)
            n, tot, vmax, vmin = kernels._harvest_range(lo, hi, Ow, acc, didx, dp, S)
            assert n == keep.size
            assert np.array_equal(didx[S:S + n], keep + lo)
            assert np.array_equal(dp[S:S + n], want[keep])
            assert tot == pytest.approx(want.sum(), rel=1e-15, abs=0)
            assert vmax == (want.max() if keep.size else 0.0)
            assert vmin == (want[keep].min() if keep.size else np.inf)
            assert not acc.any()


# -- the letter -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["drone", "rover", "patrol", "tiger"])
def test_compiled_letter_is_the_reference_letter(name):
    """On every belief of simulated runs of an example: the same letter, and the linear atoms'
    values (the same products added in the same support order) bit for bit."""
    m, cl = _compiled(name)
    lab = engine.labeling_arrays(cl)
    linear = np.flatnonzero(cl.atom_kind == 0)
    seen = set()
    for b, a, o in walk(m, runs=10, steps=20, seed=7):
        for x in (b, update(m, b, a, o)):
            want = letter(cl, x)
            assert compiled_letter(cl, x) == want, name
            seen.add(want)
            scr = engine._scratch(cl.n_states, 1, cl, 1)
            kernels._letter(x.idx.astype(np.int32), x.p, 0, x.support_size, 0,
                            cl.n_states - 1, 1.0, 0.0, 0.0, False, lab, scr)
            assert np.array_equal(scr.val[linear], atom_values(cl, x)[linear]), name
    assert len(seen) > 1, f"{name}: the runs saw one letter only; the check would be weak"
