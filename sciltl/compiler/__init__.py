"""The sciltl compiler: parse -> AST -> check -> NNF -> abstraction -> DFA."""
