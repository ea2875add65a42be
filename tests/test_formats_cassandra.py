"""The ``.POMDP`` reader and writer: read -> write -> read gives the same arrays bit for bit
(every shared ``.POMDP`` file and ours), rewards kept as the file says them, ``sciltlc model
export --to pomdp`` on sciltl's own (factored) models; the observation table read into its
non-zeros with the format's overriding (the last write wins, wildcards included) and the bits a
dense table gave, its memory following the non-zeros."""
from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest

from sciltl.cli import main
from sciltl.compiler.check.checker import check_file
from sciltl.core.model import Model
from sciltl.formats import load_model
from sciltl.formats.cassandra import _pairwise_sums, load_cassandra, parse_cassandra
from sciltl.formats.cassandra_write import DEFAULT_DISCOUNT, write_cassandra
from sciltl.testing.dense import dense_O

from conftest import EXAMPLES, ROOT

_MAT = os.environ.get("SCILTL_MATERIAL")
SHARED = sorted(Path(_MAT).rglob("*.POMDP")) if _MAT and Path(_MAT).is_dir() else []
OURS = sorted((ROOT / "tests" / "data").glob("[!e]*.POMDP")) + [EXAMPLES / "models" /
                                                                  "corridor.POMDP"]


def arrays(m: Model) -> dict[str, object]:
    """What two models must agree on: names, domains, states, T and O (CSR), the initial
    belief."""
    return {"names": (m.var_names, m.domains, m.actions, m.observations), "values": m.values,
            "init": m.init, "T_indptr": m.T_indptr, "O_indptr": m.O_indptr,
            **{f"T{a}": (m.T_indices[a], m.T_probs[a]) for a in range(m.n_actions)},
            **{f"O{a}": (m.O_indices[a], m.O_probs[a]) for a in range(m.n_actions)}}


def assert_same_arrays(m1: Model, m2: Model) -> None:
    """Exactly equal (bit for bit) in everything ``arrays`` lists."""
    x1, x2 = arrays(m1), arrays(m2)
    assert x1.keys() == x2.keys()
    for k, v in x1.items():
        if isinstance(v, tuple) and k != "names":
            assert all(np.array_equal(p, q) for p, q in zip(v, x2[k])), k   # type: ignore
        else:
            assert np.array_equal(v, x2[k]) if k != "names" else v == x2[k], k


def _round_trip(path: Path) -> tuple[Model, Model, str]:
    m = load_cassandra(path)
    buf = io.StringIO()
    write_cassandra(m, buf)
    text = buf.getvalue()
    return m, parse_cassandra(text, "written.POMDP", m.name), text


def _check(path: Path) -> None:
    m, m2, text = _round_trip(path)
    assert_same_arrays(m, m2)
    assert m.meta["rewards"] == m2.meta["rewards"]
    # A file without them gets the defaults written out.
    assert m2.meta["discount"] == (DEFAULT_DISCOUNT if m.meta["discount"] is None
                                   else m.meta["discount"])
    assert m2.meta["values"] == (m.meta["values"] or "reward")
    assert not m2.meta["notes"]   # nothing needed rescaling: the numbers are exact
    # Sparse: no zero probability is written.
    assert not any(line.split()[-1] in ("0.0", "0") for line in text.splitlines()
                   if line[:2] in ("T:", "O:"))


@pytest.mark.parametrize("path", SHARED or [None], ids=lambda p: p.name if p else "none")
def test_every_shared_pomdp_file_round_trips(path, material):
    assert path is not None, f"no .POMDP file under {material}"
    _check(path)


@pytest.mark.parametrize("path", OURS, ids=lambda p: p.name)
def test_our_pomdp_files_round_trip(path):
    _check(path)


def test_rewards_keep_their_order_and_wildcards():
    # features.POMDP: a wildcard, a row with zeros that override it, a row over observations,
    # and a wildcard observation; a later entry overrides an earlier one element by element.
    m = load_cassandra(ROOT / "tests" / "data" / "features.POMDP")
    r = m.meta["rewards"]
    assert r[0] == [None, None, None, None, -1.0]
    # "R: a : s0 : * 0 0 0": three zeros, kept because the wildcard before them covers them.
    assert r[1:4] == [[0, 0, None, o, 0.0] for o in range(3)]


def test_a_zero_reward_nothing_covers_is_not_kept():
    text = ("states: 2\nactions: 1\nobservations: 1\nT: 0 identity\nO: 0 uniform\n"
            "R: 0 : 0 : 0 : 0 0.0\nR: 0 : 1 : * : * 2.5\nR: 0 : 1 : 1 : 0 0\n")
    m = parse_cassandra(text)
    # The first zero says nothing; the last one overrides the wildcard before it.
    assert m.meta["rewards"] == [[0, 1, None, None, 2.5], [0, 1, 1, 0, 0.0]]


def test_start_forms():
    head, body = "states: a b c\nactions: x\nobservations: o\n", "T: x identity\nO: x uniform\n"
    for start, want in (("start: b\n", "start: b"), ("start include: a c\n", "start include: a c"),
                        ("start: 0.2 0.3 0.5\n", "start: 0.2 0.3 0.5"), ("", "start: uniform")):
        m = parse_cassandra(head + start + body)
        buf = io.StringIO()
        write_cassandra(m, buf)
        assert want + "\n" in buf.getvalue()
        assert np.array_equal(parse_cassandra(buf.getvalue()).init, m.init)


def test_numbers_keep_a_decimal_point_and_their_value():
    # pomdp-solve reads a probability as digits '.' digits [exponent]: 1e-05 must be 1.0e-05.
    m = parse_cassandra("states: 2\nactions: 1\nobservations: 1\nstart: 0.99999 1e-05\n"
                        "T: 0 : 0 : 0 0.9999999\nT: 0 : 0 : 1 1e-7\nT: 0 : 1 : 1 1\n"
                        "O: 0 uniform\n")
    buf = io.StringIO()
    write_cassandra(m, buf)
    text = buf.getvalue()
    assert "start: 0.99999 1.0e-05\n" in text and "T: 0 : 0 : 1 1.0e-07\n" in text
    assert_same_arrays(parse_cassandra(text), m)


def test_numbered_states_with_one_start_state_write_include():
    # "start: 2" would be read as the first number of a vector over numbered states.
    m = parse_cassandra("states: 3\nactions: 1\nobservations: 1\nstart: 0 0 1\n"
                        "T: 0 identity\nO: 0 uniform\n")
    buf = io.StringIO()
    write_cassandra(m, buf)
    assert "start include: 2\n" in buf.getvalue()
    assert np.array_equal(parse_cassandra(buf.getvalue()).init, m.init)


@pytest.mark.parametrize("name", ["patrol", "rover", "corridor", "tiger"])
def test_export_of_a_sciltl_model(name, tmp_path, capsys):
    out = tmp_path / f"{name}.POMDP"
    assert main(["model", "export", str(EXAMPLES / f"{name}.sciltl"), "-o", str(out)]) == 0
    m = check_file(EXAMPLES / f"{name}.sciltl").model
    back = load_model(out)
    assert back.n_states == m.n_states and back.observations == m.observations
    assert np.array_equal(back.init, m.init) and np.array_equal(dense_O(back), dense_O(m))
    for a in range(m.n_actions):
        for s in range(m.n_states):
            lo, hi = m.T_indptr[a, s], m.T_indptr[a, s + 1]
            blo, bhi = back.T_indptr[a, s], back.T_indptr[a, s + 1]
            if hi == lo:   # an unavailable action: a self-loop in the file
                assert back.T_indices[a][blo:bhi].tolist() == [s]
                continue
            assert np.array_equal(m.T_indices[a][lo:hi], back.T_indices[a][blo:bhi])
            assert np.array_equal(m.T_probs[a][lo:hi], back.T_probs[a][blo:bhi])
    # Factored states are named after their values, in the model's order.
    if len(m.var_names) > 1:
        v0 = m.var_names[0]
        assert back.domains[0][0].startswith(f"{v0}{m.domains[0][m.values[0, 0]]}_")
    err = capsys.readouterr().err
    assert "note: the model has no rewards" in err and f"wrote {out}" in err


def test_names_that_are_not_identifiers_become_numbers(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("name: m\nvariables: {x: {min: 1, max: 2}}\nstates: product\n"
                 "actions: ['go on', uniform]\nobservations: [o]\ninitial: [[0, 1.0]]\n"
                 "transitions: {'*': [[0, 1, 1.0], [1, 1, 1.0]]}\n"
                 "observation: {'*': [[0, o, 1.0], [1, o, 1.0]]}\n")
    m = load_model(f)
    buf = io.StringIO()
    notes = write_cassandra(m, buf, discount=0.9)
    text = buf.getvalue()
    assert "states: 2\n" in text and "actions: 2\n" in text and "discount: 0.9\n" in text
    assert "# action 0: 'go on'" in text
    assert any("actions are numbered" in n for n in notes)
    assert any("`x` is not named" in n for n in notes)
    back = parse_cassandra(text)
    assert back.actions == ("0", "1")
    assert np.array_equal(dense_O(back), dense_O(m)) and np.array_equal(back.init, m.init)


def test_export_format_options(tmp_path, capsys):
    src = str(EXAMPLES / "corridor.sciltl")
    assert main(["model", "export", src, "--to", "pomdp"]) == 0
    assert "\nT: " in capsys.readouterr().out
    assert main(["model", "export", src]) == 0            # stdout: YAML, as before
    assert capsys.readouterr().out.startswith("# sciltl explicit POMDP model")
    assert main(["model", "export", src, "--to", "yaml", "-o", str(tmp_path / "x.POMDP")]) == 2
    assert "the suffix says pomdp" in capsys.readouterr().err
    assert main(["model", "export", src, "--discount", "0.5"]) == 2
    assert main(["model", "export", src, "--discount", "0.5", "-o",
                 str(tmp_path / "x.pomdp")]) == 0
    assert (tmp_path / "x.pomdp").read_text().count("discount: 0.5\n") == 1


# -- the observation table: the format's overriding, read into the non-zeros ---------------------

def test_later_observation_entries_override_earlier_ones():
    text = ("states: 3\nactions: 2\nobservations: 3\nT: * identity\n"
            "O: * : * : * 0.5\n"           # every entry, both actions
            "O: * uniform\n"                # replaces both matrices
            "O: 0 identity\n"               # replaces action 0's: zeros off the diagonal
            "O: 1 : 0 1 0 0\n"              # a row: its zeros override the uniform
            "O: 1 : 1 : * 0.0\n"            # zeros over a whole row clear it ...
            "O: 1 : 1 : 2 1.0\n"            # ... and one entry refills it
            "O: 1 : 2 : 0 0.5\nO: 1 : 2 : 1 0.5\nO: 1 : 2 : 2 0\n"   # an explicit zero
            "O: 0 : * : 0 0.0\nO: 0 : 0 : 0 1\n")   # a wildcard zero, then one entry back
    m = parse_cassandra(text)
    want = np.array([[[1, 0, 0], [0, 1, 0], [0, 0, 1]],
                     [[1, 0, 0], [0, 0, 1], [0.5, 0.5, 0]]])
    assert np.array_equal(dense_O(m), want)
    # Only the non-zeros are stored: a zero written explicitly leaves no entry.
    assert m.obs_nnz == 7
    assert m.obs_row(1, 2)[0].tolist() == [0, 1] and m.obs_row(1, 0)[0].tolist() == [0]
    assert all((p > 0).all() for p in m.O_probs)


def _dense_reading(A: int, S: int, Z: int, ops: list[tuple]) -> np.ndarray:
    """The observation table as the reader built it when it was dense: every entry written
    into an (A, S, Z) array in file order, then the rows within RENORM_TOL rescaled."""
    O = np.zeros((A, S, Z))

    def sel(x: int | None) -> slice | int:
        return slice(None) if x is None else x

    for op in ops:
        if op[0] == "entry":
            O[sel(op[1]), sel(op[2]), sel(op[3])] = op[4]
        elif op[0] == "row":
            O[sel(op[1]), sel(op[2]), :] = 1.0 / Z if isinstance(op[3], str) else op[3]
        elif isinstance(op[3], np.ndarray):
            O[sel(op[1])] = op[3]
        else:
            O[sel(op[1])] = 1.0 / Z if op[3] == "uniform" else np.eye(S)
    osum = O.sum(axis=2)
    dev = np.abs(osum - 1.0)
    fix = (dev <= 1e-5) & (dev > 1e-9) & (O >= 0).all(axis=2)
    O[fix] /= osum[fix][:, None]
    return O


def _random_reading(rng: np.random.Generator) -> tuple[int, int, int, list[tuple], str]:
    """A random file's observation entries of every form, as operations and as text."""
    S, A = int(rng.integers(1, 6)), int(rng.integers(1, 4))
    Z = int(rng.choice([1, 2, 3, 8, 9, 17, 129, 300])) if rng.random() < 0.8 else S
    lines = [f"states: {S}", f"actions: {A}", f"observations: {Z}", "T: * identity"]
    ops: list[tuple] = []

    def ref(n: int) -> int | None:
        return None if rng.random() < 0.3 else int(rng.integers(n))

    def lab(x: int | None) -> str:
        return "*" if x is None else str(x)

    def row() -> np.ndarray:
        v = np.zeros(Z)
        at = rng.choice(Z, int(rng.integers(1, min(Z, 150) + 1)), replace=False)
        w = rng.random(at.size)
        v[at] = np.round(w / w.sum(), int(rng.choice([3, 6, 7, 17])))
        return v

    def nums(v: np.ndarray) -> str:
        return " ".join(repr(float(x)) if x else "0" for x in v)

    for _ in range(int(rng.integers(1, 10))):
        a, s, kind = ref(A), ref(S), rng.random()
        if kind < 0.4:
            o = ref(Z)
            p = float(rng.choice([0.0, 0.0, 1.0, 0.5, 0.333333, 0.1]))
            ops.append(("entry", a, s, o, p))
            lines.append(f"O: {lab(a)} : {lab(s)} : {lab(o)} {p!r}")
        elif kind < 0.6:
            v = row()
            ops.append(("row", a, s, v))
            lines.append(f"O: {lab(a)} : {lab(s)} {nums(v)}")
        elif kind < 0.7:
            ops.append(("row", a, s, "uniform"))
            lines.append(f"O: {lab(a)} : {lab(s)} uniform")
        elif kind < 0.8 or (kind < 0.9 and S != Z):
            ops.append(("matrix", a, None, "uniform"))
            lines.append(f"O: {lab(a)} uniform")
        elif kind < 0.9:
            ops.append(("matrix", a, None, "identity"))
            lines.append(f"O: {lab(a)} identity")
        else:
            mat = np.stack([row() for _ in range(S)])
            ops.append(("matrix", a, None, mat))
            lines += [f"O: {lab(a)}"] + [nums(r) for r in mat]
    return A, S, Z, ops, "\n".join(lines) + "\n"


def test_the_observation_table_has_the_bits_of_the_dense_reading():
    """Random files with every form of O: entry, overriding each other: the sparse table is the
    dense one, bit for bit (rows rescaled within RENORM_TOL included), or the file is refused
    where the dense table had a row that is not a distribution."""
    from sciltl.errors import SciltlError
    rng = np.random.default_rng(25)
    loaded = rescaled = 0
    for _ in range(400):
        A, S, Z, ops, text = _random_reading(rng)
        want = _dense_reading(A, S, Z, ops)
        try:
            m = parse_cassandra(text)
        except SciltlError:
            assert (np.abs(want.sum(axis=2) - 1.0) > 1e-9).any() or (want < 0).any(), text
            continue
        loaded += 1
        rescaled += any("observation rows" in n for n in m.meta["notes"])
        got = dense_O(m)
        assert got.tobytes() == want.tobytes(), text
        assert all((p != 0).all() for p in m.O_probs)
    assert loaded > 40 and rescaled > 5, (loaded, rescaled)


@pytest.mark.parametrize("Z", [1, 5, 8, 9, 64, 127, 128, 129, 300, 1000, 8193, 65536])
def test_row_sums_from_the_non_zeros_have_the_dense_sums_bits(Z):
    # numpy sums a row pairwise, so the order of the additions depends on where the non-zeros
    # are: the sums from the non-zeros alone must still be the dense rows' sums, bit for bit.
    rng = np.random.default_rng(Z)
    R = max(1, min(300, 2_000_000 // Z))
    dense = np.zeros((R, Z))
    for r in range(R):
        at = rng.random(Z) < float(rng.choice([0.01, 0.1, 0.5, 1.0]))
        dense[r, at] = rng.random(int(at.sum())) * float(rng.choice([1e-3, 1.0, 1e3]))
    row, col = np.nonzero(dense)
    rows, sums = _pairwise_sums(row, col, dense[row, col], 0, Z)
    assert np.array_equal(rows, np.flatnonzero(dense.any(axis=1)))
    assert sums.tobytes() == dense.sum(axis=1)[rows].tobytes()


def _sparse_file(S: int, Z: int) -> str:
    # Every row one observation, through wildcards, an override and a wildcard zero.
    return (f"states: {S}\nactions: 4\nobservations: {Z}\nT: * identity\n"
            "O: * : * : 0 1.0\nO: 1 : * : 0 0.0\nO: 1 : * : 1 1.0\n")


def test_a_sparse_model_past_the_old_dense_limit_loads():
    # 20,000 states x 4 actions x 100 observations = 8,000,000 entries, past the old limit of
    # 4,194,304 on A·S·Z; 80,000 non-zeros, each written as its own line.
    S, A, Z = 20000, 4, 100
    obs = [[(7 * s + a) % Z for s in range(S)] for a in range(A)]
    text = (f"states: {S}\nactions: {A}\nobservations: {Z}\nT: * identity\n"
            + "".join(f"O: {a} : {s} : {obs[a][s]} 1.0\n" for a in range(A) for s in range(S)))
    m = parse_cassandra(text, "big.POMDP")
    assert m.obs_nnz == A * S
    # 12 bytes an entry (an int32 observation, a float64) and 8 a row pointer: 1.6 MB, where
    # the dense table was 64 MB.
    held = m.O_indptr.nbytes + sum(i.nbytes + p.nbytes for i, p in zip(m.O_indices, m.O_probs))
    assert held == A * S * 12 + A * (S + 1) * 8
    for a, s in ((0, 0), (1, 7), (2, 12345), (3, S - 1)):
        assert m.obs_row(a, s)[0].tolist() == [obs[a][s]]
        assert m.obs_prob(a, s, obs[a][s]) == 1.0
    w = parse_cassandra(_sparse_file(S, Z), "wild.POMDP")
    assert w.obs_nnz == A * S and w.obs_row(1, 5)[0].tolist() == [1]


def test_reading_memory_follows_the_non_zeros_not_the_observations():
    # The same 4,000 non-zeros over 100 or 50,000 observations: the dense table was 3.2 MB and
    # 1.6 GB; the reader's peak differs by the observations' names only (~2.7 MB). (Python's
    # allocations are traced one by one: a small model keeps this quick.)
    import tracemalloc
    peaks = []
    for Z in (100, 50000):
        text = _sparse_file(1000, Z)
        tracemalloc.start()
        try:
            m = parse_cassandra(text, "wild.POMDP")
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert m.obs_nnz == 4000
    assert peaks[1] - peaks[0] < 8 * 2 ** 20, peaks
