"""Bad input never crashes, hangs or is slow, and gives its stated error; the stated limits."""
from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from drone_fixture import drone
from sciltl.compiler.check import model_build
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.core import dfa
from sciltl.errors import SciltlError
from sciltl.experiments.executors import iter_episodes
from sciltl.runtime.controller import Controller
from sciltl.runtime.limits import MAX_TREE_NODES, MCTSSettings, tree_bytes_per_node

BAD = Path(__file__).parent / "bad"
FORKSERVER = Path(__file__).parent / "cli_forkserver.py"
CASES = sorted(p.name for p in BAD.iterdir()
               if p.suffix in (".sciltl", ".POMDP", ".yaml") and not p.name.startswith("_"))
# Slowness is judged on the CPU seconds the check itself used (interpreter start included), not
# on the wall clock, which a busy machine stretches: a test never asserts wall-clock time. The
# wall clock only bounds a hang.
CPU_LIMIT = 6.0
HANG_LIMIT = 120.0


def _argv(name: str) -> list[str]:
    """The ``sciltlc check`` arguments for one case (run in ``tests/bad``)."""
    if name.endswith(".sciltl"):
        return ["check", name]
    return ["check", "_host.sciltl", "--model", name]


@pytest.fixture(scope="module")
def outcomes() -> dict[str, tuple[int, str, float]]:
    """Exit status, standard error and CPU seconds of ``sciltlc check`` on every case.

    Each case runs as ``python -m sciltl.cli check ...`` would, in its own process: one fresh
    interpreter (``cli_forkserver.py``) imports ``sciltl.cli`` once and forks a child per case.
    A case's CPU seconds are its child's own (``os.wait4``) plus that interpreter's start and
    imports, what a fresh process per case uses (one fresh interpreter per case took about
    35 CPU seconds in all; this, about 7)."""
    p = subprocess.run([sys.executable, str(FORKSERVER), str(HANG_LIMIT), "2"], cwd=BAD,
                       input=json.dumps([_argv(n) for n in CASES]), capture_output=True,
                       text=True, timeout=HANG_LIMIT * len(CASES))
    assert p.returncode == 0, p.stderr
    out = {}
    for name, (rc, err, took) in zip(CASES, json.loads(p.stdout), strict=True):
        out[name] = (-1, "hung", HANG_LIMIT) if rc == -signal.SIGKILL else (rc, err, took)
    return out


def test_corpus_is_complete():
    assert len(CASES) >= 30
    for name in CASES:
        assert (BAD / f"{name}.expected").is_file(), f"{name} has no .expected"


@pytest.mark.parametrize("name", CASES)
def test_bad_input(name, outcomes):
    rc, err, took = outcomes[name]
    assert rc != -1, f"{name}: sciltlc check hung"
    assert "Traceback" not in err, f"{name}: crashed:\n{err}"
    assert rc == 1, f"{name}: exit {rc}, not 1:\n{err}"
    assert took < CPU_LIMIT, f"{name}: used {took:.1f} s of CPU"
    pattern = (BAD / f"{name}.expected").read_text(encoding="utf-8").strip()
    first = err.splitlines()[0] if err else ""
    assert re.match(pattern, first), f"{name}: {first!r} does not match {pattern!r}"


# -- stated limits ----------------------------------------------------------------------------

def test_tree_of_2000_simulations_on_the_drone_stays_under_10_mb():
    """The engine's arrays after a 2000-simulation search from the drone's prior: one node per
    simulation, and all of its arrays (grown by doubling) together under 10 MB."""
    c = compile_file(BAD.parent.parent / "examples" / "drone.sciltl")
    m = c.program.model
    ctl = Controller(m, lower(c.abstraction), c.dfa, sims=2000, depth=20, seed=0)
    ctl.act()
    eng = ctl.engine
    assert eng.last_sims == 2000 and eng.n_nodes <= 2001
    # The tree's arrays: the engine keeps them as a tuple of numpy arrays (no public size).
    held = eng.tree_nbytes
    assert held < 10 * 2 ** 20, f"{held:,} bytes"
    per_node = held / eng.capacity
    # Per reserved node, plus the belief pool's fixed 2·|S| entries and the 3 counters of
    # ``Tree.fill`` (nodes, pool entries, simulations that reached acceptance).
    assert held <= eng.capacity * tree_bytes_per_node(m.n_actions) + 2 * m.n_states * 12 + 24
    print(f"drone, 2000 sims: {eng.n_nodes} nodes, {held:,} bytes "
          f"({per_node:.0f} bytes per reserved node)")


def test_sims_past_the_tree_limit_is_a_clear_error():
    m, lab, d = drone(4)
    with pytest.raises(SciltlError, match="tree is limited to 16,777,216 nodes"):
        next(iter_episodes(m, lab, d, MCTSSettings(sims=MAX_TREE_NODES), [0]))


def test_model_and_dfa_limits_exist():
    assert model_build.MAX_STATES == 1 << 22
    assert dfa.EXPLICIT_MAX_PROPS == 20 and dfa.EXPLICIT_MAX_ENTRIES == 1 << 27


def test_an_unclosed_comment_costs_little_and_its_error_line_is_short(tmp_path):
    # `/\*(.|\n)*?\*/` held ~175 bytes a character of a comment that never closes (a 2 MB
    # file: 940 MB; 20 MB: 3.5 GB); the pattern without alternation is linear. Measured as
    # the peak memory a 2 MB unclosed comment adds over a 2-byte one, each in a fresh process
    # of the same environment. The error shows the line around the caret, not 2 MB of it.
    import subprocess
    import sys

    def run(n: int) -> tuple[int, int, list[str]]:
        f = tmp_path / f"open{n}.sciltl"
        f.write_text("/*" + "a" * n)
        code = ("import resource, sys\nfrom sciltl.cli import main\n"
                f"rc = main(['check', {str(f)!r}])\n"
                "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, rc, "
                "file=sys.stderr)\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120)
        *msg, last = r.stderr.strip().splitlines()
        rss_kib, rc = map(int, last.split())
        return rss_kib, rc, msg
    small, rc0, _ = run(2)
    big, rc, msg = run(2_000_000)
    assert rc0 == rc == 1
    assert big - small < 100 * 1024, (small, big)
    assert all(len(line) < 400 for line in msg) and "1:1: error" in msg[0]


@pytest.mark.parametrize("text,tokens", [
    ("/* a * b */ const N = 1;", 1), ("/** x **/ const N = 1;", 1),
    ("/* a /* b */ const N = 1;", 1), ("/* multi\nline * / */ const N = 1;", 1),
    ("/**/ const N = 1; /* x */ const M = 2;", 2),
])
def test_block_comments_still_mean_what_they_did(text, tokens):
    from sciltl.compiler.syntax.parser import parse

    decls = parse(text + "\nspec s := F true;\n").decls
    assert len(decls) == tokens + 1          # the constants, and the spec
