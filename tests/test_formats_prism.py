"""PRISM POMDPs through stormpy: three models of ours (one of two synchronised modules), their
variables nameable in predicates, exact values checked against hand-computed ones with
``sciltlc solve``, transitions against tables written by hand, and the errors (not a POMDP, a
parse error at its place, constants, stormpy missing)."""
from __future__ import annotations

import builtins
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from sciltl.cli import main
from sciltl.compiler.check.checker import check_file
from sciltl.errors import CommandLineError, SciltlError
from sciltl.formats import load_model, prism
from sciltl.testing.dense import dense_O

from conftest import ROOT

pytest.importorskip("stormpy", reason="stormpy (the `prism` extra) is not installed")

DATA = ROOT / "tests" / "data"


def _value(capsys, *argv: str) -> float:
    assert main(["solve", *argv, "--json"]) == 0
    return float(json.loads(capsys.readouterr().out)["value"])


def _table(m) -> dict[tuple[str, tuple, tuple], float]:
    """T as {(action, from values, to values): p}, states named by their variables' values."""
    vals = [tuple(m.domains[v][k] for v, k in enumerate(row)) for row in m.values.tolist()]
    out = {}
    for a, act in enumerate(m.actions):
        ptr = m.T_indptr[a]
        for s in range(m.n_states):
            for t, p in zip(m.T_indices[a][ptr[s]:ptr[s + 1]], m.T_probs[a][ptr[s]:ptr[s + 1]]):
                out[(act, vals[s], vals[int(t)])] = float(p)
    return out


def test_tiger_value_is_the_hand_computed_one(capsys):
    # Two agreeing listens (probability 0.85^2 + 0.15^2 = 0.745) give a posterior of
    # 0.7225 / 0.745 = 0.97 > 0.9; one listen gives only 0.85; so V*_1 = 0, V*_2 = V*_3 = 0.745.
    f = str(DATA / "prism_tiger.sciltl")
    assert _value(capsys, f, "--const", "acc=0.85", "--horizon", "1") == 0.0
    assert _value(capsys, f, "--const", "acc=0.85", "--horizon", "2") == pytest.approx(0.745,
                                                                                     abs=1e-12)
    # acc = 0.95: one listen already gives 0.95 > 0.9.
    assert _value(capsys, f, "--const", "acc=0.95", "--horizon", "1") == pytest.approx(1.0)
    # The Python API takes the same constants.
    from sciltl.api import solve_file
    assert solve_file(f, horizon=2, model_consts={"acc": "0.85"}).value == pytest.approx(
        0.745, abs=1e-12)


def test_two_modules_value_is_the_hand_computed_one(capsys):
    # Sure to be at the end only after an `east` taken there (the sensor then reads 1): the
    # robot must reach x = 2 in the moves before the last; each move succeeds with 0.8.
    # Horizon 3: 0.8^2 = 0.64; horizon 4: P(at least 2 successes in 3) = 0.896.
    f = str(DATA / "prism_line.sciltl")
    assert _value(capsys, f, "--const", "N=3", "--horizon", "2") == 0.0
    assert _value(capsys, f, "--const", "N=3", "--horizon", "3") == pytest.approx(0.64, abs=1e-12)
    assert _value(capsys, f, "--const", "N=3", "--horizon", "4") == pytest.approx(0.896,
                                                                                abs=1e-12)


def test_variables_and_transitions_of_two_modules():
    m = load_model(DATA / "prism_line.prism", {"N": "3"})
    assert m.var_names == ("x", "s") and m.domains == ((0, 1, 2), (0, 1))
    assert m.actions == ("east", "west") and m.observations == ("s=0", "s=1")
    assert m.init.tolist() == [1.0] + [0.0] * (m.n_states - 1)
    assert m.state_name(0) == "(x=0, s=0)"
    # By hand, from the PRISM text: (x, s) -> (x', s') under each action.
    want = {}
    for x in range(3):
        for s in range(2):
            e = 1 if x == 2 else 0
            w = 1 if x == 0 else 0
            if x < 2:
                want[("east", (x, s), (x + 1, e))] = 0.8
                want[("east", (x, s), (x, e))] = 0.2
            else:
                want[("east", (x, s), (x, e))] = 1.0
            if x > 0:
                want[("west", (x, s), (x - 1, w))] = 0.8
                want[("west", (x, s), (x, w))] = 0.2
            else:
                want[("west", (x, s), (x, w))] = 1.0
    got = _table(m)
    reachable = {k[1] for k in got}
    assert got == pytest.approx({k: v for k, v in want.items() if k[1] in reachable})
    # Each state shows its own observation, whatever the action.
    O = dense_O(m)
    for s in range(m.n_states):
        o = m.observations.index(f"s={m.domains[1][m.values[s, 1]]}")
        assert (O[:, s, o] == 1.0).all()


def test_booleans_globals_and_unlabelled_commands():
    m = load_model(DATA / "prism_lamp.prism")
    assert m.var_names == ("tried", "on", "broken") and m.domains == ((0, 1),) * 3
    assert m.actions == ("press", "tau")
    got = _table(m)
    assert got[("press", (0, 0, 0), (1, 1, 0))] == 0.5
    assert got[("press", (0, 0, 0), (1, 0, 0))] == 0.5
    assert got[("tau", (1, 1, 0), (1, 0, 1))] == 0.25
    assert got[("tau", (1, 1, 0), (1, 1, 0))] == 0.75
    assert m.available is None   # every state has both a `press` and an unlabelled choice


def test_prism_variables_are_nameable_and_checked(tmp_path):
    spec = tmp_path / "s.sciltl"
    spec.write_text('pred far := P(x >= 2) > 0.5;\nspec go := F far;\n')
    prog = check_file(spec, model_path=str(DATA / "prism_line.prism"), model_consts={"N": "3"})
    assert prog.preds["far"].n_atoms >= 1
    spec.write_text('pred far := P(y >= 2) > 0.5;\nspec go := F far;\n')
    with pytest.raises(SciltlError) as e:
        check_file(spec, model_path=str(DATA / "prism_line.prism"), model_consts={"N": "3"})
    assert e.value.diagnostics[0].message.startswith("unknown name `y`")


@pytest.mark.parametrize("name, where, words", [
    ("prism_mdp.prism", (1, 1), "is a PRISM MDP, not a POMDP"),
    ("prism_syntax.prism", (8, 1), 'expecting ";"'),
])
def test_bad_prism_files_are_located(name, where, words):
    with pytest.raises(SciltlError) as e:
        load_model(DATA / name)
    d = e.value.diagnostics[0]
    assert words in d.message and (d.span.line, d.span.col) == where


def test_an_unknown_variable_is_located_at_its_use(tmp_path):
    f = tmp_path / "u.prism"
    f.write_text("pomdp\nobservables x endobservables\nmodule m\n  x : [0..1] init 0;\n"
                 "  [go] true -> (y' = 1 - x);\nendmodule\n")
    with pytest.raises(SciltlError) as e:
        load_model(f)
    d = e.value.diagnostics[0]
    assert "Unknown variable 'y'" in d.message and (d.span.line, d.span.col) == (5, 17)


def test_one_action_label_twice_in_a_state_is_refused(tmp_path):
    f = tmp_path / "dup.prism"
    f.write_text("pomdp\nobservables x endobservables\nmodule m\n  x : [0..1] init 0;\n"
                 "  [go] true -> (x' = 1);\n  [go] x = 0 -> (x' = 0);\nendmodule\n")
    with pytest.raises(SciltlError) as e:
        load_model(f)
    assert "in the state (x=0) two choices carry the action `go`" in str(e.value)


def test_constant_errors(tmp_path, capsys):
    line = DATA / "prism_line.prism"
    for consts, words in (({"Q": "1"}, "declares no constant `Q` (its constants: N, slip)"),
                          ({"slip": "0.1"}, "`slip` already has a value"),
                          ({"N": "1.5"}, "Illegal value for integer constant"),
                          ({"N": "x"}, "the value must be a number")):
        with pytest.raises(CommandLineError) as e:
            load_model(line, consts)
        assert words in str(e.value)
    # Without --const: at the spec's `model` line, exit 1.
    assert main(["check", str(DATA / "prism_line.sciltl")]) == 1
    err = capsys.readouterr().err
    assert "prism_line.sciltl:2:1: error:" in err and "give --const N=VALUE" in err
    # --const for a model that has no constants to take: a usage error.
    assert main(["check", str(DATA / "prism_line.sciltl"), "--model",
                 str(ROOT / "examples" / "models" / "corridor.POMDP"), "--const", "N=3"]) == 2
    assert "--const gives the constants of a PRISM model" in capsys.readouterr().err
    assert main(["check", str(DATA / "prism_line.sciltl"), "--const", "N"]) == 2
    assert "--const expects NAME=VALUE" in capsys.readouterr().err


def test_model_option_and_export(tmp_path, capsys):
    spec = tmp_path / "s.sciltl"
    spec.write_text('pred sure := P(t == 0) > 0.9 or P(t == 1) > 0.9;\nspec find := F sure;\n')
    prism = str(DATA / "prism_tiger.prism")
    assert _value(capsys, str(spec), "--model", prism, "--const", "acc=0.85",
                  "--horizon", "2") == pytest.approx(0.745, abs=1e-12)
    out = tmp_path / "tiger.POMDP"
    assert main(["model", "export", str(spec), "--model", prism, "--const", "acc=0.85",
                 "-o", str(out)]) == 0
    back, m = load_model(out), load_model(prism, {"acc": "0.85"})
    assert back.n_states == m.n_states and np.array_equal(dense_O(back), dense_O(m))


def test_stormpy_missing(monkeypatch, tmp_path, capsys):
    real = builtins.__import__

    def no_stormpy(name, *a, **k):
        if name == "stormpy" or name.startswith("stormpy."):
            raise ImportError("No module named 'stormpy'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_stormpy)
    shutil.copy(DATA / "prism_lamp.prism", tmp_path / "lamp.prism")
    spec = tmp_path / "s.sciltl"
    spec.write_text('// lamp\nmodel "lamp.prism";\npred lit := P(on == 1) > 0.5;\n'
                    'spec s := F lit;\n')
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert f"{spec}:2:1: error: reading a PRISM model needs stormpy" in err
    assert "pip install 'sciltl[prism]'" in err
    spec.write_text('pred lit := P(on == 1) > 0.5;\nspec s := F lit;\n')
    assert main(["check", str(spec), "--model", str(tmp_path / "lamp.prism")]) == 2
    assert "needs stormpy" in capsys.readouterr().err


def test_observations_are_one_entry_per_action_and_state():
    # Storm's observation is a function of the state: stored as one entry per (action, state),
    # never as an (A, S, Z) table.
    m = load_model(DATA / "prism_line.prism", {"N": "3"})
    A, S = m.n_actions, m.n_states
    assert m.obs_nnz == A * S
    assert np.array_equal(m.O_indptr, np.tile(np.arange(S + 1), (A, 1)))
    for a in range(A):
        assert m.O_indices[a].dtype == np.int32 and np.array_equal(m.O_indices[a],
                                                                    m.O_indices[0])
        assert (m.O_probs[a] == 1.0).all()


def _storm_models(material_root):
    yield prism._build(DATA / "prism_line.prism", {"N": "3"})[0]
    yield prism._build(DATA / "prism_tiger.prism", {"acc": "0.85"})[0]
    yield prism._build(DATA / "prism_lamp.prism", None)[0]
    if material_root:
        yield prism._build(Path(material_root) / "prism" / "storm-maze2.prism",
                           {"sl": "0.075"})[0]
        yield prism._build(Path(material_root) / "prism" / "paynt-large-maze-10.prism",
                           None)[0]


@pytest.mark.parametrize("chunk", [1, 3, prism._CHUNK])
def test_storm_matrix_read_by_chunks_is_the_row_by_row_read(chunk, monkeypatch):
    # The fast read (one iterator a chunk of rows, the rows' starts by their first entries)
    # gives what reading every row gives, at chunk edges too.
    monkeypatch.setattr(prism, "_CHUNK", chunk)
    row_by_row = prism._rows_one_by_one

    def no_fallback(tm):
        raise AssertionError("the fast read fell back to reading row by row")

    monkeypatch.setattr(prism, "_rows_one_by_one", no_fallback)
    for sm in _storm_models(os.environ.get("SCILTL_MATERIAL")):
        tm = sm.transition_matrix
        fast, slow = prism._matrix_entries(tm), row_by_row(tm)
        assert int(fast[0].sum()) == tm.nr_entries
        for x, y in zip(fast, slow, strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y)
