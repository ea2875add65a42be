"""The exact solver (``sciltl.runtime.exact.solve``, ``sciltlc solve``).

Checked against values computed independently: a random walk for Tiger's ``listen_only``, a
Bellman recursion written out by hand for a chain, and a brute force over every policy tree on
tiny random POMDPs (dense beliefs, the dense reference labeling); plus monotonicity in the
horizon, availability, the infinite horizon and its node cap, and the command line.
"""
from __future__ import annotations

import itertools
import json
from math import comb

import numpy as np
import pytest

from sciltl.api import solve_file
from sciltl.cli import main
from sciltl.compiler.frontend import compile_file, compile_text
from sciltl.compiler.labeling import lower
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief, successors, update
from sciltl.runtime.exact.solve import BEYOND_HORIZON, BeliefGraph, parse_horizon, solve
from sciltl.runtime.labeling_eval import batch_letters, compile_labeling, letter
from sciltl.runtime.product import ACCEPTED, STUCK, VIOLATED
from sciltl.testing.dense import dense_O, letter_dense

from conftest import EXAMPLES

TIGER = str(EXAMPLES / "tiger.sciltl")


def solved(text: str, horizon, spec=None, **kw):
    c = compile_text(text, spec=spec)
    return solve(c.program.model, lower(c.abstraction), c.dfa, horizon, **kw), c


# --- Tiger: listen_only = F sure, against a random walk ------------------------------------

def tiger_listen_value(D: int, threshold: float = 0.95, acc: float = 0.85) -> float:
    """P(the count difference of consistent hearings reaches the margin within D listens)."""
    margin = next(n for n in range(1, 100)
                  if acc ** n / (acc ** n + (1 - acc) ** n) > threshold + 1e-9)
    # By symmetry the tiger is on the left; d = #hear_left - #hear_right; absorb at |d| = margin.
    dist = {0: 1.0}
    won = 0.0
    for _ in range(D):
        nxt: dict[int, float] = {}
        for d, pr in dist.items():
            for step, ps in ((1, acc), (-1, 1 - acc)):
                e = d + step
                if abs(e) >= margin:
                    won += pr * ps
                else:
                    nxt[e] = nxt.get(e, 0.0) + pr * ps
        dist = nxt
    return won


@pytest.mark.parametrize("D", [0, 1, 2, 3, 4, 7, 10])
def test_tiger_listen_only_is_a_random_walk(D):
    r = solve_file(TIGER, spec="listen_only", horizon=D)
    assert r.value == pytest.approx(tiger_listen_value(D), abs=1e-12)
    if D >= 2:
        assert r.best_action_names == ["listen"]


def test_tiger_margin_is_two_hearings():
    # 0.85^2 / (0.85^2 + 0.15^2) = 0.9698 > 0.95 while 0.85 is not: two consistent hearings.
    assert solve_file(TIGER, spec="listen_only", horizon=1).value == 0.0
    assert solve_file(TIGER, spec="listen_only", horizon=2).value == pytest.approx(0.745)


def test_tiger_mission_horizon_10():
    r = solve_file(TIGER, spec="mission", horizon=10)
    # Sure within 9 listens (the walk), then open the other door: 95%+ safe, so acceptance.
    assert r.value == pytest.approx(tiger_listen_value(9), abs=1e-12)
    assert r.best_action_names == ["listen"]
    assert r.action_values[1] == 0.0 and r.action_values[2] == 0.0
    assert r.nodes > 0 and r.beliefs > 0


# --- A chain, by a hand-written Bellman recursion ------------------------------------------

CHAIN = (EXAMPLES / "chain.sciltl").read_text()


def chain_values(D: int) -> list[float]:
    """V_D per state: s0..s2, s3 (won), dead."""
    v = [0.0, 0.0, 0.0, 1.0, 0.0]
    for _ in range(D):
        w = v[:]
        for s in range(3):
            w[s] = max(0.5 * v[s] + 0.5 * v[s + 1], 0.3 * v[3] + 0.7 * v[4])
        v = w
    return v


@pytest.mark.parametrize("D", range(0, 9))
def test_chain_by_hand(D):
    r, _ = solved(CHAIN, D)
    assert r.value == pytest.approx(chain_values(D)[0], abs=1e-12)
    if D >= 1:
        prev = chain_values(D - 1)
        q = {"go": 0.5 * prev[0] + 0.5 * prev[1], "risky": 0.3}
        best = max(q.values())
        assert r.best_action_names == [a for a in ("go", "risky") if q[a] >= best - 1e-9]
        assert r.action_values == pytest.approx({0: q["go"], 1: q["risky"]})


def test_chain_go_only_counts_heads():
    # Always "go" wins with the binomial tail of three heads in D flips; gambling when behind
    # near the end does better still, and going first is optimal once the tail beats 0.3.
    for D in (9, 12):
        r, _ = solved(CHAIN, D)
        go_only = sum(comb(D, k) for k in range(3, D + 1)) / 2 ** D
        assert go_only > 0.3
        assert r.value >= go_only - 1e-12
        assert r.value == pytest.approx(chain_values(D)[0], abs=1e-12)
        assert r.best_action_names == ["go"]


def test_chain_infinite_horizon():
    r, _ = solved(CHAIN, None)
    assert r.value == pytest.approx(1.0, abs=1e-9)      # keep going: heads come eventually
    assert r.best_action_names == ["go"]
    assert r.iterations > 0
    # The stationary policy makes progress: following it reaches s3.
    pol = r.policy
    assert pol.action([]) == [0]


# --- Monotone in the horizon ----------------------------------------------------------------

@pytest.mark.parametrize("path,spec,D", [("tiger.sciltl", "mission", 8),
                                         ("patrol.sciltl", "catch", 5),
                                         ("corridor.sciltl", "shuttle", 6),
                                         ("rover.sciltl", "frugal", 6)])
def test_value_is_monotone_in_horizon(path, spec, D):
    c = compile_file(EXAMPLES / path, spec=spec)
    lab = lower(c.abstraction)
    vals = [solve(c.program.model, lab, c.dfa, d).value for d in range(D + 1)]
    assert all(b >= a - 1e-12 for a, b in zip(vals, vals[1:])), vals
    assert all(0.0 <= v <= 1.0 for v in vals)


# --- Brute force over every policy tree, on tiny random POMDPs ------------------------------

def random_pomdp_text(rng: np.random.Generator, S: int, A: int, Z: int) -> str:
    def row(n: int, sparsity: float = 0.4) -> list[float]:
        w = rng.random(n) * (rng.random(n) > sparsity)
        if w.sum() == 0:
            w[rng.integers(n)] = 1.0
        return list(w / w.sum())

    def mat(rows: list[list[float]]) -> str:
        return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in rows) + "]"

    states = ", ".join(f"s{i}" for i in range(S))
    init = ", ".join(f"s{i}: {repr(float(x))}" for i, x in enumerate(row(S, 0.2)) if x > 0)
    acts = "\n".join(f"  action a{a} {{ T = {mat([row(S) for _ in range(S)])}; "
                     f"O = {mat([row(Z) for _ in range(S)])}; }}" for a in range(A))
    return (f"pomdp r {{\n  states {states};\n  actions {', '.join(f'a{a}' for a in range(A))};\n"
            f"  observations {', '.join(f'o{o}' for o in range(Z))};\n  init {{ {init} }}\n"
            f"{acts}\n}}\n"
            "pred hi0 := b[s0] > 0.6;\npred hi1 := b[s1] >= 0.5;\n"
            "pred spread := all s: b[s] < 0.7;\n"
            "spec reach := F hi0;\n"
            "spec order := !hi1 U (hi0 & X spread);\n"
            "spec both := F hi0 & F hi1;\n")


def brute_force(model, labeling, dfa, D: int) -> float:
    """max over every deterministic policy tree of depth D of its exact winning probability,
    with dense beliefs and the dense reference labeling."""
    from sciltl.testing.dense import update_dense

    A, Z = model.n_actions, model.n_obs
    O = dense_O(model)

    def obs_probs(b, a):
        S = model.n_states
        T = np.zeros((S, S))
        for s in range(S):
            for k in range(model.T_indptr[a][s], model.T_indptr[a][s + 1]):
                T[s, model.T_indices[a][k]] += model.T_probs[a][k]
        pred = b @ T
        return pred @ O[a]

    def policies(d):
        """Policy trees: (action, {obs: subtree}) with depth d."""
        if d == 0:
            yield None
            return
        subs = list(policies(d - 1))
        for a in range(A):
            for choice in itertools.product(subs, repeat=Z):
                yield (a, choice)

    def value(pol, b, q, d):
        if dfa.accepting[q]:
            return 1.0
        if q == dfa.trap or d == 0:
            return 0.0
        a, kids = pol
        po = obs_probs(b, a)
        tot = 0.0
        for o in range(Z):
            if po[o] <= 0:
                continue
            b2 = update_dense(model, b, a, o)
            q2 = int(dfa.delta[q, letter_dense(labeling, b2)])
            tot += po[o] * value(kids[o], b2, q2, d - 1)
        return tot

    b0 = model.init.astype(float)
    q0 = int(dfa.delta[dfa.init, letter_dense(labeling, b0)])
    if dfa.accepting[q0]:
        return 1.0
    if D == 0:
        return 0.0
    return max(value(p, b0, q0, D) for p in policies(D))


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_brute_force_over_all_policies(seed):
    rng = np.random.default_rng(1000 + seed)
    text = random_pomdp_text(rng, S=3, A=2, Z=2)
    for spec in ("reach", "order", "both"):
        c = compile_text(text, spec=spec)
        lab = lower(c.abstraction)
        for D in range(0, 4):
            want = brute_force(c.program.model, lab, c.dfa, D)
            got = solve(c.program.model, lab, c.dfa, D).value
            assert got == pytest.approx(want, abs=1e-9), (seed, spec, D)


# --- The batched letters and successors equal the references --------------------------------

@pytest.mark.parametrize("path", ["drone.sciltl", "patrol.sciltl", "rover.sciltl",
                                  "corridor.sciltl", "tiger.sciltl"])
def test_batch_letters_match_reference(path):
    prog = compile_file(EXAMPLES / path).program
    rng = np.random.default_rng(7)
    S = prog.model.n_states
    for name in prog.specs:
        c = compile_file(EXAMPLES / path, spec=name)
        cl = compile_labeling(lower(c.abstraction), S)
        beliefs = []
        for k in range(60):
            n = int(rng.integers(1, min(S, 12) + 1))
            idx = np.sort(rng.choice(S, size=n, replace=False)).astype(np.int64)
            p = rng.random(n) ** (4 if k % 2 else 1)   # some peaked, some flat
            if k % 5 == 0:
                p[0] = 50.0                             # a dominant state (> 0.9)
            beliefs.append(SparseBelief(idx, p / p.sum()))
        beliefs.append(SparseBelief(np.array([0], np.int64), np.array([1.0])))
        ptr = np.cumsum([0] + [b.support_size for b in beliefs])
        got = batch_letters(cl, ptr, np.concatenate([b.idx for b in beliefs]),
                            np.concatenate([b.p for b in beliefs]))
        want = [letter_dense(lower(c.abstraction), b.to_dense(S)) for b in beliefs]
        assert got.tolist() == want, (path, name)
        assert [letter(cl, b) for b in beliefs] == want


@pytest.mark.parametrize("path", ["drone.sciltl", "patrol.sciltl", "tiger.sciltl"])
def test_solver_children_are_belief_updates_bit_for_bit(path):
    """The solver's batched successors are ``belief.update`` of each belief, to the last bit,
    with ``belief.observation_probs`` as their probabilities and the letters of ``letter``."""
    c = compile_file(EXAMPLES / path)
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    g = BeliefGraph(m, cl)
    rng = np.random.default_rng(3)
    beliefs = [SparseBelief.from_dense(m.init)]
    while len(beliefs) < 40:     # beliefs reached by random histories
        b = beliefs[int(rng.integers(len(beliefs)))]
        a = int(rng.integers(m.n_actions))
        ch = successors(m, np.array([0, b.support_size]), b.idx, b.p, a)
        if len(ch):
            k = int(rng.integers(len(ch)))
            beliefs.append(SparseBelief(ch.idx[ch.ptr[k]:ch.ptr[k + 1]],
                                        ch.p[ch.ptr[k]:ch.ptr[k + 1]]))
    bids = np.array([g.intern(b.idx, b.p) for b in beliefs])
    flat = g.flat(bids)
    for a in range(m.n_actions):
        ch = g.children(flat, a)
        for k in range(len(ch)):
            parent = g.belief(int(bids[ch.parent[k]]))
            want = update(m, parent, a, int(ch.obs[k]))
            lo, hi = ch.ptr[k], ch.ptr[k + 1]
            assert np.array_equal(ch.idx[lo:hi], want.idx)
            assert np.array_equal(ch.p[lo:hi], want.p)
            assert ch.letter[k] == letter(cl, want)


# --- Availability, trivial roots, horizons --------------------------------------------------

GATED = """
pomdp gated {
  var x : 0..3 = 0;
  action step { x' = min(x + 1, 3); }
  action leap requires x == 1 { x' = 3; }
  observations o0, o1, o2, o3;
  observe { when x == 0 => o0; when x == 1 => o1; when x == 2 => o2; otherwise => o3; }
}
pred top := P(x == 3) >= 1;
spec reach := F top;
spec now := top | !top;
"""


def test_unavailable_actions_are_not_chosen():
    r, c = solved(GATED, 2)
    assert r.value == 1.0                        # step, then leap (available at x == 1)
    assert r.best_action_names == ["step"]
    assert set(r.action_values) == {0}           # leap is unavailable at x == 0
    assert r.policy.action([(0, 1)]) == [1]      # after step (seeing o1): leap
    # Q* per allowed action along the history: at the root the solver's own, after step
    # (x == 1, one step left) leap reaches the top and step does not; after leap, stopped
    assert r.policy.action_values([]) == pytest.approx(r.action_values)
    assert r.policy.action_values([(0, 1)]) == {0: 0.0, 1: 1.0}
    assert r.policy.action_values([(0, 1), (1, 3)]) == {}
    r1, _ = solved(GATED, 1)
    assert r1.value == 0.0


def test_root_accepted_needs_no_action():
    r, _ = solved(GATED, 0, spec="now")
    assert r.value == 1.0 and r.root_status == "accepted" and r.nodes == 0


def test_root_statuses_use_the_run_vocabulary(tmp_path):
    """What the initial belief decides alone: accepted, violated (the trap), stuck (no action
    available) or beyond_horizon (the solver's own case: acceptance is farther in the DFA)."""
    doomed = GATED + "spec never := !top U (top & !top);\nspec two := F (top & X top);\n"
    r, _ = solved(doomed, 3, spec="reach")
    assert r.root_status == "running"
    r, _ = solved(doomed.replace("x : 0..3 = 0", "x : 0..3 = 3"), 3, spec="never")
    assert r.root_status == VIOLATED == "violated" and r.value == 0.0
    assert r.policy.tree()["root"] == {"status": "violated", "q": r.policy.root_q}
    r, _ = solved(doomed, 0, spec="reach")
    assert r.root_status == BEYOND_HORIZON == "beyond_horizon" and r.value == 0.0
    stuck = GATED.replace("action step {", "action step requires x == 1 {")
    r, _ = solved(stuck, 3, spec="reach")
    assert r.root_status == STUCK and r.value == 0.0 and r.best_actions == []
    assert r.as_dict()["root_status"] == "stuck"


def test_policy_leaves_use_the_run_vocabulary():
    """Leaves are accepted, violated (the trap) or beyond_horizon (steps run out)."""
    text = GATED + "spec never := !top U (top & !top);\n"
    def leaves(r) -> set[str]:
        out = set()

        def walk(node):
            for k in node.get("observations", {}).values():
                if "observations" in k:
                    walk(k)
                else:
                    out.add(k["status"])

        walk(r.policy.tree()["root"])
        assert out <= {ACCEPTED, VIOLATED, BEYOND_HORIZON, STUCK}
        return out

    assert leaves(solved(text, 2, spec="reach")[0]) == {ACCEPTED}      # step, then leap
    assert leaves(solved(text, 1, spec="reach")[0]) == {BEYOND_HORIZON}   # x == 1, no step left
    r, _ = solved(text.replace("x : 0..3 = 0", "x : 0..3 = 2"), 2, spec="never")
    assert json.dumps(r.policy.tree()).count('"violated"') >= 1


def test_parse_horizon():
    assert parse_horizon("inf") is None and parse_horizon("12") == 12
    with pytest.raises(SciltlError):
        parse_horizon("-1")
    with pytest.raises(SciltlError):
        parse_horizon("ten")


def test_infinite_graph_hits_the_node_cap():
    with pytest.raises(SciltlError, match="exceed 50 nodes: the graph may be infinite; "
                                          "use a finite --horizon"):
        solve_file(str(EXAMPLES / "patrol.sciltl"), horizon=None, max_nodes=50)


def test_finite_horizon_node_cap_is_an_error():
    with pytest.raises(SciltlError, match="exceed 100 nodes"):
        solve_file(str(EXAMPLES / "drone.sciltl"), horizon=5, max_nodes=100)


def test_merging_is_exact_on_tiger():
    # Tiger's beliefs after n listens depend only on the count difference: few distinct nodes.
    r = solve_file(TIGER, spec="listen_only", horizon=10)
    assert r.nodes <= 60


# --- Policy tree, DOT, the command line -----------------------------------------------------

def test_policy_tree_is_consistent(tmp_path):
    r = solve_file(TIGER, spec="mission", horizon=4)
    t = r.policy.tree()
    assert t["value"] == pytest.approx(r.value)

    def check(node, depth):
        if node.get("status") != "running":
            return
        assert node["action"] in node["optimal"]
        kids = node.get("observations", {})
        if kids:
            assert sum(k["p"] for k in kids.values()) == pytest.approx(1.0)
            # The value is the expectation of the children's (1 when accepted, else 0 at leaves).
            vals = [k.get("value", 1.0 if k["status"] == "accepted" else 0.0)
                    for k in kids.values()]
            want = sum(k["p"] * v for k, v in zip(kids.values(), vals))
            assert node["value"] == pytest.approx(want)
        for k in kids.values():
            check(k, depth + 1)

    check(t["root"], 0)
    out = tmp_path / "p.json"
    r.policy.write_json(str(out))
    assert json.loads(out.read_text())["root"]["action"] == "listen"


def test_cli_solve_text_and_json(capsys, tmp_path):
    assert main(["solve", TIGER, "--spec", "mission", "--horizon", "10"]) == 0
    out = capsys.readouterr().out
    assert "value: 0.99577174937" in out and "optimal first action(s): listen" in out
    assert "nodes expanded:" in out
    pol = tmp_path / "pol.json"
    assert main(["solve", TIGER, "--horizon", "3", "--json", "--policy", str(pol)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["best_actions"] == ["listen"] and d["horizon"] == 3 and d["spec"] == "mission"
    assert json.loads(pol.read_text())["root"]["observations"]["hear_left"]["p"] == 0.5


def test_cli_solve_dot(capsys):
    assert main(["solve", TIGER, "--horizon", "4", "--dot", "--dot-depth", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("digraph policy {") and "listen" in out and "hear_left" in out


def test_cli_solve_errors(capsys):
    assert main(["solve", str(EXAMPLES / "patrol.sciltl"), "--horizon", "inf",
                 "--max-nodes", "20"]) == 1
    err = capsys.readouterr().err
    assert "the reachable product beliefs exceed 20 nodes" in err and "Traceback" not in err
    assert main(["solve", TIGER, "--horizon", "soon"]) == 2   # a command-line error: usage
    assert "--horizon must be" in capsys.readouterr().err
