"""Issue 13, the classes about runs: scale of a request, run folders, processes, the cluster.

Each test failed before its fix: 10**7 runs were all submitted up front (6.6 GB, no run done,
Ctrl-C ignored); --resume mixed two models when the file a `model "..."` line names changed; two
processes ran on one --out folder; a full disk gave a traceback and a stray temporary file; a
read-only folder with a torn last line gave a traceback; the workers of a SIGKILLed --jobs parent
slept for ever; `dfa --svg` had no time limit; a local Dask cluster took work from any local
process and served HTTP on 8787; Ctrl-C on a Dask run printed worker tracebacks.
"""
from __future__ import annotations

import errno
import json
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from conftest import sigint_as_at_a_terminal
from drone_fixture import drone
from sciltl.cli import main
from sciltl.errors import SciltlError
from sciltl.experiments import store as store_mod
from sciltl.experiments.executors import iter_episodes
from sciltl.experiments.store import RunStore
from sciltl.runtime.limits import MCTSSettings

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SMALL = MCTSSettings(sims=10, depth=4)
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


# -- scale of a request ----------------------------------------------------------------------------

def test_a_billion_runs_start_at_once_in_bounded_memory():
    m, lab, d = drone(4)
    # The parent's own CPU seconds: submitting every run up front would spend them here.
    before, t0 = _rss_mb(), time.process_time()
    gen = iter_episodes(m, lab, d, SMALL, range(10 ** 9), seed=0, horizon=3, jobs=2)
    got = [next(gen) for _ in range(4)]
    gen.close()
    assert len(got) == 4 and time.process_time() - t0 < 60
    assert _rss_mb() - before < 200, "memory grew with the number of runs"


# -- run folders ----------------------------------------------------------------------------------

SYNTH = ["--runs", "3", "--sims", "10", "--depth", "4", "--horizon", "4", "--seed", "0",
         "--quiet"]


def _corridor(tmp: Path) -> Path:
    """examples/corridor.sciltl with its `model "..."` file, copied where the test may edit it."""
    spec = tmp / "corridor.sciltl"
    shutil.copy(EXAMPLES / "corridor.sciltl", spec)
    (tmp / "models").mkdir()
    shutil.copy(EXAMPLES / "models" / "corridor.POMDP", tmp / "models" / "corridor.POMDP")
    return spec


def test_resume_refuses_a_changed_model_named_in_the_spec(tmp_path, capsys):
    spec = _corridor(tmp_path)
    out = tmp_path / "run"
    assert main(["synth", str(spec), *SYNTH, "--out", str(out)]) == 0
    settings = json.loads((out / "settings.json").read_text())
    assert settings["model_file"]["sha256"]
    model = tmp_path / "models" / "corridor.POMDP"
    model.write_text(model.read_text() + "\n# edited\n")
    capsys.readouterr()
    assert main(["synth", str(spec), *SYNTH, "--resume", str(out)]) == 1
    assert "model_file" in capsys.readouterr().err


def test_a_second_process_on_one_folder_is_refused_naming_the_holder(tmp_path):
    first = RunStore(tmp_path / "run")
    first.create({"runs": 1})
    with pytest.raises(SciltlError, match=rf"in use by another run \(pid {os.getpid()} on "):
        RunStore(tmp_path / "run").resume({"runs": 1})
    first.close()
    assert not (tmp_path / "run" / ".lock").exists()
    RunStore(tmp_path / "run").resume({"runs": 1})     # free again


def test_the_lock_is_released_when_its_holder_is_killed(tmp_path):
    code = textwrap.dedent(f"""
        import time
        from sciltl.experiments.store import RunStore
        RunStore({str(tmp_path / 'run')!r}).create({{"runs": 1}})
        print("locked", flush=True)
        time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=ENV)
    assert p.stdout is not None and p.stdout.readline().strip() == b"locked"
    with pytest.raises(SciltlError, match=rf"pid {p.pid} "):
        RunStore(tmp_path / "run").resume({"runs": 1})
    p.kill()
    p.wait()
    RunStore(tmp_path / "run").resume({"runs": 1})


def _episode_store(tmp: Path) -> tuple[RunStore, list]:
    m, lab, d = drone(4)
    results = list(iter_episodes(m, lab, d, SMALL, range(3), seed=0, horizon=3))
    st = RunStore(tmp / "run")
    st.create({"runs": 3})
    return st, results


def test_a_full_disk_is_a_clean_error_and_resume_completes(tmp_path):
    st, results = _episode_store(tmp_path)
    st.append(results[0])
    st._fh.close()
    st._fh = open("/dev/full", "a", encoding="utf-8")     # every write: ENOSPC
    with pytest.raises(SciltlError, match="No space left on device.*kept"):
        st.append(results[1])
    st.close()
    st2 = RunStore(tmp_path / "run")
    done = st2.resume({"runs": 3})
    assert sorted(done) == [0]
    for r in results[1:]:
        st2.append(r)
    st2.close()
    assert sorted(RunStore(tmp_path / "run").resume({"runs": 3})) == [0, 1, 2]


def test_a_full_disk_leaves_no_temporary_file(tmp_path, monkeypatch):
    st, _ = _episode_store(tmp_path)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(store_mod.os, "fsync", full)
    with pytest.raises(SciltlError, match="No space left on device"):
        st.write_summary({"complete": False})
    monkeypatch.undo()
    st.close()
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["settings.json"]


def test_a_read_only_folder_with_a_torn_line_is_a_clean_error(tmp_path, monkeypatch):
    st, results = _episode_store(tmp_path)
    st.append(results[0])
    st.close()
    with open(tmp_path / "run" / "episodes.jsonl", "a") as fh:
        fh.write('{"index": 1, "torn')                    # a kill mid-write

    def read_only(src, dst):
        raise OSError(errno.EROFS, "Read-only file system")
    # (Tests run as root here, where chmod does not stop writes: the OS call fails instead.)
    monkeypatch.setattr(store_mod.os, "replace", read_only)
    with pytest.raises(SciltlError, match="torn record.*Read-only file system.*not writable"):
        RunStore(tmp_path / "run").resume({"runs": 3})
    monkeypatch.undo()
    left = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert left == ["episodes.jsonl", "settings.json"], left
    assert sorted(RunStore(tmp_path / "run").resume({"runs": 3})) == [0]


# -- processes ------------------------------------------------------------------------------------

def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.startswith("State:") and "Z" in line.split()[1] for line in fh)
    except FileNotFoundError:
        return True


def test_workers_exit_when_their_parent_is_killed():
    code = textwrap.dedent("""
        import multiprocessing as mp, sys
        sys.path.insert(0, "tests")
        from drone_fixture import drone
        from sciltl.experiments.executors import iter_episodes
        from sciltl.runtime.limits import MCTSSettings
        m, lab, d = drone(4)
        # 3 steps an episode: the first result comes after a few decisions (at horizon 100 it
        # was a whole ~20 s episode), and the workers are then searching the next ones.
        gen = iter_episodes(m, lab, d, MCTSSettings(sims=2000, depth=20), range(1000),
                            horizon=3, jobs=2)
        next(gen)
        print(" ".join(str(p.pid) for p in mp.active_children()), flush=True)
        import time; time.sleep(120)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, cwd=ROOT, env=ENV)
    assert p.stdout is not None
    pids = [int(x) for x in p.stdout.readline().split()]
    assert pids, "no worker processes"
    p.kill()
    p.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(_gone(q) for q in pids):
        time.sleep(0.5)
    alive = [q for q in pids if not _gone(q)]
    for q in alive:
        os.kill(q, signal.SIGKILL)
    assert not alive, f"orphaned workers still running: {alive}"


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_dfa_rendering_obeys_the_timeout(tmp_path):
    from sciltl.compiler.frontend import compile_file
    from sciltl.formats import dot
    c = compile_file(EXAMPLES / "drone.sciltl")
    with pytest.raises(SciltlError, match="did not finish drawing.*within 0.001 s"):
        dot.render(c.dfa, tmp_path / "d.svg", timeout=0.001)
    assert not (tmp_path / "d.svg").exists()
    dot.render(c.dfa, tmp_path / "d.svg", timeout=30)
    assert (tmp_path / "d.svg").read_bytes().lstrip().startswith(b"<?xml")


# -- the cluster ----------------------------------------------------------------------------------

def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_a_local_cluster_takes_work_only_over_its_own_tls():
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("cryptography")
    from sciltl.experiments.distributed import DaskEngine
    busy = _listening(8787)
    m, lab, d = drone(4)
    with DaskEngine("local:1") as engine:
        addr = engine.cluster.scheduler_address
        assert addr.startswith("tls://127.0.0.1:"), addr
        with pytest.raises(Exception):      # a plain connection, without the certificate
            distributed.Client(addr.replace("tls://", "tcp://"), timeout="3s")
        if not busy:
            assert not _listening(8787), "an HTTP endpoint on 8787"
        from sciltl.runtime.labeling_eval import compile_labeling
        cl = compile_labeling(lab, m.n_states)
        gen = engine.episodes(m, cl, d, SMALL, iter(range(10 ** 9)), 0, 3)
        assert len([next(gen) for _ in range(3)]) == 3       # a window, not 10**9 tasks
        gen.close()


def test_ctrl_c_on_a_dask_run_is_quiet(tmp_path):
    pytest.importorskip("distributed")
    pytest.importorskip("cryptography")
    out_dir = tmp_path / "run"
    # Short episodes (5 steps), so the first is on disk soon after the cluster is up, and far
    # more of them than can finish before the signal lands, however loaded the machine.
    with sigint_as_at_a_terminal():
        p = subprocess.Popen([sys.executable, "-m", "sciltl.cli", "synth",
                              str(EXAMPLES / "drone.sciltl"), "--runs", "1000000", "--sims", "200",
                              "--horizon", "5", "--scheduler", "local:2", "--out", str(out_dir)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV,
                             start_new_session=True)
    # The cluster up and episodes running: the first one is on disk (at most 120 s).
    episodes = out_dir / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None and not (
            episodes.exists() and episodes.stat().st_size > 0):
        time.sleep(0.2)
    assert p.poll() is None, "the run ended before it could be interrupted"
    os.killpg(p.pid, signal.SIGINT)    # what a terminal's Ctrl-C does: the whole group
    try:
        out, err = p.communicate(timeout=120)     # 60 s was once too few under heavy load
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        raise
    text = err.decode(errors="replace")
    assert p.returncode == 130, text[-2000:]
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text[-3000:]
