"""Error messages a new user hit (issue 12): each error once, in source order, at the right place,
in the user's words (no lark internals), and only suggestions that can be written."""
from __future__ import annotations

import pytest

from sciltl.cli import main
from sciltl.compiler.check.checker import check_text
from sciltl.errors import SciltlError

MODEL = """pomdp m {
  var h : {a, c};
  actions go, stay, x1, x2;
  action go { }
  action stay { }
  action x1 { }
  action x2 { }
  observations o1, o2;
  OBSERVE
}
pred sure := P(h == a) > 0.9;
spec s := F sure;
"""


def _errors(src: str) -> list[str]:
    with pytest.raises(SciltlError) as info:
        check_text(src, "f.sciltl")
    return [f"{d.span.line}:{d.span.col}: {d.message}" if d.span else d.message
            for d in info.value.diagnostics]


def test_shared_observe_block_reports_each_unknown_name_once():
    src = MODEL.replace("OBSERVE", "observe { when h == zz => o1; when yy == a => o2; "
                                   "otherwise => o1; }")
    assert _errors(src) == ["9:23: unknown name `zz`", "9:38: unknown name `yy`"]


def test_unknown_actions_in_observe_after_do_not_stop_the_check():
    src = MODEL.replace("OBSERVE", "observe after go, nope1 { otherwise => o1; }\n"
                                   "  observe after stya { when qq => o1; otherwise => o1; }\n"
                                   "  observe { otherwise => o3; }")
    src = src.replace("pred sure := P(h == a) > 0.9;", "pred sure := P(h == zz) > 0.9;")
    assert _errors(src) == [
        "9:21: unknown action `nope1` in `observe after`",
        "10:17: unknown action `stya` in `observe after`; did you mean `stay`?",
        "10:29: unknown name `qq`",                 # the unused block is checked too
        "11:26: unknown name `o3`",
        "13:21: unknown name `zz`",
    ]


def test_no_lark_terminal_names_in_syntax_errors():
    src = MODEL.replace("OBSERVE", "observe { otherwise => o1; }").replace(
        "spec s := F sure;", "spec s := F[<5] sure;")
    (msg,) = _errors(src)
    assert "__ANON" not in msg and "(expected '<=')" in msg


def test_missing_semicolon_points_at_the_end_of_its_line():
    src = MODEL.replace("OBSERVE", "observe { otherwise => o1; }").replace(
        "pred sure := P(h == a) > 0.9;", "pred sure := P(h == a) > 0.9")
    assert _errors(src) == ["11:29: syntax error: missing ';' (found 'spec' on line 12)"]


def test_comparing_a_belief_term_with_a_boolean_names_the_comparison():
    src = MODEL.replace("OBSERVE", "observe { otherwise => o1; }").replace("> 0.9", "> true")
    (msg,) = _errors(src)
    assert msg == ("11:26: `>` compares a belief term with a number or another belief term, "
                   "not with a boolean")


def test_set_errors_point_into_the_set_text(tmp_path, capsys):
    f = tmp_path / "d.sciltl"
    f.write_text("const N = 2;\n" + MODEL.replace("OBSERVE", "observe { otherwise => o1; }"))
    assert main(["check", str(f), "--set", "N=abc"]) == 1
    err = capsys.readouterr().err
    assert err.splitlines()[0] == "<--set N>:1:1: error: unknown name `abc`"
    assert err.splitlines()[2] == "    ^~~"


CASSANDRA = """states: tiger-left tiger-right
actions: listen open-left
observations: hear-left hear-right
start: uniform
T:listen
identity
T:open-left
uniform
O:listen
0.85 0.15
0.15 0.85
O:open-left
uniform
"""


def test_quoted_state_names_of_a_cassandra_model(tmp_path):
    (tmp_path / "t.POMDP").write_text(CASSANDRA)
    ok = ('model "t.POMDP";\npred l := b["tiger-left"] > 0.9;\n'
          'pred r := P(state == "tiger-right") > 0.9;\nspec s := F (l | r);\n')
    (tmp_path / "ok.sciltl").write_text(ok)
    from sciltl.compiler.check.checker import check_file
    prog = check_file(tmp_path / "ok.sciltl")
    assert set(prog.preds) == {"l", "r"}
    bad = 'model "t.POMDP";\npred l := b[tiger_left] > 0.9;\npred r := b["tiger-rigth"] > 0.9;\n'
    (tmp_path / "bad.sciltl").write_text(bad)
    with pytest.raises(SciltlError) as info:
        check_file(tmp_path / "bad.sciltl")
    msgs = [d.message for d in info.value.diagnostics]
    # Only what can be written is suggested: the name quoted.
    assert msgs == ['unknown name `tiger_left`; did you mean `"tiger-left"`?',
                    'no value named "tiger-rigth" in the model; did you mean `"tiger-right"`?']


def test_observe_with_an_unavailable_action_says_so():
    from sciltl import compile_text
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.belief import initial_belief, update
    c = compile_text("""pomdp m {
      var bat : 0..1 = 0;
      action sample requires bat > 0 { }
      action wait { }
      observations o;
      observe { otherwise => o; }
    }
    spec s := F P(bat == 1) >= 1;""")
    lower(c.abstraction)
    m = c.program.model
    with pytest.raises(SciltlError, match="action 'sample' is not available in the current "
                                          "belief.*available: wait"):
        update(m, initial_belief(m), "sample", "o")
