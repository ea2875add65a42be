"""Text to syntax tree: the lark grammar, the AST, the printer."""
