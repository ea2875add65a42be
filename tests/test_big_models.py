"""Big models are stored by their non-zeros (issue 25): the inline-model builder, the YAML
reader and writer and the PRISM reader never make a dense ``(A, S, Z)`` (or ``(S, Z)``) table.

The fast tests (always on) build models whose dense observation table would take GiBs and check
the memory actually traced. The big ones, each in a fresh process for its peak RSS, run with
``SCILTL_BIG=1``: PAYNT's rocks-4-20 through Storm (215,041 states, 6,721 observations; needs
stormpy and ``SCILTL_MATERIAL``) and the drone case study at N = 32 (1,048,576 states).
"""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

from sciltl.compiler.check.checker import check_file
from sciltl.compiler.frontend import compile_text
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.formats.yaml_model import parse_yaml, write_yaml
from sciltl.verify.storm import is_fully_observable

from conftest import EXAMPLES, ROOT

BIG = os.environ.get("SCILTL_BIG") == "1"
MiB = 1 << 20


def _traced_peak(fn):
    """``fn()`` and the peak of the memory traced while it ran (numpy's arrays included)."""
    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _refusal_peak(fn) -> tuple[SciltlError, int]:
    """The error ``fn()`` raises, and the peak of the memory traced until then."""
    tracemalloc.start()
    try:
        fn()
    except SciltlError as e:
        return e, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    raise AssertionError("no error")


def _obs_bytes(m: Model) -> int:
    return m.O_indptr.nbytes + sum(x.nbytes for x in m.O_indices + m.O_probs)


def _drone_row_lengths(m: Model) -> np.ndarray:
    """How many observations each state of the drone can show, from the case study's
    definition: ``None`` out of view, else each quadrant SW, NW, NE, SE holding the target."""
    dx, dy, tx, ty = (m.values[:, v].astype(np.int64) for v in range(4))
    ax, ay = np.abs(tx - dx), np.abs(ty - dy)
    inview = (ax + ay <= 1) | ((ax == 1) & (ay == 1))      # DIAG = true
    quadrants = (((tx <= dx) & (ty <= dy)).astype(np.int64) + ((tx <= dx) & (ty >= dy))
                 + ((tx >= dx) & (ty >= dy)) + ((tx >= dx) & (ty <= dy)))
    return np.where(inview, quadrants, 1)


@pytest.mark.parametrize("n", [8, 16])
def test_drone_observations_are_its_non_zeros(n):
    m = check_file(EXAMPLES / "drone.sciltl", {"N": str(n)}, all_specs=False).model
    A, S, Z = m.n_actions, m.n_states, m.n_obs
    assert (S, A, Z) == (n ** 4, 5, 5)
    lens = _drone_row_lengths(m)
    for a in range(A):
        assert np.array_equal(np.diff(m.O_indptr[a]), lens)
    # The observations a state can show, once per action: on average little more than one of
    # the five, and stored as 12 bytes each plus the row pointers.
    assert m.obs_nnz == A * int(lens.sum()) < 1.2 * A * S
    assert _obs_bytes(m) == 12 * m.obs_nnz + 8 * A * (S + 1) < 0.6 * (8 * A * S * Z)


WIDE = """
pomdp wide {
  var x : 0..4095;
  init uniform;
  action up { x' = min(x + 1, 4095); }
  action down { x' = max(x - 1, 0); }
  action stay { }
  observations range : 0..9999;
  observe { otherwise => {0.75: x, 0.25: x + 5000}; }
}
pred left := P(x < 10) > 0.5;
spec s := F left;
"""


def test_an_inline_model_with_many_observations_is_built_by_its_non_zeros():
    # 3 actions x 4,096 states x 10,000 observations: a dense table would be 983 MB, and one
    # (S, Z) table per action 328 MB.
    spec, peak = _traced_peak(lambda: compile_text(WIDE))
    m = spec.program.model
    A, S, Z = m.n_actions, m.n_states, m.n_obs
    assert (A, S, Z) == (3, 4096, 10_000)
    assert m.obs_nnz == 2 * A * S and peak < 16 * MiB, peak
    ix, p = m.obs_row(1, 7)
    assert ix.tolist() == [7, 5007] and p.tolist() == [0.75, 0.25]


def _wide_yaml_model(S: int, Z: int) -> Model:
    A = 3
    T_indptr = np.tile(np.arange(S + 1, dtype=np.int64), (A, 1))
    T_indices = [np.roll(np.arange(S, dtype=np.int32), -a) for a in range(A)]
    O_indptr = np.tile(np.arange(0, 2 * S + 1, 2, dtype=np.int64), (A, 1))
    obs = np.stack([np.arange(S), np.arange(S) + Z - S], axis=1).ravel().astype(np.int32)
    return Model("wide", ("state",), (tuple(range(S)),), np.arange(S, dtype=np.int32)[:, None],
                 ("a", "b", "c"), tuple(f"o{k}" for k in range(Z)), T_indptr, T_indices,
                 [np.ones(S) for _ in range(A)], O_indptr, [obs.copy() for _ in range(A)],
                 [np.tile([0.3, 0.7], S) for _ in range(A)], np.full(S, 1 / S))


def test_a_yaml_model_with_many_observations_loads_and_writes_by_its_non_zeros():
    # 3 actions x 2,048 states x 65,536 observations: a dense table would be 3.2 GB.
    m = _wide_yaml_model(2048, 65536)
    buf = io.StringIO()
    _, write_peak = _traced_peak(lambda: write_yaml(m, buf, packed=True))
    text = buf.getvalue()
    assert "  '*': |\n" in text       # every action observes alike: written once
    back, load_peak = _traced_peak(lambda: parse_yaml(text, "<wide>", "wide"))
    assert write_peak < 64 * MiB and load_peak < 64 * MiB, (write_peak, load_peak)
    assert np.array_equal(back.O_indptr, m.O_indptr)
    for x, y in zip(back.O_indices + back.O_probs, m.O_indices + m.O_probs, strict=True):
        assert x.dtype == y.dtype and np.array_equal(x, y)


def test_full_observability_is_read_from_the_rows():
    # Two observations a state, each shown by one state only: still fully observable; an
    # observation shared by two states is not.
    m = _wide_yaml_model(64, 200)
    assert is_fully_observable(m)
    shared = [ix // 2 for ix in m.O_indices]
    assert not is_fully_observable(Model(**{**m.__dict__, "O_indices": shared}))
    only_c = [ix if a == 2 else ix % 64 for a, ix in enumerate(m.O_indices)]
    assert not is_fully_observable(Model(**{**m.__dict__, "O_indices": only_c}))


LIMIT = "more than the limit of 33,554,432 (MAX_NONZEROS)"


@pytest.mark.parametrize("table, words", [
    ("T = uniform; O = identity;", "the transition table would hold 67,108,864 non-zero"),
    ("T = identity; O = uniform;", "the observation table would hold 67,108,864 non-zero")])
def test_an_inline_table_past_the_non_zeros_limit_is_refused_before_it_is_made(table, words):
    # 8,192 states, every one to every state (or observation): 67 million entries, 800 MB.
    text = ("pomdp m { var x : 0..8191; actions go; observations range : 0..8191; "
            f"init uniform; {table} }}\nspec s := F P(x == 0) > 0.5;\n")
    e, peak = _refusal_peak(lambda: compile_text(text))
    msg = e.diagnostics[0].message
    assert msg == f"in model `m`, {words} entries, {LIMIT}", msg
    assert peak < 16 * MiB, peak


def _star_yaml(A: int, S: int, t_per_state: int, o_per_state: int) -> str:
    """A YAML model whose '*' tables repeat per action: ``t_per_state`` successors and
    ``o_per_state`` observations each state, for each of the ``A`` actions."""
    Z = max(o_per_state, 1)
    t = "".join(f"    {s} {(s + k) % S} {1 / t_per_state!r}\n"
                for s in range(S) for k in range(t_per_state))
    o = "".join(f"    {s} {k} {1 / o_per_state!r}\n" for s in range(S) for k in range(o_per_state))
    return (f"variables:\n  x: {{min: 0, max: {S - 1}}}\nstates: product\n"
            f"actions: [{', '.join(f'a{i}' for i in range(A))}]\n"
            f"observations: [{', '.join(f'o{i}' for i in range(Z))}]\ninitial: uniform\n"
            f"transitions:\n  '*': |\n{t}observation:\n  '*': |\n{o}")


@pytest.mark.parametrize("t_per_state, o_per_state, words", [
    (65, 1, "the transition table would hold 34,078,720 non-zero entries"),
    (1, 65, "the observation table would hold 34,078,720 non-zero entries")])
def test_a_yaml_wildcard_past_the_non_zeros_limit_is_refused_before_it_is_expanded(
        t_per_state, o_per_state, words):
    # 128 actions x 4,096 states x 65 entries: a file of 266,240 lines whose '*' block, once
    # per action, would be 34 million entries.
    text = _star_yaml(128, 4096, t_per_state, o_per_state)
    e, peak = _refusal_peak(lambda: parse_yaml(text, "<star>", "star"))
    d = e.diagnostics[0]
    assert d.message == f"{words}, {LIMIT}", d.message
    assert d.span is not None and d.span.line == (8 if t_per_state > 1 else 4106)
    assert peak < 128 * MiB, peak


# -- big models, each in a fresh process (SCILTL_BIG=1) ------------------------------------
needs_big = pytest.mark.skipif(not BIG, reason="big models (rocks-4-20 through Storm, the drone "
                               "at N = 32: tens of seconds and up to 1 GiB each) run with "
                               "SCILTL_BIG=1")


def _measure(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints a JSON object, to which the process's
    peak RSS is added."""
    script = textwrap.dedent(code) + textwrap.dedent("""
        import json, resource
        out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps(out))
    """)
    r = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                       text=True, timeout=900, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@needs_big
def test_rocks_4_20_loads_through_storm(material):
    pytest.importorskip("stormpy", reason="stormpy (the `prism` extra) is not installed")
    path = material / "prism" / "paynt-large-rocks-4-20.prism"
    got = _measure(f"""
        import time
        t0 = time.perf_counter()
        from sciltl.formats.prism import load_prism
        t1 = time.perf_counter()
        m = load_prism({str(path)!r})
        out = {{"import_s": t1 - t0, "load_s": time.perf_counter() - t1, "S": m.n_states,
               "A": m.n_actions, "Z": m.n_obs, "T_nnz": sum(x.size for x in m.T_probs),
               "O_nnz": m.obs_nnz}}
    """)
    print(f"\nrocks-4-20: {got}")
    # SOURCES.md: 215,041 states, 6,721 observations, 9 actions (Storm's figures).
    assert (got["S"], got["Z"], got["A"]) == (215_041, 6_721, 9)
    assert got["O_nnz"] == got["A"] * got["S"]
    assert got["peak_rss_mib"] < 1536


@needs_big
def test_the_drone_builds_at_n_32():
    got = _measure(f"""
        import time
        import sciltl.compiler.check.model_build as mb
        import sciltl.compiler.check.checker as ck
        spent = {{}}
        build = mb.build_model
        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return build(*a, **k)
            finally:
                spent["build_s"] = time.perf_counter() - t
        ck.build_model = timed
        t0 = time.perf_counter()
        m = ck.check_file({str(EXAMPLES / "drone.sciltl")!r}, {{"N": "32"}},
                          all_specs=False).model
        out = {{"check_s": time.perf_counter() - t0, **spent, "S": m.n_states,
               "T_nnz": sum(x.size for x in m.T_probs), "O_nnz": m.obs_nnz,
               "model_mib": (m.values.nbytes + m.T_indptr.nbytes + m.O_indptr.nbytes
                             + sum(x.nbytes for x in m.T_indices + m.T_probs + m.O_indices
                                   + m.O_probs) + m.init.nbytes) / (1 << 20)}}
    """)
    print(f"\ndrone N = 32: {got}")
    assert got["S"] == 1_048_576
    assert got["peak_rss_mib"] < 1536       # well under 2 GiB
