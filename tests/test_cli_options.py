"""The command line (issue 12): one meaning per option, usage errors (exit 2) for values that make
no sense, found before any work, defaults in --help, and a bad spec that blocks only its users."""
from __future__ import annotations

import pytest

from sciltl.cli import build_parser, main

from conftest import EXAMPLES

TIGER = str(EXAMPLES / "tiger.sciltl")


@pytest.mark.parametrize("argv", [
    ["synth", TIGER, "--seed", "-1"],
    ["synth", TIGER, "--depth", str(10**20)],
    ["synth", TIGER, "--scheduler", "garbage"],
    ["synth", TIGER, "--time-budget", "nan"],
    ["synth", TIGER, "--time-budget", "0"],
    ["synth", TIGER, "--c", "-1"],
    ["synth", TIGER, "--n-init", "-5"],      # was a ValueError traceback from the engine
    ["run", TIGER, "--n-init", "x"],
    ["synth", TIGER, "--runs", "0"],
    ["run", TIGER, "--sims", "0"],
    ["solve", TIGER, "--horizon", "3", "--max-nodes", "0"],
    ["solve", TIGER, "--horizon", "soon"],
    ["solve", TIGER, "--horizon", "3", "--max-memory", "lots"],
    ["dfa", TIGER, "--timeout", "-5"],
    ["check", TIGER, "--eps", "2"],
    ["check", TIGER, "--set", "NN=7"],
])
def test_nonsense_values_are_usage_errors(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: sciltlc " + argv[0]), err     # the subcommand's usage
    assert "error:" in err and "Traceback" not in err


@pytest.mark.parametrize("command", ["check", "dfa", "solve", "synth", "run"])
def test_the_compile_options_are_on_every_command(command):
    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command").choices[command]
    opts = {o for a in sub._actions for o in a.option_strings}
    assert {"--eps", "--backend", "--timeout"} <= opts


@pytest.mark.parametrize("command", ["check", "dfa", "solve", "synth", "run", "sweep"])
def test_every_default_is_shown_in_help(command):
    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command").choices[command]
    text = sub.format_help()
    for a in sub._actions:
        if a.default in (None, False) or not a.option_strings or a.dest in ("help",):
            continue
        assert "default" in (sub._get_formatter()._get_help_string(a) or ""), (command, a.dest)
    assert "(default: 0)" in text or command not in ("synth", "run")   # --seed 0 is shown


@pytest.mark.parametrize("argv", [
    ["dfa", TIGER, "--svg", "/nonexistent/x.svg"],
    ["model", "export", TIGER, "-o", "/nonexistent/x.yaml"],
    ["solve", TIGER, "--horizon", "2", "--policy", "/nonexistent/p.json"],
    ["synth", TIGER, "--runs", "1", "--plot", "out.txt"],
    ["synth", TIGER, "--runs", "1", "--json", "/nonexistent/r.json"],
])
def test_output_paths_are_checked_before_the_work(argv, capsys, monkeypatch):
    import sciltl.compiler.frontend as fe
    # Nothing may be compiled, let alone run, before the output path is refused.
    monkeypatch.setattr(fe, "compile_program", lambda *a, **k: pytest.fail("compiled"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and ("no such directory" in err or "must end with" in err)


BAD_SPEC = """pomdp m { var x : 0..3 = 0; action up { x' = min(x + 1, 3); }
  observations o; observe { otherwise => o; } }
pred a := P(x == 3) >= 1;
spec good := F a;
spec bad := F a & G a;
"""


def test_a_bad_spec_blocks_only_the_commands_that_use_it(tmp_path, capsys):
    f = tmp_path / "s.sciltl"
    f.write_text(BAD_SPEC)
    assert main(["check", str(f)]) == 1                          # check checks every spec
    assert "spec `bad`" in capsys.readouterr().err
    assert main(["model", "export", str(f)]) == 0                # uses no spec
    assert main(["dfa", str(f), "--spec", "good"]) == 0
    capsys.readouterr()
    assert main(["dfa", str(f), "--spec", "bad"]) == 1
    assert "spec `bad`" in capsys.readouterr().err
    assert main(["solve", str(f), "--spec", "good", "--horizon", "3"]) == 0


@pytest.mark.parametrize("spec, shown", [("G true", "true"), ("F a & G true", "F a"),
                                         ("!F false", "true"), ("F F a & a & a", "F a & a")])
def test_specs_are_simplified_before_the_cosafe_check(spec, shown, tmp_path, capsys):
    f = tmp_path / "s.sciltl"
    f.write_text(BAD_SPEC.replace("F a & G a", spec))
    assert main(["check", str(f)]) == 0
    out, err = capsys.readouterr()
    assert f"spec `bad` simplifies to `{shown}`" in err
    assert f"bad: co-safe; NNF: {shown};" in out


def test_check_warns_when_the_initial_belief_decides_a_spec(tmp_path, capsys):
    f = tmp_path / "s.sciltl"
    f.write_text(BAD_SPEC.replace("F a & G a", "F P(x == 0) >= 1"))
    assert main(["check", str(f)]) == 0
    err = capsys.readouterr().err
    assert "warning: spec `bad` is already satisfied by the initial belief" in err
    assert "spec `good`" not in err


def test_solve_says_when_its_memory_estimate_is_past_the_cap(capsys):
    assert main(["solve", TIGER, "--horizon", "3", "--max-memory", "1M"]) in (0, 1)
    assert "the solver stops at --max-memory" in capsys.readouterr().err


def test_model_export_reads_back_with_a_standard_yaml_reader(tmp_path):
    import yaml

    from sciltl.formats import load_model
    f = tmp_path / "s.sciltl"
    f.write_text("""pomdp m { var sw : {on, off}; var ans : {yes, no, y, n, x0x10};
      action toggle { sw' = if sw == on then off else on; }
      observations yes, no; observe { when sw == on => yes; otherwise => no; } }
    spec s := F P(sw == off) >= 1;
    """)
    out = tmp_path / "m.yaml"
    assert main(["model", "export", str(f), "-o", str(out)]) == 0
    doc = yaml.safe_load(out.read_text())       # YAML 1.1: yes/no/on/off are booleans unquoted
    assert doc["variables"]["sw"] == ["on", "off"]
    assert doc["variables"]["ans"] == ["yes", "no", "y", "n", "x0x10"]
    assert doc["observations"] == ["yes", "no"]
    m = load_model(str(out))                     # and the project's own reader agrees
    assert m.observations == ("yes", "no") and m.domains[0] == ("on", "off")


def test_summary_steps_and_settings():
    from sciltl.experiments.stats import format_summary, settings_line
    base = {"runs": 3, "successes": 0, "success_rate": 0.0, "wilson95": (0.0, 0.5),
            "steps_success_mean": float("nan"), "steps_success_std": float("nan"),
            "failures": {}, "decisions": 3, "decision_time_mean": 0.01,
            "decision_time_median": 0.01, "sims_per_second": 1000.0, "horizon": 40,
            "settings": {"sims": 2000, "depth": 20, "c": 1.0, "rollout": "uniform",
                         "reuse": False, "time_budget": 0.5, "greedy_eps": 0.25}}
    text = format_summary(base)
    assert "nan" not in text and "none (no successful run)" in text
    one = dict(base, successes=1, steps_success_mean=7.0)
    assert "7 (one successful run: no deviation)" in format_summary(one)
    two = dict(base, successes=2, steps_success_mean=7.0, steps_success_std=1.0)
    assert "7.00 ± 1.00 (mean ± standard deviation over 2 runs)" in format_summary(two)
    line = settings_line(base["settings"], 40)
    assert line.startswith("horizon=40, time_budget=0.5s per decision, depth=20")
    assert "sims=" not in line and "greedy_eps" not in line
    # no option sets greedy_eps: shown only when the Python API moved it from its default
    assert "greedy_eps" not in settings_line(dict(base["settings"], rollout="greedy"))
    assert "greedy_eps=0.5" in settings_line(dict(base["settings"], rollout="greedy",
                                                  greedy_eps=0.5))


def test_run_json_lines_protocol_and_exit_codes(monkeypatch, capsys):
    import io
    import json
    # Observations by name or by index; the input ends before the run does: exit 5.
    monkeypatch.setattr("sys.stdin", io.StringIO("hear_left\n0\n"))
    assert main(["run", TIGER, "--sims", "200", "--depth", "8", "--json-lines"]) == 5
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert lines[0] == {"schema": "sciltl/run/1", "step": 0, "action": "listen",
                        "action_index": 0}
    seen = lines[1]
    assert seen["observation"] == "hear_left" and seen["status"] == "running"
    assert seen["atoms"]["b[tiger_left] > 0.95"] == pytest.approx(0.85)
    assert seen["propositions"] == {"opened": False, "sure": False, "safe": False}
    assert lines[3]["observation"] == "hear_left"           # "0" is hear_left's index
    assert lines[-1] == {"schema": "sciltl/run/1", "outcome": "input ended", "steps": 2}


def test_run_exit_code_when_accepted(monkeypatch, capsys):
    import io
    monkeypatch.setattr("sys.stdin", io.StringIO("hear_left\n" * 10))
    assert main(["run", TIGER, "--sims", "400", "--depth", "8"]) == 0
    assert "accepted" in capsys.readouterr().err


def test_plot_draws_the_spec_atoms_for_any_model(tmp_path):
    pytest.importorskip("matplotlib")
    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    from sciltl.experiments.figures import atom_traces, is_binf_spec
    from sciltl.runtime.labeling_eval import compile_labeling
    out = tmp_path / "atoms.png"
    assert main(["synth", TIGER, "--runs", "2", "--sims", "50", "--horizon", "6", "--quiet",
                 "--plot", str(out)]) == 0
    assert out.stat().st_size > 1000
    c = compile_file(TIGER)
    lab = lower(c.abstraction)
    assert not is_binf_spec(lab, c.program.model)
    drone = compile_file(EXAMPLES / "drone.sciltl")
    assert is_binf_spec(lower(drone.abstraction), drone.program.model)   # Figure 1's case
    from sciltl.experiments.episodes import EpisodeResult
    r = EpisodeResult(0, 0, "accepted", 1, actions=[0], observations=[0])
    vals, qs = atom_traces(r, c.program.model, compile_labeling(lab, 4), c.dfa)
    assert vals.shape == (2, 4) and qs.tolist()[0] == 0
    assert vals[1].tolist()[1] == pytest.approx(0.85)      # b[tiger_left] after hear_left


@pytest.mark.parametrize("argv", [
    ["synth", "examples/tiger.sciltl", "--sims", "\u0663"],          # Arabic-Indic 3
    ["synth", "examples/tiger.sciltl", "--runs", "1", "--horizon", "\uff12"],   # fullwidth 2
    ["synth", "examples/tiger.sciltl", "--c", "\uff11.\uff15"],
    ["solve", "examples/tiger.sciltl", "--horizon", "\u0663"],
    ["check", "examples/drone.sciltl", "--set", "N=\u0663"],
])
def test_numbers_in_options_are_ascii(argv, capsys):
    # int() and float() read every script's digits; an option, like the language, does not
    # (docs/reliability.md): a usage or input error naming the option, never a run with 3.

    argv = [str(EXAMPLES / a[len("examples/"):]) if a.startswith("examples/") else a
            for a in argv]
    try:
        rc = main(argv)
    except SystemExit as e:         # argparse's usage error
        rc = e.code
    assert rc in (1, 2)
    err = capsys.readouterr().err
    assert "ASCII" in err or "unexpected character" in err, err


def test_numbers_in_a_spec_are_ascii(tmp_path, capsys):
    f = tmp_path / "a.sciltl"
    f.write_text("pomdp m { var x : 0..\u0663 = 0; action go { } observations o; "
                 "observe { otherwise => o; } }\npred p := P(x == 0) > 0.5;\nspec s := F p;\n",
                 encoding="utf-8")
    assert main(["check", str(f)]) == 1
    assert "1:22: error: unexpected character '\u0663'" in capsys.readouterr().err


def test_sims_has_one_limit(capsys):
    # A decision's tree holds the root and one node per simulation, MAX_TREE_NODES in all:
    # --sims past MAX_SIMS is a usage error before anything is compiled (it used to pass the
    # option's own limit, one higher, and fail after compiling), and check_limits agrees.
    from sciltl.runtime.limits import MAX_SIMS, MAX_TREE_NODES, MCTSSettings, check_limits

    assert MAX_SIMS + 1 == MAX_TREE_NODES
    p = build_parser()
    assert p.parse_args(["synth", TIGER, "--sims", str(MAX_SIMS)]).sims == MAX_SIMS
    with pytest.raises(SystemExit) as e:
        p.parse_args(["synth", TIGER, "--sims", str(MAX_SIMS + 1)])
    assert e.value.code == 2
    from sciltl.compiler.frontend import compile_file
    m = compile_file(TIGER).program.model
    check_limits(m, MCTSSettings(sims=MAX_SIMS))
    with pytest.raises(Exception, match="tree is limited"):
        check_limits(m, MCTSSettings(sims=MAX_SIMS + 1))
