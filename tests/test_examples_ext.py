"""The examples of action families, did(...) and conditional probabilities, solved exactly and
compared with the values computed by hand in their opening comments."""
from __future__ import annotations

import pytest

from sciltl.api import solve_spec
from sciltl.compiler.frontend import compile_file, compile_text
from sciltl.errors import SciltlError
from sciltl.testing.dense import dense_O

from conftest import EXAMPLES


@pytest.mark.parametrize("horizon, value", [(1, 0.0), (2, 0.3), (3, 0.6), (4, 1.0)])
def test_faults_by_hand(horizon, value):
    c = compile_file(EXAMPLES / "faults.sciltl", spec="fix")
    assert c.program.model.actions == ("ping[0]", "ping[1]", "ping[2]",
                                       "repair[0]", "repair[1]", "repair[2]")
    assert solve_spec(c, horizon=horizon).value == pytest.approx(value)


@pytest.mark.parametrize("horizon", [2, 3])
def test_clinic_by_hand(horizon):
    c = compile_file(EXAMPLES / "clinic.sciltl")
    r = solve_spec(c, horizon=horizon)
    assert r.value == pytest.approx(11 / 30)
    assert r.best_action_names == ["swab"]


def test_a_family_grows_with_its_constant():
    c = compile_file(EXAMPLES / "faults.sciltl", spec="locate", sets={"K": "5"})
    m = c.program.model
    assert m.n_states == 5 and len(m.actions) == 10
    # Every member observes with its own index: ping[4] echoes only on fault 4.
    a = m.actions.index("ping[4]")
    assert m.obs_prob(a, 4, m.observations.index("echo")) == pytest.approx(0.9)
    assert m.obs_prob(a, 0, m.observations.index("echo")) == 0.0


FAM = """pomdp f { var x : 0..2; action ping[j in 0..2] { } observations e, s;
  OBSERVE }
spec s := F P(x == 0) > 0.9;
"""


def test_observe_after_one_member_and_errors():
    c = compile_text(FAM.replace("OBSERVE", "observe after ping[1] { otherwise => e; }\n"
                                            "observe { otherwise => s; }"))
    m = c.program.model
    m_O = dense_O(m)
    assert m_O[1, :, 0].tolist() == [1.0, 1.0, 1.0] and m_O[0, :, 1].tolist() == [1.0] * 3
    with pytest.raises(SciltlError, match=r"`ping\[5\]` is not in the family `ping`"):
        compile_text(FAM.replace("OBSERVE", "observe after ping[5] { otherwise => e; }\n"
                                            "observe { otherwise => s; }"))
    with pytest.raises(SciltlError, match="the action family `ping` is empty"):
        compile_text(FAM.replace("0..2]", "2..1]").replace("OBSERVE",
                                                            "observe { otherwise => s; }"))
    # The family's own error, once: not also "has no actions" for the model it emptied.
    with pytest.raises(SciltlError) as e:
        compile_text(FAM.replace("0..2]", "0..19999]").replace("OBSERVE",
                                                                "observe { otherwise => s; }"))
    assert [d.message for d in e.value.diagnostics] == [
        "the action family `ping` has 20000 actions, more than 10000"]
