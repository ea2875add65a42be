"""``sciltlc lsp``: a language server for ``.sciltl`` files, on pygls (the ``lsp`` extra).

It checks a document each time it is opened, changed or saved and publishes the checker's
diagnostics (with their spans and notes); it answers hover (a predicate's atoms, a spec's NNF and
co-safe verdict, a variable's domain, a constant's value), go-to-definition (constants, defs,
predicates, specs, the model's variables, actions, states and observations), completion of
declared names and keywords, and the document's outline. What it says comes
from ``sciltl.tools.analysis``; this module only speaks the protocol.

It talks over stdin/stdout: point an editor's generic LSP client at ``sciltlc lsp`` for files
ending in ``.sciltl`` (``editors/README.md`` shows how for several editors).
"""
from __future__ import annotations

import sys
from typing import BinaryIO, Optional

from lsprotocol import types as lsp
from pygls.lsp.server import LanguageServer
from pygls.uris import to_fs_path
from pygls.workspace import TextDocument

from sciltl._version import __version__
from sciltl.errors import Diagnostic, Span
from sciltl.tools.analysis import MODEL_PARTS, Analysis, Symbol, analyze
from sciltl.tools.lsp_framing import FramedInput


class SciltlServer(LanguageServer):
    """The server, with the latest analysis of each open document."""

    def __init__(self) -> None:
        super().__init__("sciltl", __version__,
                         text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental)
        self.analyses: dict[str, Analysis] = {}
        # The names of each document's last text that parsed: while a line is being typed
        # the text rarely parses, and completion still offers what the file declares.
        self.names: dict[str, dict[str, Symbol]] = {}

    def start_io(self, stdin: Optional[BinaryIO] = None,
                 stdout: Optional[BinaryIO] = None) -> None:
        """Serve over the streams, the input checked frame by frame (``lsp_framing``): a
        malformed header is dropped, never the server."""
        raw = stdin if stdin is not None else sys.stdin.buffer
        super().start_io(FramedInput(raw), stdout)  # type: ignore[arg-type]

    def refresh(self, uri: str) -> Analysis:
        """Check the document's current text and publish its diagnostics."""
        doc = self.workspace.get_text_document(uri)
        a = analyze(doc.source, _file_of(uri))
        self.analyses[uri] = a
        if a.symbols:
            self.names[uri] = a.symbols
        self.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(
            uri=uri, version=doc.version,
            diagnostics=[to_lsp_diagnostic(d, a, doc) for d in a.diagnostics]))
        return a

    def analysis(self, uri: str) -> Analysis:
        """The analysis of the document's current text (made now if there is none yet)."""
        a = self.analyses.get(uri)
        doc = self.workspace.get_text_document(uri)
        if a is None or a.text != doc.source:
            a = self.refresh(uri)
        return a


def _file_of(uri: str) -> str:
    """The file system path of a ``file:`` URI (so ``model "x.yaml";`` is found beside it); the
    URI itself for an unsaved buffer."""
    return to_fs_path(uri) or uri


def _range(span: Span, doc: TextDocument) -> lsp.Range:
    """A compiler span (1-based, Python characters) as a protocol range (0-based, the client's
    code units)."""
    start = lsp.Position(line=max(span.line - 1, 0), character=max(span.col - 1, 0))
    end = lsp.Position(line=max(span.end_line - 1, 0), character=max(span.end_col - 1, 0))
    return doc.position_codec.range_to_client_units(doc.lines, lsp.Range(start=start, end=end))


def to_lsp_diagnostic(d: Diagnostic, a: Analysis, doc: TextDocument) -> lsp.Diagnostic:
    """A checker diagnostic as the protocol's: at its span when the span is in this document,
    else at the top of the document with the place it names in the message."""
    message = d.message
    if d.span is not None and d.span.line > 0 and d.span.file == a.file:
        rng = _range(d.span, doc)
    else:
        if d.span is not None and d.span.line > 0:
            message = f"{d.span}: {message}"
        rng = lsp.Range(start=lsp.Position(line=0, character=0),
                        end=lsp.Position(line=0, character=0))
    if d.notes:
        message += "\n" + "\n".join(f"note: {n}" for n in d.notes)
    severity = {"error": lsp.DiagnosticSeverity.Error, "warning": lsp.DiagnosticSeverity.Warning,
                "note": lsp.DiagnosticSeverity.Information}.get(d.severity,
                                                                 lsp.DiagnosticSeverity.Error)
    return lsp.Diagnostic(range=rng, message=message, severity=severity, source="sciltl")


def _position(doc: TextDocument, pos: lsp.Position) -> tuple[int, int]:
    p = doc.position_codec.position_from_client_units(
        doc.lines, lsp.Position(line=pos.line, character=pos.character))
    return p.line, p.character


def make_server() -> SciltlServer:
    """A server with every feature registered (each call a fresh one, for tests)."""
    server = SciltlServer()

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: SciltlServer, params: lsp.DidOpenTextDocumentParams) -> None:
        ls.refresh(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: SciltlServer, params: lsp.DidChangeTextDocumentParams) -> None:
        ls.refresh(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_SAVE)
    def did_save(ls: SciltlServer, params: lsp.DidSaveTextDocumentParams) -> None:
        # A model file beside it may have changed: check again.
        ls.refresh(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: SciltlServer, params: lsp.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.analyses.pop(uri, None)
        ls.names.pop(uri, None)
        ls.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri=uri,
                                                                          diagnostics=[]))

    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    def hover(ls: SciltlServer, params: lsp.HoverParams) -> Optional[lsp.Hover]:
        uri = params.text_document.uri
        doc = ls.workspace.get_text_document(uri)
        line, col = _position(doc, params.position)
        found = ls.analysis(uri).hover(line, col)
        if found is None:
            return None
        text, span = found
        return lsp.Hover(contents=lsp.MarkupContent(kind=lsp.MarkupKind.Markdown, value=text),
                         range=_range(span, doc))

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: SciltlServer, params: lsp.DefinitionParams) -> Optional[lsp.Location]:
        uri = params.text_document.uri
        doc = ls.workspace.get_text_document(uri)
        line, col = _position(doc, params.position)
        span = ls.analysis(uri).definition(line, col)
        if span is None:
            return None
        return lsp.Location(uri=uri, range=_range(span, doc))

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION)
    def completion(ls: SciltlServer, params: lsp.CompletionParams) -> lsp.CompletionList:
        uri = params.text_document.uri
        doc = ls.workspace.get_text_document(uri)
        line, col = _position(doc, params.position)
        a = ls.analysis(uri)
        names = a.symbols or ls.names.get(uri, {})
        items = [lsp.CompletionItem(label=name, detail=kind,
                                    kind=_COMPLETION_KINDS.get(kind, lsp.CompletionItemKind.Text))
                 for name, kind in a.completions(line, col, names)]
        return lsp.CompletionList(is_incomplete=False, items=items)

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def document_symbol(ls: SciltlServer,
                        params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
        uri = params.text_document.uri
        doc = ls.workspace.get_text_document(uri)
        return outline(ls.analysis(uri), doc)

    return server


_KINDS = {"constant": lsp.SymbolKind.Constant, "def": lsp.SymbolKind.Function,
          "predicate": lsp.SymbolKind.Boolean, "spec": lsp.SymbolKind.Event,
          "model": lsp.SymbolKind.Class, "variable": lsp.SymbolKind.Variable,
          "action": lsp.SymbolKind.Method, "state": lsp.SymbolKind.EnumMember,
          "observation": lsp.SymbolKind.EnumMember}


_COMPLETION_KINDS = {
    "constant": lsp.CompletionItemKind.Constant, "def": lsp.CompletionItemKind.Function,
    "predicate": lsp.CompletionItemKind.Variable, "spec": lsp.CompletionItemKind.Event,
    "model": lsp.CompletionItemKind.Class, "variable": lsp.CompletionItemKind.Field,
    "action": lsp.CompletionItemKind.Method, "state": lsp.CompletionItemKind.EnumMember,
    "observation": lsp.CompletionItemKind.EnumMember, "keyword": lsp.CompletionItemKind.Keyword}


def outline(a: Analysis, doc: TextDocument) -> list[lsp.DocumentSymbol]:
    """The document's declarations for an editor's outline: constants, defs, predicates, specs
    and the model, with the model's variables, actions, states and observations inside it."""
    top: list[lsp.DocumentSymbol] = []
    parts: list[lsp.DocumentSymbol] = []      # the model's, in declaration order
    model: Optional[lsp.DocumentSymbol] = None
    for sym in a.symbols.values():
        name_range = _range(sym.span, doc)
        item = lsp.DocumentSymbol(
            name=sym.name, kind=_KINDS[sym.kind], detail=sym.kind,
            range=_range(sym.decl, doc) if sym.decl is not None else name_range,
            selection_range=name_range)
        if sym.kind == "model":
            model = item
        (parts if sym.kind in MODEL_PARTS and model is not None else top).append(item)
    if model is not None:
        model.children = parts
    return top


def serve(stdin: Optional[BinaryIO] = None, stdout: Optional[BinaryIO] = None) -> None:
    """Run the server over the given streams (standard input and output by default) until the
    client says exit."""
    make_server().start_io(stdin, stdout)
