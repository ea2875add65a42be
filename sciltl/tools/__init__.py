"""Editor and documentation tooling: the Pygments lexer (``lexer``) and the language server
(``lsp``, behind the ``lsp`` extra). Nothing here is on the compiler's or the runtime's path."""
