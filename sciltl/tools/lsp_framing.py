"""The language server's input, checked frame by frame before the protocol library reads it.

LSP messages are framed by headers (``Content-Length: N``, a blank line) and ``N`` bytes of
JSON. The library's reader trusts the header: 5,000 digits made ``int()`` raise and killed the
server, and ``10**12`` had it wait for, or allocate, a terabyte. ``FramedInput`` sits between
standard input and the library: it reads each header block itself, within ``MAX_HEADER_LINE``
bytes a line and ``MAX_HEADERS`` lines, and passes on only a well-formed one whose length is
ASCII digits and at most ``MAX_MESSAGE`` bytes (normalised to the one header the library
reads), then exactly that many bytes of body. A malformed block is dropped with a line on
standard error, and the stream is resynchronised at the next ``Content-Length:`` header; a
message whose header was dropped gets no answer (it has no id anyone could match), every
well-formed one is passed on unchanged.
"""
from __future__ import annotations

import sys
from collections import deque
from typing import BinaryIO

MAX_HEADER_LINE = 1 << 12       # bytes of one header line
MAX_HEADERS = 32                # header lines of one message
MAX_MESSAGE = 1 << 25           # 32 MiB of JSON in one message (a document is sent whole)
_KEY = b"content-length:"


class FramedInput:
    """A binary stream with ``readline`` and ``read``, as the library reads its input."""

    def __init__(self, raw: BinaryIO, log: BinaryIO | None = None) -> None:
        self.raw = raw
        self.log = log
        self._lines: deque[bytes] = deque()
        self._body = 0          # bytes of body the current message may still read
        self._carry = b""       # the start of a header line found inside a dropped body
        self.dropped = 0

    def _say(self, why: str) -> None:
        self.dropped += 1
        msg = f"sciltlc lsp: dropped a malformed message: {why}\n"
        try:
            (self.log or sys.stderr.buffer).write(msg.encode())
            (self.log or sys.stderr.buffer).flush()
        except (OSError, ValueError):
            pass

    def _line(self) -> tuple[bytes, bool]:
        """One input line (at most MAX_HEADER_LINE bytes kept) and whether it was longer."""
        if self._carry:
            line, self._carry = self._carry, b""
        else:
            line = self.raw.readline(MAX_HEADER_LINE + 1)
        if len(line) <= MAX_HEADER_LINE or line.endswith(b"\n"):
            return line, False
        while True:             # the rest of an overlong line, read and dropped in pieces
            more = self.raw.readline(MAX_HEADER_LINE)
            if not more or more.endswith(b"\n"):
                return line[:MAX_HEADER_LINE], True

    def _resync(self) -> bool:
        """Skip to the next line holding a ``Content-Length:`` header (kept for the next
        block); False at the end of the input."""
        while True:
            line, _ = self._line()
            if not line:
                return False
            k = line.lower().find(_KEY)
            if k >= 0:
                self._carry = line[k:]
                return True

    def _next_block(self) -> bool:
        """Read header blocks until a well-formed one is queued; False at the end."""
        while True:
            length: int | None = None
            why = ""
            n = 0
            while True:
                line, long = self._line()
                if not line:
                    return False
                if not line.strip():
                    break
                n += 1
                if long:
                    why = why or f"a header line longer than {MAX_HEADER_LINE} bytes"
                    continue
                if n > MAX_HEADERS:
                    why = why or f"more than {MAX_HEADERS} header lines"
                    continue
                if line.lower().startswith(_KEY):
                    v = line[len(_KEY):].strip()
                    if not (v.isascii() and v.isdigit() and len(v) <= 12):
                        why = why or f"Content-Length {v[:40]!r} is not a byte count"
                    elif int(v) > MAX_MESSAGE:
                        why = why or (f"Content-Length {int(v):,} is past the limit of "
                                      f"{MAX_MESSAGE:,} bytes")
                    else:
                        length = int(v)
            if not why and length is not None:
                self._lines.extend((b"Content-Length: %d\r\n" % length, b"\r\n"))
                self._body = length
                return True
            if n == 0:
                continue        # blank lines between messages
            self._say(why or "no Content-Length header")
            if not self._resync():
                return False

    def readline(self, size: int = -1) -> bytes:
        """The next header line of a well-formed message (b"" at the end of the input)."""
        if not self._lines and not self._next_block():
            return b""
        return self._lines.popleft()

    def read(self, n: int = -1) -> bytes:
        """Up to ``n`` bytes of the current message's body (never past it)."""
        n = self._body if n is None or n < 0 else min(n, self._body)
        out = b""
        while len(out) < n:
            chunk = self.raw.read(n - len(out))
            if not chunk:
                break
            out += chunk
        self._body -= len(out)
        return out
