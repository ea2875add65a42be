"""Every dispatch over formula or AST classes fails loudly on a class it does not know."""
from __future__ import annotations

from dataclasses import dataclass

import pytest

from sciltl.compiler.abstraction import abstract
from sciltl.compiler.automata import build_dfa, mona, native
from sciltl.compiler.check.evaluate import Evaluator, Scope
from sciltl.compiler.passes.cosafe import cosafe_violations
from sciltl.compiler.passes.desugar import desugar, desugar_all, unroll_bounded
from sciltl.compiler.passes.nnf import is_nnf, to_nnf
from sciltl.compiler.syntax import ast as A
from sciltl.compiler.syntax.printer import expr, print_program
from sciltl.core import ltl
from sciltl.core.ltl import And, Eventually, Not, Prop
from sciltl.testing.semantics import eval_finite, eval_lasso
from sciltl.verify.storm import ltl_formula


@dataclass(frozen=True)
class Mystery(ltl.Formula):
    """A formula class no pass knows."""


class MysteryBinary(ltl._Binary):
    """A binary node that is none of the known ones (it has the shape, not the meaning)."""


def shapes():
    m = Mystery()
    return [m, And(Prop("a"), m), Eventually(Not(m)), MysteryBinary(Prop("a"), Prop("b"))]


PASSES = {
    "walk": lambda f: list(ltl.walk(f)),
    "fold": lambda f: ltl.fold(f, lambda g, kids: None),
    "rebuild": lambda f: ltl.rebuild(f, f.children()) if isinstance(f, Mystery) else
    ltl.rebuild(MysteryBinary(Prop("a"), Prop("b")), (Prop("a"), Prop("b"))),
    "to_text": ltl.to_text,
    "desugar": desugar,
    "unroll_bounded": unroll_bounded,
    "desugar_all": desugar_all,
    "to_nnf": to_nnf,
    "is_nnf": is_nnf,
    "cosafe": cosafe_violations,
    "abstract": abstract,
    "native.build_symbolic": lambda f: native.build_symbolic(f, ("a", "b")),
    "native.build_dfa": lambda f: native.build_dfa(f, ("a", "b")),
    "mona.to_ltlf2dfa_text": lambda f: mona.to_ltlf2dfa_text(f, {"a": 0, "b": 1}),
    "build_dfa native": lambda f: build_dfa(f, "native"),
    "build_dfa mona": lambda f: build_dfa(f, "mona"),
    "storm.ltl_formula": lambda f: ltl_formula(f, {"a": "a", "b": "b"}),
    "eval_finite": lambda f: eval_finite(f, [frozenset("a")]),
    "eval_lasso": lambda f: eval_lasso(f, [], [frozenset("a")]),
}


@pytest.mark.parametrize("name", list(PASSES))
@pytest.mark.parametrize("shape", range(len(shapes())))
def test_unknown_formula_class_is_a_type_error(name, shape):
    f = shapes()[shape]
    with pytest.raises(TypeError, match="Mystery"):
        PASSES[name](f)


@dataclass(frozen=True)
class MysteryExpr(A.Expr):
    pass


@dataclass(frozen=True)
class MysteryDecl(A.Node):
    pass


def test_unknown_ast_class_is_a_type_error():
    with pytest.raises(TypeError, match="MysteryExpr"):
        expr(MysteryExpr())
    with pytest.raises(TypeError, match="MysteryExpr"):
        Evaluator().ev(MysteryExpr(), Scope({}, {}, {}))
    with pytest.raises(TypeError, match="MysteryDecl"):
        print_program(A.Program([MysteryDecl()]))
