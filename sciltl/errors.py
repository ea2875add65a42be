"""Source spans and user-facing errors (``file:line:col: error: ...`` with a caret)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Span:
    """A region of a source file; lines and columns are 1-based, ``end_col`` exclusive."""

    file: str
    line: int
    col: int
    end_line: int
    end_col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass
class Diagnostic:
    """One error (or note) about a place in a source."""

    message: str
    span: Span | None = None
    severity: str = "error"
    notes: list[str] = field(default_factory=list)

    def render(self, sources: "SourceMap | None" = None) -> str:
        """The text the CLI prints: location, message, source line with a caret, notes."""
        if self.span is None or self.span.line == 0:
            head = f"sciltlc: {self.severity}: {self.message}"
            lines = [head]
        else:
            lines = [f"{self.span}: {self.severity}: {self.message}"]
            text = sources.line(self.span.file, self.span.line) if sources else None
            if text is not None:
                text = text.rstrip("\n").expandtabs(1)
                if self.span.end_line == self.span.line:
                    width = self.span.end_col - self.span.col
                else:   # only the span's first line is shown: underline to its end
                    width = len(text.rstrip()) - self.span.col + 1
                col = self.span.col
                # A long line is shown around the caret (a 2 MB line was printed whole).
                if len(text) > MAX_SHOWN:
                    lo = max(0, col - 1 - MAX_SHOWN // 2)
                    text = ("..." if lo else "") + text[lo:lo + MAX_SHOWN] + (
                        "..." if lo + MAX_SHOWN < len(text) else "")
                    col = col - lo + (3 if lo else 0)
                    width = min(width, MAX_SHOWN)
                lines.append("    " + text)
                lines.append("    " + " " * (col - 1) + "^" + "~" * max(0, width - 1))
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


MAX_SHOWN = 160     # characters of a source line shown under an error, around the caret


class SourceMap:
    """The texts of the files a compilation read, for printing source lines under errors."""

    def __init__(self) -> None:
        self._texts: dict[str, list[str]] = {}

    def add(self, file: str, text: str) -> None:
        """Remember ``text`` as the contents of ``file``."""
        self._texts[file] = text.splitlines()

    def line(self, file: str, line: int) -> str | None:
        """Line ``line`` (1-based) of ``file``, or None if the file or line is unknown."""
        lines = self._texts.get(file)
        if lines is None or not 1 <= line <= len(lines):
            return None
        return lines[line - 1]


class SciltlError(Exception):
    """A user-caused error: carries one or more diagnostics; the CLI prints them and exits 1."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic | str, span: Span | None = None):
        if isinstance(diagnostics, str):
            diagnostics = [Diagnostic(diagnostics, span)]
        elif isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = list(diagnostics)
        super().__init__("; ".join(d.message for d in self.diagnostics))

    def render(self, sources: SourceMap | None = None) -> str:
        """All diagnostics rendered, one after another."""
        return "\n".join(d.render(sources) for d in self.diagnostics)


class CommandLineError(SciltlError):
    """An error in a command-line value rather than in a file (``--set NN=7`` naming no
    constant): the CLI exits 2 for it, as for its other usage errors."""


class DiagnosticBag:
    """Collects independent errors so that several can be reported together."""

    def __init__(self) -> None:
        self.items: list[Diagnostic] = []

    def error(self, message: str, span: Span | None = None, *notes: str) -> None:
        """Record one error, with optional notes."""
        self.items.append(Diagnostic(message, span, notes=list(notes)))

    def extend(self, err: SciltlError) -> None:
        """Record every diagnostic of ``err``."""
        self.items.extend(err.diagnostics)

    def raise_if_any(self) -> None:
        """Raise one SciltlError carrying everything recorded, if anything was: each error once
        (a shared block checked under several actions reports its error once), in source order
        (errors without a place, such as the command line's, first)."""
        if self.items:
            raise SciltlError(ordered(self.items))

    def __bool__(self) -> bool:
        return bool(self.items)


def ordered(items: list[Diagnostic]) -> list[Diagnostic]:
    """``items`` without repeats (same message, place and notes), sorted by place, stably."""
    seen: set[tuple] = set()
    out = []
    for d in items:
        key = (d.message, d.span, d.severity, tuple(d.notes))
        if key not in seen:
            seen.add(key)
            out.append(d)

    def place(d: Diagnostic) -> tuple:
        sp = d.span
        return (0, "", 0, 0) if sp is None else (1, sp.file, sp.line, sp.col)

    return sorted(out, key=place)


def read_bytes(path: "str | Path", what: str = "file") -> bytes:
    """A user's file as bytes; missing or unreadable is a ``SciltlError``."""
    p = Path(path)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise SciltlError(f"no such {what}: {p}") from None
    except IsADirectoryError:
        raise SciltlError(f"{p}: is a directory, not a {what}") from None
    except OSError as e:
        raise SciltlError(f"cannot read {p}: {e.strerror or e}") from None


def read_text(path: "str | Path", what: str = "file") -> str:
    """A user's file as text; missing, unreadable or not UTF-8 is a ``SciltlError``."""
    p = Path(path)
    try:
        text = read_bytes(p, what).decode("utf-8")
    except UnicodeDecodeError as e:
        raise SciltlError(f"{p}: not a UTF-8 text file ({e.reason} at byte {e.start})") from None
    # Line ends as text mode reads them (universal newlines): CRLF and a lone CR are a newline.
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    # A byte-order mark some editors write is not part of the text.
    return text[1:] if text.startswith("\ufeff") else text

