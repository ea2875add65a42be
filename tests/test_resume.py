"""Nothing lost: ``synth --out DIR`` records episodes as they finish, ``--resume DIR`` continues
a killed or interrupted run to the same summary, torn records are redone, signals stop cleanly.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import EXAMPLES, sigint_as_at_a_terminal
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.experiments.episodes import EpisodeResult
from sciltl.experiments.executors import run_experiment
from sciltl.experiments.store import RunStore, read_episodes
from sciltl.runtime.limits import MCTSSettings
from sciltl.runtime.product import ACCEPTED, VIOLATED

DRONE = str(EXAMPLES / "drone.sciltl")
# Slow enough per episode (~0.3 s) that a kill lands in the middle of the run.
RUNS, SIMS, DEPTH, HORIZON, SEED = 10, 2000, 20, 60, 4
# Algorithm 1 (the cheap search): these tests are about run folders, not search quality.
ARGS = ["synth", DRONE, "--runs", str(RUNS), "--sims", str(SIMS), "--depth", str(DEPTH),
        "--horizon", str(HORIZON), "--seed", str(SEED), "--quiet", "--rollout", "uniform",
        "--init", "none"]
# Timings differ between any two runs; everything else in the summary must agree.
TIMING = {"wall_time", "decision_time_mean", "decision_time_median", "sims_per_second",
          "jobs", "scheduler"}


def _key(r: EpisodeResult) -> tuple:
    return (r.index, r.outcome, r.steps, r.actions, r.observations, r.states, r.binf, r.values,
            r.sims)


def _cmd(*extra: str) -> list[str]:
    return [sys.executable, "-m", "sciltl.cli", *ARGS, *extra]


def _resume(out: Path, capsys: pytest.CaptureFixture) -> str:
    """``synth --resume OUT`` through ``sciltl.cli.main`` in this process (a fresh interpreter
    adds only its start, about 3 s: what the resume reads is the folder on disk): exit status 0
    and no traceback; returns its standard output."""
    from sciltl.cli import main

    capsys.readouterr()
    assert main([*ARGS, "--resume", str(out)]) == 0
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, cap.err
    return cap.out


def _untimed(summary: dict) -> dict:
    return {k: v for k, v in json.loads(json.dumps(summary)).items() if k not in TIMING}


@pytest.fixture(scope="module")
def reference() -> tuple[list[EpisodeResult], dict]:
    """The uninterrupted run, in this process."""
    c = compile_file(DRONE)
    exp = run_experiment(c.program.model, lower(c.abstraction), c.dfa,
                         MCTSSettings.paper(sims=SIMS, depth=DEPTH), runs=RUNS, seed=SEED,
                         horizon=HORIZON)
    return exp.results, exp.summary()


def _wait_lines(path: Path, n: int, proc: subprocess.Popen, limit: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if path.exists() and path.read_bytes().count(b"\n") >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended before {n} episodes were recorded: {proc.returncode}")
        time.sleep(0.02)
    pytest.fail(f"no {n} episodes recorded in {limit} s")


def _check_same(folder: Path, reference) -> None:
    ref_results, ref_summary = reference
    done, _, bad = read_episodes(folder / "episodes.jsonl")
    assert bad == 0 and sorted(done) == list(range(RUNS))
    assert [_key(done[i]) for i in range(RUNS)] == [_key(r) for r in ref_results]
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] is True
    ref = _untimed(ref_summary)
    assert {k: v for k, v in _untimed(summary).items() if k in ref} == ref


def test_sigkill_then_resume_matches_uninterrupted(tmp_path, reference, capsys):
    out = tmp_path / "run"
    proc = subprocess.Popen(_cmd("--out", str(out)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    _wait_lines(out / "episodes.jsonl", 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)          # no chance to clean up
    proc.wait(timeout=10)
    done, _, _ = read_episodes(out / "episodes.jsonl")
    assert 3 <= len(done) < RUNS and not (out / "summary.json").exists()
    assert f"runs                {RUNS}" in _resume(out, capsys)
    _check_same(out, reference)
    # The resumed session ran only what was missing: one line per episode, no duplicate.
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == RUNS


def test_torn_and_duplicate_records_are_redone_once(tmp_path, reference, capsys):
    """A torn last line is dropped and its episode rerun; a duplicate line counts once."""
    ref_results, _ = reference
    from sciltl.cli import build_parser
    from sciltl.cli.synth import run_settings

    # The folder an interrupted run leaves, written by hand: the settings `synth` stores,
    # five episodes, one of them twice, and half of the sixth.
    out = tmp_path / "run"
    store = RunStore(out)
    args = build_parser().parse_args(ARGS)
    store.create(run_settings(args, compile_file(DRONE)))
    for r in ref_results[:5]:
        store.append(r)
    store.append(ref_results[2])                 # a rerun written twice
    store.close()
    path = out / "episodes.jsonl"
    text = path.read_bytes()
    last = json.dumps(ref_results[5].as_dict()).encode()
    path.write_bytes(text + last[:len(last) // 2])   # the torn write of episode 5
    done, _, bad = read_episodes(path)
    assert sorted(done) == [0, 1, 2, 3, 4] and bad == 1
    _resume(out, capsys)
    _check_same(out, reference)


def test_sigint_partial_summary_exit_130_then_resume(tmp_path, reference, capsys):
    # The signal goes after the second episode is on disk; the other eight take about a
    # second on two workers, so a test process starved that long (a loaded machine) signals a
    # run that has already finished. Such a try says nothing either way: try again.
    for attempt in range(3):
        out = tmp_path / f"run{attempt}"
        with sigint_as_at_a_terminal():
            proc = subprocess.Popen(_cmd("--out", str(out), "--jobs", "2"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_lines(out / "episodes.jsonl", 2, proc)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
        summary = out / "summary.json"
        finished = summary.exists() and json.loads(summary.read_text()).get("complete") is True
        if not (proc.returncode == 0 and finished):
            break
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "interrupted: partial summary of" in stdout and "successes" in stdout
    assert f"continue with --resume {out}" in stderr
    partial = json.loads((out / "summary.json").read_text())
    assert partial["complete"] is False and 2 <= partial["runs"] < RUNS
    _resume(out, capsys)
    _check_same(out, reference)


def test_sigterm_exit_143(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(_cmd("--out", str(out)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_lines(out / "episodes.jsonl", 1, proc)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "terminated: partial summary" in stdout


def test_resume_refuses_other_settings_and_out_refuses_a_used_folder(tmp_path, capsys):
    from sciltl.cli import main

    out = tmp_path / "run"
    base = ["synth", DRONE, "--runs", "2", "--sims", "50", "--depth", "5", "--horizon", "5",
            "--quiet"]
    assert main(base + ["--out", str(out)]) == 0
    capsys.readouterr()
    assert main(base + ["--resume", str(out), "--sims", "60"]) == 1
    err = capsys.readouterr().err
    assert "cannot resume" in err and "sims: run has 50, now 60" in err
    assert main(base + ["--out", str(out)]) == 1
    assert "already holds a run" in capsys.readouterr().err
    assert main(base + ["--resume", str(tmp_path / "nothing")]) == 1
    assert "nothing to resume" in capsys.readouterr().err
    assert main(base + ["--out", str(out), "--resume", str(out)]) == 2
    capsys.readouterr()
    # Resuming a finished run reruns nothing and gives its summary again.
    assert main(base + ["--resume", str(out)]) == 0
    assert "runs                2" in capsys.readouterr().out


def test_a_worker_killed_mid_run_has_its_episodes_rerun_once(tmp_path, reference):
    """``--jobs 2``: SIGKILL one worker process; the run still ends with every episode once,
    equal to the uninterrupted run."""
    out = tmp_path / "run"
    proc = subprocess.Popen(_cmd("--out", str(out), "--jobs", "2"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _wait_lines(out / "episodes.jsonl", 2, proc)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    kids = [int(x) for x in children.read_text().split()] if children.exists() else []
    if not kids:
        proc.kill()
        pytest.skip("cannot see the worker processes here (/proc children)")
    os.kill(kids[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err.decode()
    _check_same(out, reference)


def test_a_folder_written_with_the_legacy_word_success_resumes(tmp_path, reference, capsys):
    """Run folders written before the one vocabulary say ``"outcome": "success"``: they read
    back as ``accepted`` (and ``trap`` as ``violated``), and resume to the same summary. Their
    settings lack what came later (``threads``: one thread then; the ``schema`` key)."""
    from sciltl.cli import build_parser, main
    from sciltl.cli.synth import run_settings

    ref_results, ref_summary = reference
    assert any(r.outcome == ACCEPTED for r in ref_results[:5])
    out = tmp_path / "run"
    store = RunStore(out)
    store.create(run_settings(build_parser().parse_args(ARGS), compile_file(DRONE)))
    store.close()
    old = json.loads((out / "settings.json").read_text(encoding="utf-8"))
    assert old.pop("threads") == 1 and old.pop("schema")
    (out / "settings.json").write_text(json.dumps(old), encoding="utf-8")
    legacy = {ACCEPTED: "success"}
    with open(out / "episodes.jsonl", "w", encoding="utf-8") as fh:
        for r in ref_results[:5]:
            d = r.as_dict()
            d["outcome"] = legacy.get(r.outcome, str(r.outcome))
            fh.write(json.dumps(d) + "\n")
    assert b'"outcome": "success"' in (out / "episodes.jsonl").read_bytes()
    done, _, bad = read_episodes(out / "episodes.jsonl")
    assert bad == 0 and [_key(done[i]) for i in range(5)] == [_key(r) for r in ref_results[:5]]
    assert main(ARGS + ["--resume", str(out)]) == 0
    assert f"successes           {ref_summary['successes']} " in capsys.readouterr().out
    _check_same(out, reference)


def test_outcome_words_on_read(tmp_path, reference):
    """``trap`` maps to ``violated``; a word outside the vocabulary is a bad record."""
    r = reference[0][0]
    path = tmp_path / "episodes.jsonl"
    lines = [dict(r.as_dict(), index=0, outcome="trap"), dict(r.as_dict(), index=1,
                                                              outcome="won")]
    path.write_text("".join(json.dumps(d) + "\n" for d in lines))
    done, _, bad = read_episodes(path)
    assert sorted(done) == [0] and done[0].outcome == VIOLATED and bad == 1
