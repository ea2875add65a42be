"""The sciltl compiler: parse -> AST -> check -> desugar + NNF -> abstraction -> DFA."""
