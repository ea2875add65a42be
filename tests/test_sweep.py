"""``sciltlc sweep``: a grid of synth settings; each point equals synth with its settings."""
from __future__ import annotations

import csv
import importlib.util
import json
import textwrap

import pytest

from conftest import EXAMPLES
from sciltl.cli import main
from sciltl.errors import SciltlError
from sciltl.compiler.frontend import compile_file
from sciltl.compiler.labeling import lower
from sciltl.runtime.limits import MCTSSettings
from sciltl.experiments.executors import run_experiment
from sciltl.experiments.sweep import load_plan

DRONE = EXAMPLES / "drone.sciltl"


def _write(tmp_path, body: str, name: str = "s.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body).replace("DRONE", str(DRONE)), encoding="utf-8")
    return p


GRID = """\
    file: DRONE
    runs: 3
    seed: 5
    fixed: {depth: 8, horizon: 20}
    axes:
      sims: [40, 120]
      rollout: [uniform, greedy]
      set.N: [4, 5]
"""


def _rows(out):
    with open(out / "sweep.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_sweep_rows_equal_synth_at_each_point(tmp_path, capsys):
    f = _write(tmp_path, GRID)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    out = tmp_path / "o"
    assert (out / "sweep.png").stat().st_size > 1000
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["complete"] and len(doc["rows"]) == 8
    rows = _rows(out)
    assert [r["point"] for r in rows] == [str(i) for i in range(8)]
    assert {(r["sims"], r["rollout"], r["set.N"]) for r in rows} == \
        {(s, ro, n) for s in ("40", "120") for ro in ("uniform", "greedy") for n in ("4", "5")}
    # Two points checked against a direct experiment with the same settings.
    for row in (doc["rows"][0], doc["rows"][7]):
        c = compile_file(DRONE, sets={"N": row["set.N"]})
        exp = run_experiment(c.program.model, lower(c.abstraction), c.dfa,
                             MCTSSettings(sims=row["sims"], depth=8, rollout=row["rollout"]),
                             runs=3, seed=5, horizon=20)
        s = exp.summary()
        assert (row["successes"], row["failures_violated"], row["failures_timeout"]) == \
            (s["successes"], s["failures"]["violated"], s["failures"]["timeout"])
        assert row["states"] == c.program.model.n_states
        assert row["wilson_lo"] == pytest.approx(s["wilson95"][0])


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="dask.distributed is not installed: pip install 'sciltl[cluster]'")
def test_sweep_on_a_local_cluster_equals_one_process(tmp_path):
    f = _write(tmp_path, """\
        file: DRONE
        runs: 3
        fixed: {depth: 8, horizon: 20, sims: 300}
        axes:
          c: [0.5, 2.0]
          reuse: [false, true]
    """)
    assert main(["sweep", str(f), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["sweep", str(f), "--out", str(tmp_path / "b"), "--quiet",
                 "--scheduler", "local:2"]) == 0
    keep = ("point", "c", "reuse", "successes", "failures_violated", "failures_timeout",
            "steps_success_mean")
    a, b = _rows(tmp_path / "a"), _rows(tmp_path / "b")
    assert [{k: r[k] for k in keep} for r in a] == [{k: r[k] for k in keep} for r in b]


@pytest.mark.parametrize("body, message", [
    ("file: DRONE\naxes: {sims: []}\n", "axis `sims`: expected a non-empty list"),
    ("file: DRONE\naxes: {N: [4, 5]}\n", "a constant is written set.N"),
    ("file: DRONE\naxes: {sims: [10, -1]}\n", "`axis sims`: expected an integer in 1..16,777,215"),
    ("file: DRONE\naxes: {rollout: [fast]}\n", "expected one of uniform, greedy"),
    ("file: DRONE\naxes: {sims: [10, 10]}\n", "listed twice"),
    ("file: nowhere.sciltl\naxes: {sims: [10]}\n", "no such file"),
    ("file: DRONE\nruns: 0\naxes: {sims: [10]}\n", "`runs:` must be an integer in 1..1,000,"),
    ("file: DRONE\naxis: {sims: [10]}\n", "unknown key `axis`"),
    ("file: DRONE\naxes: {sims: [10]\n", "not valid YAML"),
    ("- just a list\n", "a sweep file is a mapping"),
    ("file: DRONE\nfixed: {c: .nan}\naxes: {sims: [10]}\n", "expected a finite number"),
    ("file: DRONE\nfixed: {c: -1}\naxes: {sims: [10]}\n", "expected a number >= 0"),
    ("file: DRONE\naxes: {backup_lambda: [0.5, 2]}\n", "expected a number in [0, 1]"),
    ("file: DRONE\naxes: {init: [oracle]}\n", "expected one of none, lookahead, lookahead2"),
    ("file: DRONE\naxes: {reuse: [yes please]}\n", "expected true or false"),
])
def test_bad_sweep_files(tmp_path, body, message):
    f = _write(tmp_path, body)
    with pytest.raises(SciltlError, match=None) as e:
        load_plan(f)
    assert message in str(e.value)


def test_bad_sweep_on_the_command_line_exit_1(tmp_path, capsys):
    f = _write(tmp_path, "file: DRONE\naxes: {N: [4]}\n")
    assert main(["sweep", str(f)]) == 1
    err = capsys.readouterr().err
    assert "set.N" in err and "Traceback" not in err


def test_example_sweep_file_parses():
    plan = load_plan(EXAMPLES / "sweep.yaml")
    assert plan.file == EXAMPLES / "drone.sciltl"
    assert len(plan.points()) == 18 and set(plan.axes) == {"sims", "c", "set.N"}
    assert (plan.fixed["rollout"], plan.fixed["init"]) == ("uniform", "none")   # Algorithm 1


def test_a_sweep_point_has_synths_settings(tmp_path):
    """A point's settings are those synth's options give: an option the sweep leaves out is
    synth's default there, Algorithm 1's where the point's rollout is uniform and init none."""
    import argparse

    from sciltl.cli.common import add_planner, settings_of
    p = argparse.ArgumentParser()
    add_planner(p)
    for argv, opts in [([], {}),
                       (["--rollout", "uniform", "--init", "none"],
                        dict(rollout="uniform", init="none")),
                       (["--rollout", "uniform", "--init", "none", "--reuse"],
                        dict(rollout="uniform", init="none", reuse=True)),
                       (["--backup-lambda", "0.25", "--no-reuse", "--horizon-depth", "off"],
                        dict(backup_lambda=0.25, reuse=False, horizon_depth=False))]:
        assert MCTSSettings.of_options(**opts) == settings_of(p.parse_args(argv))
    assert MCTSSettings.of_options() == MCTSSettings()
    assert MCTSSettings.of_options(rollout="uniform", init="none") == MCTSSettings.paper()
    with pytest.raises(TypeError, match="unknown"):
        MCTSSettings.of_options(sim=3)
    f = _write(tmp_path, """\
        file: DRONE
        runs: 3
        seed: 2
        fixed: {depth: 10, horizon: 30, sims: 60, rollout: uniform}
        axes:
          init: [none, lookahead2]
    """)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "o" / "sweep.json").read_text())
    c = compile_file(DRONE)
    for row in doc["rows"]:
        st = settings_of(p.parse_args(["--rollout", "uniform", "--init", row["init"],
                                       "--sims", "60", "--depth", "10"]))
        exp = run_experiment(c.program.model, lower(c.abstraction), c.dfa, st, runs=3, seed=2,
                             horizon=30)
        s = exp.summary()
        assert (row["successes"], row["failures_violated"], row["failures_timeout"]) == \
            (s["successes"], s["failures"]["violated"], s["failures"]["timeout"])
        if row["steps_success_mean"] is not None:
            assert row["steps_success_mean"] == pytest.approx(s["steps_success_mean"])
    # the two points differ: the sweep did not run the same search twice
    assert [r["steps_success_mean"] for r in doc["rows"]] != [None, None]
    assert doc["rows"][0]["steps_success_mean"] != doc["rows"][1]["steps_success_mean"]


@pytest.mark.parametrize("out", ["a_file", "a_file/below"])
def test_an_out_that_cannot_hold_the_tables_is_refused_before_any_point(tmp_path, capsys, out):
    # Checked after every point had run, an `out:` that is a file lost all the results; now
    # it is a usage error before the first point (no point's progress line is printed).
    (tmp_path / "a_file").write_text("x")
    f = _write(tmp_path, GRID + f"    out: {tmp_path / out}\n")
    assert main(["sweep", str(f)]) == 2
    err = capsys.readouterr().err
    assert "out:" in err and "[1/" not in err


def test_a_bad_scheduler_in_the_sweep_file_is_refused_before_any_point(tmp_path, capsys):
    f = _write(tmp_path, GRID + "    scheduler: nowhere\n")
    assert main(["sweep", str(f)]) in (1, 2)
    err = capsys.readouterr().err
    assert "scheduler" in err and "[1/" not in err


@pytest.mark.parametrize("key,value", [("depth", "1e20"), ("depth", "100000000000000000000"),
                                       ("sims", "16777216"), ("horizon", "10000000000")])
def test_a_sweep_holds_its_settings_to_the_command_lines_limits(tmp_path, key, value):
    # The command line caps --depth at MAX_DEPTH (and --sims, --horizon likewise); a sweep
    # point took depth: 1e20. Both now read the limits of sciltl.runtime.limits.
    f = _write(tmp_path, GRID.replace("fixed: {depth: 8, horizon: 20}",
                                      f"fixed: {{{key}: {value}}}"))
    with pytest.raises(SciltlError, match=f"`{key}`|{key}"):
        load_plan(f)
