"""Model loaders: Cassandra .POMDP and YAML, the writer's round trip, and validation."""
from __future__ import annotations

import io
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from sciltl.errors import SciltlError, Span
from sciltl.formats import load_model
from sciltl.formats.cassandra import parse_cassandra
from sciltl.formats.yaml_model import dump_yaml, parse_yaml, write_yaml
from sciltl.core.model import Model, obs_from_dense
from sciltl.core.validate import validate_model
from sciltl.testing.dense import dense_O

DATA = Path(__file__).parent / "data"


def dense_T(m: Model, a: int) -> np.ndarray:
    """Action ``a``'s transition matrix as a dense (S, S) array."""
    T = np.zeros((m.n_states, m.n_states))
    for s in range(m.n_states):
        lo, hi = m.T_indptr[a, s], m.T_indptr[a, s + 1]
        T[s, m.T_indices[a][lo:hi]] += m.T_probs[a][lo:hi]
    return T


def error_of(fn, *args) -> SciltlError:
    """The SciltlError that ``fn(*args)`` must raise."""
    with pytest.raises(SciltlError) as ei:
        fn(*args)
    return ei.value


def where(err: SciltlError, k: int = 0) -> tuple[int, int]:
    """(line, column) of the ``k``-th diagnostic."""
    sp = err.diagnostics[k].span
    return sp.line, sp.col


# -- material -----------------------------------------------------------------------------------
def _material() -> Path:
    root = os.environ.get("SCILTL_MATERIAL")
    if not root:
        pytest.skip("SCILTL_MATERIAL is not set "
                    "(point it at shared/material to test the .POMDP corpus)")
    return Path(root) / "pomdp"


def _sources_table() -> list[tuple[str, int, int, int]]:
    rows = []
    for line in (_material() / "SOURCES.md").read_text().splitlines():
        # A row of SOURCES.md: | file | bytes | blob sha1 | S | A | Z | ...
        m = re.match(r"\|\s*(\S+\.POMDP)\s*\|\s*\d+\s*\|\s*\w+\s*"
                     r"\|\s*(\d+)\s*\|\s*(\d+)\s*\|\s*(\d+)\s*\|", line)
        if m:
            rows.append((m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(4))))
    return rows


def test_material_loads_with_listed_counts():
    rows = _sources_table()
    files = sorted(p.name for p in _material().glob("*.POMDP"))
    assert sorted(r[0] for r in rows) == files and files
    for fname, S, A, Z in rows:
        # CPU seconds of this thread, not the wall clock of a shared machine (nor the process's
        # CPU time, which counts the threads earlier tests left running: 1.02 s once for mit)
        t0 = time.thread_time()
        m = load_model(_material() / fname)
        assert (m.n_states, m.n_actions, m.n_obs) == (S, A, Z), fname
        assert time.thread_time() - t0 < 1.0, fname
        assert m.name == fname[: -len(".POMDP")]


def test_material_tiger_by_hand():
    m = load_model(_material() / "tiger.95.POMDP")
    assert m.var_names == ("state",) and m.domains == (("tiger-left", "tiger-right"),)
    assert m.actions == ("listen", "open-left", "open-right")
    assert m.observations == ("tiger-left", "tiger-right")
    li, ol, orr = 0, 1, 2
    np.testing.assert_array_equal(dense_T(m, li), np.eye(2))
    np.testing.assert_array_equal(dense_T(m, ol), np.full((2, 2), 0.5))
    np.testing.assert_array_equal(dense_T(m, orr), np.full((2, 2), 0.5))
    np.testing.assert_array_equal(dense_O(m)[li], [[0.85, 0.15], [0.15, 0.85]])
    np.testing.assert_array_equal(dense_O(m)[ol], np.full((2, 2), 0.5))
    np.testing.assert_array_equal(m.init, [0.5, 0.5])
    assert m.meta["discount"] == 0.95 and m.meta["values"] == "reward"


def test_material_details():
    mat = _material()
    net = load_model(mat / "network.POMDP")          # no start: uniform; values on next lines
    np.testing.assert_allclose(net.init, np.full(7, 1 / 7))
    assert dense_T(net, net.actions.index("reboot"))[:, 0].tolist() == [1.0] * 7
    paint = load_model(mat / "paint.95.POMDP")       # ':NFL-NBL-PA', T: reject : * row
    T = dense_T(paint, paint.actions.index("reject"))
    assert (T == [0.5, 0.0, 0.0, 0.5]).all()
    concert = load_model(mat / "concert.POMDP")
    assert concert.domains[0] == ("interested", "bored")
    bridge = load_model(mat / "bridge-repair.POMDP")  # names over lines, comments between
    assert bridge.actions[3] == "clean-paint-and-no-inspect"
    assert bridge.observations == tuple("01234")
    d1 = load_model(mat / "1d.POMDP")                 # rows of 0.333333: rescaled, noted
    assert any("rescaled" in n for n in d1.meta["notes"])
    np.testing.assert_allclose(dense_T(d1, 0).sum(axis=1), 1.0, atol=1e-12)
    hall = load_model(mat / "hallway.POMDP")          # numeric: states are the ints 0..59
    assert hall.domains[0] == tuple(range(60)) and hall.actions == tuple("01234")
    for f in mat.glob("*.POMDP"):                     # and every one survives YAML
        m = load_model(f)
        back = parse_yaml(dump_yaml(m), "<rt>", m.name)
        assert_models_equal(m, back)


# -- Cassandra: features ------------------------------------------------------------------------
def test_features_file():
    m = load_model(DATA / "features.POMDP")
    assert m.domains == (("s0", "s1", "s2"),) and m.actions == ("a", "b", "c", "d")
    assert m.observations == ("0", "1", "2")
    assert m.meta["discount"] == 0.9 and m.meta["values"] == "reward"
    np.testing.assert_array_equal(m.init, [0.5, 0.0, 0.5])
    np.testing.assert_array_equal(dense_T(m, 0), np.eye(3))
    np.testing.assert_array_equal(dense_T(m, 1), [[0.2, 0.8, 0], [0, 0, 1], [0.5, 0, 0.5]])
    np.testing.assert_array_equal(dense_T(m, 2), [[0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5]])
    np.testing.assert_array_equal(dense_T(m, 3), [[1 / 3] * 3, [1 / 3] * 3, [0, 0, 1]])
    np.testing.assert_array_equal(dense_O(m)[0], [[1, 0, 0]] * 3)
    np.testing.assert_array_equal(dense_O(m)[1], np.full((3, 3), 1 / 3))
    np.testing.assert_array_equal(dense_O(m)[2], [[1, 0, 0], [0, 0.5, 0.5], [1, 0, 0]])
    np.testing.assert_array_equal(dense_O(m)[3], np.eye(3))
    assert m.meta["notes"] == []


def test_numeric_states_and_rounding():
    m = load_model(DATA / "numeric.POMDP")
    assert m.domains == ((0, 1, 2),) and m.actions == ("0", "1") and m.observations == ("0", "1")
    assert m.init.sum() == pytest.approx(1.0, abs=1e-15)
    assert len(m.meta["notes"]) == 2
    assert m.state_name(2) == "2"


def test_start_forms():
    np.testing.assert_array_equal(load_model(DATA / "start_state.POMDP").init, [0, 1, 0])
    np.testing.assert_array_equal(load_model(DATA / "start_exclude.POMDP").init, [0, 0.5, 0.5, 0])
    base = "states: x y\nactions: go\nobservations: o\n{}\nT: go identity\nO: go uniform\n"
    np.testing.assert_array_equal(parse_cassandra(base.format("start: uniform")).init, [0.5, 0.5])
    np.testing.assert_array_equal(parse_cassandra(base.format("start:\n 0.25\n 0.75")).init,
                                  [0.25, 0.75])
    m = parse_cassandra(base.format("start: 0.5 0.500001"))
    assert m.init.sum() == pytest.approx(1.0, abs=1e-15) and "start vector" in m.meta["notes"][0]
    err = error_of(parse_cassandra, base.format("start: 0.5 0.51"), "s.POMDP")
    assert where(err) == (4, 1) and "0.51" not in err.diagnostics[0].message
    assert "1.01" in err.diagnostics[0].message


def test_override_order_and_mixed_refs():
    text = ("states: u v\nactions: go\nobservations: o\n"
            "T: go : * : * 0.5\nT: go : 1 : v 1.0\nT: go : v : u 0.0\nO: * : * : * 1.0\n")
    m = parse_cassandra(text)
    np.testing.assert_array_equal(dense_T(m, 0), [[0.5, 0.5], [0, 1]])


def test_reset_row():
    text = ("states: u v w\nactions: go\nobservations: o\nstart: 0.2 0.3 0.5\n"
            "T: go identity\nT: go : w reset\nO: go uniform\n")
    np.testing.assert_array_equal(dense_T(parse_cassandra(text), 0)[2], [0.2, 0.3, 0.5])


def test_large_file_is_fast():
    S = 400
    lines = [f"states: {S}", "actions: a b", "observations: 2", "T: * : * : * 0.0",
             "O: * : * : 0 1.0"]
    lines += [f"T: a : {s} : {(s + 1) % S} 1.0" for s in range(S)]
    lines += [f"T: b : {s}\n" + " ".join("1.0" if j == s else "0" for j in range(S))
              for s in range(S)]
    t0 = time.process_time()
    m = parse_cassandra("\n".join(lines))
    assert time.process_time() - t0 < 2.0
    assert m.T_indices[0].size == S and m.T_indices[1].size == S


# -- Cassandra: errors, with their places -------------------------------------------------------
@pytest.mark.parametrize("fname, line, col, words", [
    ("err_bad_row.POMDP", 6, 1, ["T(left, open, ·)", "0.9"]),
    ("err_zero_row.POMDP", 2, 17, ["action open", "state right", "sums to 0"]),
    ("err_unknown_state.POMDP", 4, 20, ["unknown state 'rigth'", "did you mean 'right'"]),
    ("err_bad_start.POMDP", 4, 1, ["initial distribution", "0.9"]),
    ("err_short_matrix.POMDP", 7, 1, ["row 2", "found 2"]),
    ("err_bad_obs.POMDP", 5, 1, ["O(go, a, ·)", "0.6"]),
    ("err_syntax.POMDP", 4, 1, ["'T'", "':'"]),
])
def test_cassandra_errors(fname, line, col, words):
    err = error_of(load_model, DATA / fname)
    d = err.diagnostics[0]
    assert (d.span.line, d.span.col) == (line, col), d.render()
    assert d.span.file == str(DATA / fname)
    for w in words:
        assert w in d.message, d.message


@pytest.mark.parametrize("text, line, col, words", [
    ("states: 2\nactions: a\nobservations: 1\nT: a : 2 : 0 1.0\n", 4, 8, ["index 2", "2 states"]),
    ("states: 2\nactions: a\nobservations: 1\nT: a : x : 0 1.0\n", 4, 8,
     ["unknown state 'x'", "0..1"]),
    ("states: 2\nactions: a\n", 2, 10, ["observations:"]),
    ("states: x x\nactions: a\nobservations: o\n", 1, 11, ["twice"]),
    ("states: x y\nactions: a\nobservations: o\nT: a identity\nO: a uniform\n0.5\n", 6, 1,
     ["unexpected number"]),
    ("states: x y\nactions: a\nobservations: o\nT: a identity\nO: a : x : o\n", 5, 12,
     ["probability"]),
    ("states: x y\nactions: a\nobservations: o\nT: a identity\nO: a uniform\nR: a : x : y 1 2\n",
     6, 16, ["unexpected number"]),
    ("states: x y\nactions: a\nobservations: o\nT: a identity\nO: a uniform\nstates: 3\n", 6, 1,
     ["before"]),
    ("states: x y\nactions: a\nobservations: o\nT: a : x -0.5 1.5\nO: a uniform\n", 4, 1, ["-0.5"]),
    ("", 1, 1, ["empty"]),
    ("states: x\nvalues: money\n", 2, 9, ["reward"]),
])
def test_cassandra_error_strings(text, line, col, words):
    err = error_of(parse_cassandra, text, "m.POMDP")
    d = err.diagnostics[0]
    assert (d.span.line, d.span.col) == (line, col), d.render()
    for w in words:
        assert w in d.message, d.message


def test_all_problems_reported_together():
    text = ("states: x y\nactions: a b\nobservations: o p\nT: a : x 0.5 0.4\nT: a : y 1 0\n"
            "T: b identity\nO: * uniform\nO: b : y 0.2 0.2\n")
    err = error_of(parse_cassandra, text, "m.POMDP")
    msgs = [d.message for d in err.diagnostics]
    assert len(msgs) == 2 and "T(x, a, ·)" in msgs[0] and "O(b, y, ·)" in msgs[1]
    assert [where(err, k) for k in range(2)] == [(4, 1), (8, 1)]


# -- load_model ---------------------------------------------------------------------------------
def test_load_model_file_errors(tmp_path):
    assert "no such model file" in str(error_of(load_model, tmp_path / "nope.yaml"))
    (tmp_path / "m.json").write_text("{}")
    assert "unknown model file type" in str(error_of(load_model, tmp_path / "m.json"))
    (tmp_path / "bin.POMDP").write_bytes(b"\xff\xfe\x00")
    assert "text file" in str(error_of(load_model, tmp_path / "bin.POMDP"))
    (tmp_path / "d.yaml").mkdir()
    assert "directory" in str(error_of(load_model, tmp_path / "d.yaml"))
    (tmp_path / "lower.pomdp").write_text((DATA / "start_state.POMDP").read_text())
    assert load_model(tmp_path / "lower.pomdp").n_states == 3


# -- YAML ---------------------------------------------------------------------------------------
def test_yaml_tiny():
    m = load_model(DATA / "tiny.yaml")
    assert m.name == "corridor" and m.var_names == ("pos", "door")
    assert m.domains == ((0, 1, 2), ("open", "shut")) and m.observations == ("on", "off")
    assert m.values.tolist() == [[0, 0], [0, 1], [1, 0], [1, 1], [2, 0], [2, 1]]
    np.testing.assert_array_equal(m.init, [0.5, 0.5, 0, 0, 0, 0])
    left, right, wait = 0, 1, 2
    assert dense_T(m, left)[2].tolist() == [1, 0, 0, 0, 0, 0]
    np.testing.assert_array_equal(dense_T(m, wait), np.eye(6))          # the '*' rows
    assert dense_T(m, right)[0].tolist() == [0.1, 0, 0.9, 0, 0, 0]       # own row replaces '*'
    assert dense_T(m, right)[1].sum() == 0 and not m.available[right, 1]
    assert dense_T(m, right)[3].tolist() == [0, 0, 0, 1, 0, 0]           # '*' row kept
    assert dense_O(m)[wait, 4].tolist() == [1, 0] and dense_O(m)[left, 4].tolist() == [0.75, 0.25]
    assert m.meta["author"] == "tests"


def test_yaml_names_and_packed():
    m = load_model(DATA / "names.yaml")
    assert m.var_names == ("state",) and m.domains == (("tiger-left", "tiger-right"),)
    assert m.name == "names"
    np.testing.assert_array_equal(dense_T(m, 0), np.eye(2))
    np.testing.assert_array_equal(dense_O(m)[0], [[0.85, 0.15], [0.15, 0.85]])
    np.testing.assert_array_equal(dense_O(m)[1], np.full((2, 2), 0.5))


@pytest.mark.parametrize("fname, line, col, words", [
    ("yerr_bad_row.yaml", 9, 5, ["T(b, go, ·)", "0.9"]),
    ("yerr_unknown.yaml", 8, 9, ["unknown state 'c'"]),
    ("yerr_packed.yaml", 8, 5, ["to", "'7'"]),
    ("yerr_syntax.yaml", 3, 13, ["YAML syntax"]),
    ("yerr_keys.yaml", 5, 1, ["unknown key 'transition'", "did you mean 'transitions'"]),
])
def test_yaml_errors(fname, line, col, words):
    err = error_of(load_model, DATA / fname)
    d = err.diagnostics[0]
    assert (d.span.line, d.span.col) == (line, col), d.render()
    for w in words:
        assert w in d.message, d.message


_Y = """states: [a, b]
actions: [go]
observations: [o, p]
initial: {INIT}
transitions:
  go:
  - [a, a, 1.0]
  - [b, b, 1.0]
observation:
  '*':
  - [a, o, 1.0]
  - [b, {OBS}, 1.0]
"""


@pytest.mark.parametrize("init, obs, line, col, words", [
    ("{a: 0.6, b: 0.6}", "o", 4, 10, ["initial distribution", "1.2"]),
    ("[[a, 1.0], [a, 0.0]]", "o", 4, 22, ["twice"]),
    ("[[a, x]]", "o", 4, 15, ["probability", "'x'"]),
    ("uniform", "q", 12, 9, ["unknown observation 'q'"]),
    ("[[2, 1.0]]", "o", 4, 12, ["index 2"]),
    ("{a: -0.5, b: 1.5}", "o", 4, 14, ["-0.5"]),
])
def test_yaml_error_strings(init, obs, line, col, words):
    err = error_of(parse_yaml, _Y.replace("{INIT}", init).replace("{OBS}", obs), "m.yaml")
    d = err.diagnostics[0]
    assert (d.span.line, d.span.col) == (line, col), d.render()
    for w in words:
        assert w in d.message, d.message


def test_yaml_duplicate_and_unavailable_conflict():
    y = (_Y.replace("{INIT}", "uniform").replace("{OBS}", "o")
         .replace("  - [b, b, 1.0]\n", "  - [b, b, 1.0]\n  - [b, b, 0.0]\n"))
    err = error_of(parse_yaml, y, "m.yaml")
    assert "given twice" in err.diagnostics[0].message and where(err) == (9, 5)
    y = _Y.replace("{INIT}", "uniform").replace("{OBS}", "o") + "unavailable: [[go, b]]\n"
    err = error_of(parse_yaml, y, "m.yaml")
    assert "unavailable" in err.diagnostics[0].message and where(err) == (8, 5)


def test_yaml_large_model_is_fast(tmp_path):
    n = 16  # 65536 states, like the biggest drone grids
    vals = np.indices([n] * 4).reshape(4, -1).T.astype(np.int32)
    S, A = len(vals), 5
    indptr = np.tile(np.arange(0, 4 * S + 1, 4, dtype=np.int64), (A, 1))
    idx = [(np.arange(4 * S, dtype=np.int32) * (a + 1)) % S for a in range(A)]
    prob = [np.full(4 * S, 0.25) for _ in range(A)]
    # Every state shows `None`: one observation entry per (action, state).
    O_indptr = np.tile(np.arange(S + 1, dtype=np.int64), (A, 1))
    O_indices = [np.full(S, 4, np.int32) for _ in range(A)]
    O_probs = [np.ones(S) for _ in range(A)]
    init = np.zeros(S)
    init[:256] = 1 / 256
    m = Model("big", ("dx", "dy", "tx", "ty"), (tuple(range(n)),) * 4, vals, tuple("NSEWX"),
              ("SW", "NW", "NE", "SE", "None"), indptr, idx, prob, O_indptr, O_indices, O_probs,
              init)
    validate_model(m)
    write_yaml(m, tmp_path / "big.yaml")
    t0 = time.process_time()
    back = load_model(tmp_path / "big.yaml")
    assert time.process_time() - t0 < 5.0
    assert_models_equal(m, back)


# -- round trip ---------------------------------------------------------------------------------
def assert_models_equal(a: Model, b: Model) -> None:
    """Same names, same arrays with the same dtypes, same meta apart from ``source``."""
    assert (a.name, a.var_names, a.domains, a.actions, a.observations) == \
           (b.name, b.var_names, b.domains, b.actions, b.observations)
    for x, y in [(a.values, b.values), (a.T_indptr, b.T_indptr), (a.O_indptr, b.O_indptr),
                 (a.init, b.init)]:
        assert x.dtype == y.dtype and np.array_equal(x, y)
    for x, y in zip(a.T_indices + a.T_probs + a.O_indices + a.O_probs,
                    b.T_indices + b.T_probs + b.O_indices + b.O_probs, strict=True):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    assert (a.available is None) == (b.available is None)
    if a.available is not None:
        assert np.array_equal(a.available, b.available)
    def strip(d: dict) -> dict:
        return {k: v for k, v in d.items() if k != "source"}
    assert strip(a.meta) == strip(b.meta)


hyp = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402

_NAMES = st.sampled_from(["a", "b", "on", "off", "yes", "no", "null", "None", "true", "1", "01",
                          "-2", "1e5", "0.5", "x y", "*", "#c", "a:b", "[", "é", "'q'",
                          "tiger-left", "~"])


@st.composite
def models(draw) -> Model:
    """Small valid models whose names are chosen to trip the YAML quoting rules."""
    V = draw(st.integers(1, 3))
    var_names = tuple(f"v{k}" for k in range(V))
    domains = []
    for _ in range(V):
        if draw(st.booleans()):
            lo = draw(st.integers(-3, 3))
            domains.append(tuple(range(lo, lo + draw(st.integers(1, 3)))))
        else:
            vals = draw(st.lists(st.one_of(_NAMES, st.integers(-5, 5)),
                                 min_size=1, max_size=3, unique=True))
            domains.append(tuple(vals))
    full = np.indices([len(d) for d in domains]).reshape(V, -1).T
    if draw(st.booleans()):
        values = full.astype(np.int32)
    else:
        pick = draw(st.lists(st.integers(0, len(full) - 1),
                             min_size=1, max_size=len(full), unique=True))
        values = full[pick].astype(np.int32)
    S = len(values)
    actions = tuple(draw(st.lists(_NAMES, min_size=1, max_size=3, unique=True)))
    observations = tuple(draw(st.lists(_NAMES, min_size=1, max_size=3, unique=True)))
    A, Z = len(actions), len(observations)
    floats = st.floats(0.01, 1.0)
    available = None
    if draw(st.booleans()):
        flags = draw(st.lists(st.booleans(), min_size=A * S, max_size=A * S))
        available = np.array(flags).reshape(A, S)
        available[0] = True
    indptr = np.zeros((A, S + 1), np.int64)
    T_indices, T_probs = [], []
    for a in range(A):
        idx, prb = [], []
        for s in range(S):
            if available is None or available[a, s]:
                # Unsorted on purpose: the loader must keep a row's order as written.
                succ = draw(st.permutations(range(S)))[: draw(st.integers(1, S))]
                w = np.array([draw(floats) for _ in succ])
                idx += list(succ)
                prb += (w / w.sum()).tolist()
            indptr[a, s + 1] = len(idx)
        T_indices.append(np.array(idx, np.int32))
        T_probs.append(np.array(prb, np.float64))
    O = np.array([[draw(floats) for _ in range(Z)] for _ in range(A * S)]).reshape(A, S, Z)
    O[O < 0.3] = 0.0
    O[..., 0] += 0.1
    O /= O.sum(axis=2, keepdims=True)
    if draw(st.booleans()):
        O[:] = O[0]
    init = np.array([draw(floats) for _ in range(S)])
    init[init < 0.5] = 0.0
    init[0] += 1.0
    init /= init.sum()
    meta = draw(st.sampled_from([{}, {"discount": 0.95, "notes": ["x"], "flag": True,
                                      "none": None}]))
    o = obs_from_dense(O)
    return Model(draw(_NAMES), var_names, tuple(domains), values, actions, observations, indptr,
                 T_indices, T_probs, o["O_indptr"], o["O_indices"], o["O_probs"], init,
                 available, meta)


@settings(max_examples=150, deadline=None)
@given(models(), st.booleans())
def test_yaml_round_trip(m, packed):
    validate_model(m)
    buf = io.StringIO()
    write_yaml(m, buf, packed=packed)
    back = parse_yaml(buf.getvalue(), "<rt>", "default")
    assert_models_equal(m, back)


def test_write_to_path_and_load(tmp_path):
    m = load_model(DATA / "tiny.yaml")
    write_yaml(m, tmp_path / "out.yml")
    assert_models_equal(m, load_model(tmp_path / "out.yml"))


# -- validate_model directly --------------------------------------------------------------------
def _two_state(**kw) -> Model:
    base = dict(name="m", var_names=("state",), domains=(("x", "y"),),
                values=np.array([[0], [1]], np.int32), actions=("a", "b"), observations=("o",),
                T_indptr=np.array([[0, 1, 2], [0, 1, 2]], np.int64),
                T_indices=[np.array([0, 1], np.int32), np.array([1, 0], np.int32)],
                T_probs=[np.array([1.0, 1.0]), np.array([1.0, 1.0])],
                **obs_from_dense(np.ones((2, 2, 1))), init=np.array([0.5, 0.5]))
    base.update(kw)
    return Model(**base)


def test_validate_unavailable_rows_and_problems():
    validate_model(_two_state())
    empty = dict(T_indptr=np.array([[0, 1, 2], [0, 1, 1]], np.int64),
                 T_indices=[np.array([0, 1], np.int32), np.array([1], np.int32)],
                 T_probs=[np.array([1.0, 1.0]), np.array([1.0])])
    err = error_of(validate_model, _two_state(**empty))
    assert "no transitions for action b in state y" in err.diagnostics[0].message
    validate_model(_two_state(**empty, available=np.array([[True, True], [True, False]])))
    err = error_of(validate_model, _two_state(init=np.array([np.nan, 1.0]),
                                              **obs_from_dense(np.full((2, 2, 1), 0.5))))
    msgs = " | ".join(d.message for d in err.diagnostics)
    assert "initial probability of state x is nan" in msgs and msgs.count("O(") == 4
    dup = dict(T_indptr=np.array([[0, 2, 3], [0, 1, 2]], np.int64),
               T_indices=[np.array([0, 0, 1], np.int32), np.array([1, 0], np.int32)],
               T_probs=[np.array([0.5, 0.5, 1.0]), np.array([1.0, 1.0])])
    assert "twice" in str(error_of(validate_model, _two_state(**dup)))
    spans = {("init", -1, -1): Span("f", 3, 4, 3, 9)}
    err = error_of(validate_model, _two_state(init=np.array([0.5, 0.6])), spans)
    assert where(err) == (3, 4)
    with pytest.raises(ValueError):
        validate_model(_two_state(init=np.ones(3)))


def test_validate_caps_the_list():
    S = 100
    m = Model("m", ("state",), (tuple(range(S)),), np.arange(S, dtype=np.int32)[:, None],
              ("a",), ("o",), np.zeros((1, S + 1), np.int64), [np.zeros(0, np.int32)],
              [np.zeros(0)], **obs_from_dense(np.ones((1, S, 1))), init=np.full(S, 1 / S))
    err = error_of(validate_model, m)
    assert len(err.diagnostics) == 21 and "80 more transition rows" in err.diagnostics[-1].message


def test_doc_example_loads():
    text = (Path(__file__).parent.parent / "docs" / "model-yaml.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", text, re.S)
    m = parse_yaml(blocks[0], "doc.yaml")
    assert m.name == "corridor" and m.n_states == 6 and not m.available[1, 1]


def test_a_yaml_key_given_twice_is_an_error_at_its_place(tmp_path):
    # YAML loaders keep the last of two equal keys silently; a model file whose second
    # `name:` (or `transitions:`) replaced the first would not be the model it shows.
    from sciltl.formats import load_model

    f = tmp_path / "dup.yaml"
    f.write_text("name: m\nstates: [a]\nactions: [go]\nobservations: [o]\n"
                 "initial:\n  - [a, 1.0]\ntransitions:\n  go:\n    - [a, a, 1.0]\n"
                 "  go:\n    - [a, a, 1.0]\nobservation:\n  - ['*', a, o, 1.0]\n")
    with pytest.raises(SciltlError) as e:
        load_model(f)
    d = e.value.diagnostics[0]
    assert "the key 'go' is given twice in one mapping (first at line 8)" in d.message
    assert d.span is not None and d.span.line == 10
    # A key merged in with `<<` may still be overridden, as YAML means it.
    g = tmp_path / "merge.yaml"
    g.write_text("name: m\nstates: [a]\nactions: [go]\nobservations: [o]\n"
                 "initial:\n  - [a, 1.0]\nbase: &b {go: [[a, a, 0.5]]}\n"
                 "transitions:\n  <<: *b\n  go:\n    - [a, a, 1.0]\n"
                 "observation:\n  - ['*', a, o, 1.0]\n")
    with pytest.raises(SciltlError, match="unknown key 'base'"):
        load_model(g)      # the merge itself is read; only the unknown key is refused
