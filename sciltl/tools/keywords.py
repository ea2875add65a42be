"""The words of the language, as grammar/sciltl.lark reserves them: shared by the Pygments
lexer (``lexer``), the completions of the language server (``analysis``) and, by copy, the
TextMate grammar of ``editors/``. tests/test_editors.py checks them against the grammar."""
from __future__ import annotations

# Words that open a top-level declaration.
DECLARATIONS = ("const", "def", "model", "pred", "spec", "pomdp")
# Words of a pomdp block.
MODEL_KEYWORDS = ("reachable", "var", "states", "actions", "observations", "range", "init",
                  "uniform", "weights", "where", "action", "requires", "every", "step",
                  "identity", "observe", "after", "when", "otherwise")
# Words of expressions.
EXPR_KEYWORDS = ("if", "then", "else", "in", "given")
CONSTANTS = ("true", "false")
# Operators written as words (the grammar's QUANT, OR, AND and NOT terminals).
WORD_OPERATORS = ("and", "or", "not", "any", "all")
# Single-letter temporal operators (TEMPORAL, UNTIL, BOUNDED, BOUNDED_U, NEXT_K).
TEMPORAL = ("X", "F", "G", "U", "R", "W")

KEYWORDS = DECLARATIONS + MODEL_KEYWORDS + EXPR_KEYWORDS + CONSTANTS + WORD_OPERATORS
