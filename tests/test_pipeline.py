"""The whole pipeline: examples/drone.sciltl through the compiler equals the hand-built drone of
the runtime tests (two independent constructions), and synthesis runs end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sciltl.cli import main
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.runtime.labeling_eval import compile_labeling, letter
from sciltl.runtime.belief import initial_belief, update

from conftest import EXAMPLES
from drone_fixture import drone
from sciltl.testing.dense import dense_O


def _csr_dicts(m, a):
    out = []
    for s in range(m.n_states):
        lo, hi = m.T_indptr[a, s], m.T_indptr[a, s + 1]
        out.append(dict(zip(m.T_indices[a][lo:hi].tolist(), m.T_probs[a][lo:hi].tolist())))
    return out


@pytest.mark.parametrize("stay,diag", [(False, True), (True, False)])
def test_compiled_drone_equals_the_hand_built_one(stay, diag):
    c = compile_file(EXAMPLES / "drone.sciltl", sets={"STAY": str(stay).lower(),
                                                      "DIAG": str(diag).lower()})
    m = c.program.model
    ref, ref_lab, ref_dfa = drone(4, target_stays=stay, view="3x3" if diag else "plus")
    assert m.n_states == ref.n_states and m.n_obs == ref.n_obs
    # Match states by their variable values and observations by name.

    def key(mod, s):
        return tuple(mod.domains[v][mod.values[s, v]] for v in range(len(mod.var_names)))

    perm = {key(ref, s): s for s in range(ref.n_states)}
    to_ref = np.array([perm[key(m, s)] for s in range(m.n_states)])
    obs = [list(ref.observations).index(o) for o in m.observations]
    assert np.allclose(m.init, ref.init[to_ref])
    m_O, ref_O = dense_O(m), dense_O(ref)
    for a, name in enumerate(m.actions):
        ra = list(ref.actions).index(name)
        mine, theirs = _csr_dicts(m, a), _csr_dicts(ref, ra)
        for s in range(m.n_states):
            got = {int(to_ref[t]): p for t, p in mine[s].items()}
            want = theirs[to_ref[s]]
            assert got.keys() == want.keys() and all(abs(got[t] - want[t]) < 1e-12 for t in got)
        assert np.allclose(m_O[a][:, :], ref_O[ra][to_ref][:, obs])
    # The same labels on the beliefs along a trajectory.
    cl, rcl = compile_labeling(lower(c.abstraction), m.n_states), \
        compile_labeling(ref_lab, ref.n_states)
    b, rb = initial_belief(m), initial_belief(ref)
    rng = np.random.default_rng(0)
    for _ in range(30):
        assert letter(cl, b) == letter(rcl, rb)
        a = int(rng.integers(m.n_actions))
        ra = list(ref.actions).index(m.actions[a])
        probs = np.zeros(m.n_obs)
        from sciltl.runtime.belief import observation_probs
        probs = observation_probs(m, b, a)
        o = int(rng.choice(m.n_obs, p=probs / probs.sum()))
        b = update(m, b, a, o)
        rb = update(ref, rb, ra, obs[o])


def test_compiled_dfa_is_the_hand_derived_one():
    from sciltl.core.dfa import equivalent
    c = compile_file(EXAMPLES / "drone.sciltl")
    _, _, ref_dfa = drone(4)
    assert c.dfa.n_states == 4 and c.dfa.props == ("located", "landed")
    assert equivalent(c.dfa, ref_dfa)


def test_synth_end_to_end(tmp_path, capsys):
    out = tmp_path / "runs.json"
    fig = tmp_path / "fig.png"
    # 30 steps: the default search's early drone decisions are the dear ones (docs/quality.md)
    assert main(["synth", str(EXAMPLES / "drone.sciltl"), "--runs", "2", "--sims", "300",
                 "--horizon", "30", "--quiet", "--json", str(out), "--plot", str(fig)]) == 0
    table = capsys.readouterr().out
    assert "successes" in table and "time per decision" in table
    doc = json.loads(out.read_text())
    assert doc["summary"]["runs"] == 2 and len(doc["runs"]) == 2
    r = doc["runs"][0]
    assert {"seed", "steps", "outcome", "actions", "binf"} <= r.keys()
    assert r["outcome"] in ("accepted", "violated", "timeout", "stuck")
    assert set(doc["summary"]["failures"]) == {"violated", "stuck", "timeout"}
    assert doc["summary"]["successes"] == sum(x["outcome"] == "accepted" for x in doc["runs"])
    assert len(r["binf"]) == r["steps"] + 1 and len(r["actions"]) == r["steps"]
    assert fig.stat().st_size > 1000


def test_synth_is_reproducible_and_jobs_do_not_matter(tmp_path, capsys):
    outs = []
    for jobs in ("1", "2"):
        f = tmp_path / f"r{jobs}.json"
        assert main(["synth", str(EXAMPLES / "tiger.sciltl"), "--runs", "6", "--sims", "200",
                     "--depth", "8", "--horizon", "20", "--quiet", "--jobs", jobs,
                     "--json", str(f)]) == 0
        outs.append([(r["outcome"], r["steps"], r["actions"]) for r in
                     json.loads(f.read_text())["runs"]])
    assert outs[0] == outs[1]


def test_run_reads_observations_and_rejects_unknown_ones(monkeypatch, capsys):
    import io
    monkeypatch.setattr("sys.stdin", io.StringIO("hear_left\nhear_left\nhear_left\n"))
    assert main(["run", str(EXAMPLES / "tiger.sciltl"), "--sims", "400", "--depth", "8"]) == 0
    out = capsys.readouterr()
    acts = out.out.split()
    assert acts[:2] == ["listen", "listen"] and acts[2] == "open_right"
    assert "sciltlc run: accepted: the spec is satisfied after 3 steps" in out.err
    monkeypatch.setattr("sys.stdin", io.StringIO("meow\n"))
    assert main(["run", str(EXAMPLES / "tiger.sciltl"), "--sims", "50"]) == 1
    assert "unknown observation `meow`" in capsys.readouterr().err


@pytest.mark.parametrize("line", ["\u00b2", "\u0663", "9" * 5000, "1" + "0" * 30, "-1",
                                  "x" * 70000])
def test_run_refuses_what_is_no_observation_cleanly(line, monkeypatch, capsys):
    # '²' and '٣' are digits to str.isdigit but not indices; 5,000 digits are past any index;
    # a 70,000-character line is no name: each is the input's error (exit 1), no traceback.
    import io
    monkeypatch.setattr("sys.stdin", io.StringIO(line + "\n"))
    assert main(["run", str(EXAMPLES / "tiger.sciltl"), "--sims", "20"]) == 1
    err = capsys.readouterr().err
    assert "<stdin>:1:" in err and "Traceback" not in err and len(err) < 2000, err[:300]


def test_run_input_that_is_not_text_is_an_input_error(monkeypatch, capsys):
    import io
    raw = io.TextIOWrapper(io.BytesIO(b"\xff\xfe\x00bad\n"), encoding="utf-8", errors="strict")
    monkeypatch.setattr("sys.stdin", raw)
    assert main(["run", str(EXAMPLES / "tiger.sciltl"), "--sims", "20"]) == 1
    assert "<stdin>:1: the input is not text in its encoding (utf-8" in capsys.readouterr().err


# One action, and the spec's trap right after it: ``one`` becomes true before ``zero & X zero``.
# (Not ``zero & one``: no belief makes both true, so that spec is violated at step 0.)
DOOMED = """pomdp m { var x : 0..1 = 0; action go { x' = 1; } observations o;
  observe { otherwise => o; } }
pred zero := P(x == 0) >= 1;
pred one := P(x == 1) >= 1;
spec s := !one U (zero & X zero);
"""


def test_run_ends_in_the_outcome_words(tmp_path, monkeypatch, capsys):
    """The run command's last line starts with the outcome: violated, timeout (accepted above)."""
    import io
    f = tmp_path / "doomed.sciltl"
    f.write_text(DOOMED)
    monkeypatch.setattr("sys.stdin", io.StringIO("o\n"))
    assert main(["run", str(f), "--sims", "10", "--depth", "3"]) == 3   # violated
    err = capsys.readouterr().err
    assert "sciltlc run: violated: the spec can no longer be satisfied after 1 steps" in err
    monkeypatch.setattr("sys.stdin", io.StringIO("hear_left\n"))
    assert main(["run", str(EXAMPLES / "tiger.sciltl"), "--sims", "50", "--horizon", "1"]) == 4
    assert "sciltlc run: timeout: stopped at the horizon after 1 steps" in \
        capsys.readouterr().err


def test_run_rejects_an_impossible_observation(tmp_path, monkeypatch, capsys):
    import io
    f = tmp_path / "m.sciltl"
    f.write_text("pomdp m { var x : 0..1; action look { } observations clear, blocked;\n"
                 "  observe { otherwise => clear; } }\n"
                 "pred known := P(x == 1) > 0.9;\nspec s := F known;\n")
    monkeypatch.setattr("sys.stdin", io.StringIO("blocked\n"))
    assert main(["run", str(f), "--sims", "20", "--depth", "3"]) == 1
    out = capsys.readouterr()
    assert out.out.split() == ["look"]
    assert "blocked" in out.err and "Traceback" not in out.err


def test_python_api_compiles_text_and_runs_traces():
    from sciltl.compiler.frontend import compile_text
    src = (EXAMPLES / "drone.sciltl").read_text()
    for backend in ("native", "mona"):
        import shutil
        if backend == "mona" and not shutil.which("mona"):
            continue
        c = compile_text(src, backend=backend)
        assert c.name == "mission" and c.dfa.props == ("located", "landed")
        assert c.accepts([set(), {"located"}, {"landed"}])
        assert not c.accepts([{"landed"}, {"located"}])          # landed first: the trap
        assert c.run([{"landed"}])[-1] == c.dfa.trap
        assert not c.accepts([{"located"}])                       # not landed yet


def test_observation_choice_errors_name_the_action(tmp_path, capsys):
    f = tmp_path / "o.sciltl"
    f.write_text("pomdp m { var x : 0..1; action look { } observations a, c;\n"
                 "  observe { otherwise => {0.7: a, 0.2: c}; } }\nspec s := F P(x == 1) > 0.5;\n")
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{f}:2:26: error: the probabilities of this choice (an observation "
                          f"after `look`) sum to 0.9, not 1, in state (x=0)")
