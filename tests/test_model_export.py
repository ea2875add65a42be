"""`sciltlc model export` writes any model in the YAML schema, and specs check against it."""
from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from sciltl.cli import main
from sciltl.compiler.check.checker import check_file
from sciltl.errors import SciltlError
from sciltl.formats import load_model
from sciltl.testing.dense import dense_O

from conftest import EXAMPLES


def _same(m1, m2):
    assert m1.var_names == m2.var_names and m1.domains == m2.domains
    assert m1.actions == m2.actions and m1.observations == m2.observations
    assert np.array_equal(m1.values, m2.values)
    assert np.allclose(m1.init, m2.init) and np.allclose(dense_O(m1), dense_O(m2))
    assert np.array_equal(m1.T_indptr, m2.T_indptr)
    for a in range(m1.n_actions):
        assert np.array_equal(m1.T_indices[a], m2.T_indices[a])
        assert np.allclose(m1.T_probs[a], m2.T_probs[a])


@pytest.mark.parametrize("name", ["drone", "tiger", "rover", "patrol"])
def test_export_round_trips(name, tmp_path, capsys):
    out = tmp_path / f"{name}.yaml"
    assert main(["model", "export", str(EXAMPLES / f"{name}.sciltl"), "-o", str(out)]) == 0
    _same(check_file(EXAMPLES / f"{name}.sciltl").model, load_model(out))


def test_shipped_drone_yaml_is_the_case_study():
    _same(check_file(EXAMPLES / "drone.sciltl").model, load_model(EXAMPLES / "drone.yaml"))


def test_spec_checks_against_an_external_model(tmp_path):
    prog = check_file(EXAMPLES / "drone.sciltl", model_path=str(EXAMPLES / "drone.yaml"))
    assert prog.model.n_states == 256 and prog.preds["located"].n_atoms == 256


def test_name_mismatch_with_an_external_model_points_at_the_name(tmp_path):
    f = tmp_path / "s.sciltl"
    f.write_text(f'model "{EXAMPLES / "drone.yaml"}";\n'
                 'pred p := P(zz == 1) > 0.5;\nspec s := F p;\n')
    with pytest.raises(SciltlError) as e:
        check_file(f)
    d = e.value.diagnostics[0]
    assert d.message == "unknown name `zz`" and (d.span.line, d.span.col) == (2, 13)


def test_pomdp_model_states_are_named_by_one_variable():
    prog = check_file(EXAMPLES / "corridor.sciltl")
    assert prog.model.var_names == ("state",)
    assert prog.preds["at_right"].tree.idx == (3,)


def test_grammar_ships_in_the_installed_package():
    import sciltl
    if "site-packages" not in (sciltl.__file__ or ""):
        pytest.skip("running from a source checkout; the wheel carries sciltl/grammar/sciltl.lark")
    assert resources.files("sciltl").joinpath("grammar/sciltl.lark").is_file()


def _pinned_cases():
    from tests import pins

    return pins.cases()


@pytest.mark.parametrize("name", sorted(_pinned_cases()))
def test_every_model_that_loads_reads_back_from_its_yaml(name):
    # The YAML writer's output reads back as the same model, bit for bit (the digest of
    # tests/pins.py: states, variables, names, T, O, the start): composite observation names
    # (`obs_sensor=ogood,robot=s00`, POMDPX and PRISM) and actions of a family (`ping[0]`) are
    # quoted, where plain they read back split.
    from tests import pins
    from sciltl.formats.yaml_model import dump_yaml, parse_yaml

    m = _pinned_cases()[name]().program.model
    assert pins._model_digest(parse_yaml(dump_yaml(m), name)) == pins._model_digest(m)
