"""The language server, driven in process over in-memory pipes with real protocol messages:
diagnostics as a document is opened and edited, hover and go-to-definition (the analysis under
it: tests/test_analysis.py)."""
from __future__ import annotations

import json
import os
import queue
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TIGER = ROOT / "examples" / "tiger.sciltl"
DRONE = ROOT / "examples" / "drone.sciltl"


def _pos(text: str, needle: str, nth: int = 0, offset: int = 0) -> tuple[int, int]:
    """The 0-based (line, column) of the ``nth`` occurrence of ``needle`` in ``text``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    at += offset
    line = text.count("\n", 0, at)
    return line, at - (text.rfind("\n", 0, at) + 1)


# ---- the server, over the protocol -------------------------------------------------------------

pytest.importorskip("pygls", reason="the language server needs pygls (extra: lsp)")


class Client:
    """A minimal LSP client: Content-Length framed JSON-RPC over two pipes to a server thread."""

    def __init__(self) -> None:
        from sciltl.tools.lsp import make_server

        c2s_r, self._c2s_w = os.pipe()
        s2c_r, s2c_w = os.pipe()
        self._out = os.fdopen(self._c2s_w, "wb", buffering=0)
        self._in = os.fdopen(s2c_r, "rb", buffering=0)
        self.server = make_server()
        self._thread = threading.Thread(
            target=self.server.start_io,
            args=(os.fdopen(c2s_r, "rb"), os.fdopen(s2c_w, "wb")), daemon=True)
        self._thread.start()
        self.messages: "queue.Queue[dict]" = queue.Queue()
        self._pending: list[dict] = []
        threading.Thread(target=self._read, daemon=True).start()
        self._id = 0

    def _read(self) -> None:
        while True:
            headers = {}
            while True:
                line = self._in.readline()
                if not line:
                    return
                line = line.strip()
                if not line:
                    break
                k, _, v = line.decode().partition(":")
                headers[k.strip().lower()] = v.strip()
            body = b""
            n = int(headers["content-length"])
            while len(body) < n:
                body += self._in.read(n - len(body))
            self.messages.put(json.loads(body))

    def send(self, msg: dict) -> None:
        data = json.dumps({"jsonrpc": "2.0", **msg}).encode()
        self._out.write(b"Content-Length: %d\r\n\r\n" % len(data) + data)

    def notify(self, method: str, params: dict) -> None:
        self.send({"method": method, "params": params})

    def wait(self, pred, timeout: float = 30.0) -> dict:
        """The first message (kept or new) that ``pred`` accepts."""
        for m in self._pending:
            if pred(m):
                self._pending.remove(m)
                return m
        while True:
            m = self.messages.get(timeout=timeout)
            if pred(m):
                return m
            self._pending.append(m)

    def request(self, method: str, params: dict) -> dict:
        self._id += 1
        rid = self._id
        self.send({"id": rid, "method": method, "params": params})
        m = self.wait(lambda m: m.get("id") == rid and "method" not in m)
        assert "error" not in m, m
        return m["result"]

    def diagnostics(self, uri: str, version: int | None = None) -> list[dict]:
        m = self.wait(lambda m: m.get("method") == "textDocument/publishDiagnostics"
                      and m["params"]["uri"] == uri
                      and (version is None or m["params"].get("version") == version))
        return m["params"]["diagnostics"]

    def close(self) -> None:
        self.request("shutdown", None)  # type: ignore[arg-type]
        self.notify("exit", None)  # type: ignore[arg-type]
        self._thread.join(timeout=10)
        self._out.close()


@pytest.fixture
def client():
    c = Client()
    c.request("initialize", {"processId": None, "rootUri": None, "capabilities": {}})
    c.notify("initialized", {})
    yield c
    c.close()


def test_server_announces_hover_and_definition():
    c = Client()
    try:
        result = c.request("initialize", {"processId": None, "rootUri": None, "capabilities": {}})
        caps = result["capabilities"]
        assert caps["hoverProvider"] and caps["definitionProvider"]
        assert result["serverInfo"]["name"] == "sciltl"
    finally:
        c.close()


def test_diagnostics_as_you_type(client, tmp_path):
    path = tmp_path / "tiger.sciltl"
    text = TIGER.read_text(encoding="utf-8")
    path.write_text(text, encoding="utf-8")
    uri = path.as_uri()
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    assert client.diagnostics(uri, 1) == []
    # Type an error: `sure` becomes `sur` in the spec, an unknown name.
    line, col = _pos(text, "F sure;", offset=2)
    client.notify("textDocument/didChange", {
        "textDocument": {"uri": uri, "version": 2},
        "contentChanges": [{"range": {"start": {"line": line, "character": col + 3},
                                      "end": {"line": line, "character": col + 4}},
                            "text": ""}]})
    diags = client.diagnostics(uri, 2)
    assert len(diags) == 1, diags
    d = diags[0]
    assert d["severity"] == 1 and d["source"] == "sciltl" and "sur" in d["message"]
    assert d["range"]["start"] == {"line": line, "character": col}
    assert d["range"]["end"] == {"line": line, "character": col + 3}
    # Fix it again: the diagnostics clear.
    client.notify("textDocument/didChange", {
        "textDocument": {"uri": uri, "version": 3}, "contentChanges": [{"text": text}]})
    assert client.diagnostics(uri, 3) == []


def test_a_syntax_error_is_published_at_its_place(client, tmp_path):
    uri = (tmp_path / "bad.sciltl").as_uri()
    text = "const N = 4;\npred p := b[0] > ;\n"
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    (d,) = client.diagnostics(uri, 1)
    assert d["range"]["start"]["line"] == 1


def test_hover_and_definition(client):
    text = DRONE.read_text(encoding="utf-8")
    uri = DRONE.as_uri()
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    assert client.diagnostics(uri, 1) == []
    line, col = _pos(text, "F located", offset=3)
    h = client.request("textDocument/hover", {"textDocument": {"uri": uri},
                                              "position": {"line": line, "character": col}})
    assert h["contents"]["kind"] == "markdown"
    assert "linear atoms" in h["contents"]["value"]
    assert h["range"]["start"] == {"line": line, "character": col - 1}
    loc = client.request("textDocument/definition", {
        "textDocument": {"uri": uri}, "position": {"line": line, "character": col}})
    dl, dc = _pos(text, "pred located", offset=5)
    assert loc["uri"] == uri
    assert loc["range"]["start"] == {"line": dl, "character": dc}
    assert loc["range"]["end"] == {"line": dl, "character": dc + len("located")}
    # Nothing under the cursor: null results, no errors.
    line, col = _pos(text, "grid size")
    assert client.request("textDocument/hover", {
        "textDocument": {"uri": uri}, "position": {"line": line, "character": col}}) is None


def test_non_ascii_columns_are_utf16(client, tmp_path):
    """A name after a character outside the BMP: the client counts it as two code units."""
    uri = (tmp_path / "u.sciltl").as_uri()
    text = TIGER.read_text(encoding="utf-8").replace(
        "pred safe   := P(state == escaped) >= 0.95;",
        'pred safe   := P(state == escaped) >= 0.95; /* 🐯 */ pred zz := sure;')
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    assert client.diagnostics(uri, 1) == []
    line, col = _pos(text, "zz := sure", offset=7)
    utf16 = col + 1      # the tiger is one Python character, two UTF-16 code units
    h = client.request("textDocument/hover", {"textDocument": {"uri": uri},
                                              "position": {"line": line, "character": utf16}})
    assert "pred sure" in h["contents"]["value"]
    assert h["range"]["start"]["character"] == utf16 - 1


def test_cli_lsp_says_what_to_install_without_pygls(monkeypatch, capsys):
    import builtins

    from sciltl.cli import main

    real = builtins.__import__

    def no_pygls(name, *args, **kw):
        if name.startswith("pygls") or name.startswith("lsprotocol"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real(name, *args, **kw)

    import sciltl.tools

    # Forget the server module if an earlier test loaded it, so that the command imports it
    # again, now without pygls.
    monkeypatch.delitem(sys.modules, "sciltl.tools.lsp", raising=False)
    monkeypatch.delattr(sciltl.tools, "lsp", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_pygls)
    assert main(["lsp"]) == 1
    err = capsys.readouterr().err
    assert "needs pygls" in err and "sciltl[lsp]" in err


def test_sciltlc_lsp_serves_on_stdin_and_stdout():
    """The command itself, as an editor starts it: initialize, shutdown, exit."""
    import subprocess

    def frame(msg: dict) -> bytes:
        data = json.dumps({"jsonrpc": "2.0", **msg}).encode()
        return b"Content-Length: %d\r\n\r\n" % len(data) + data

    stdin = (frame({"id": 1, "method": "initialize",
                    "params": {"processId": None, "rootUri": None, "capabilities": {}}})
             + frame({"method": "initialized", "params": {}})
             + frame({"id": 2, "method": "shutdown"}) + frame({"method": "exit"}))
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "lsp"], input=stdin,
                       capture_output=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr.decode()
    replies, out = {}, r.stdout
    while out:
        head, _, rest = out.partition(b"\r\n\r\n")
        fields = dict(line.split(b":", 1) for line in head.split(b"\r\n"))
        n = int(fields[b"Content-Length"])
        msg = json.loads(rest[:n])
        replies[msg.get("id")] = msg
        out = rest[n:]
    assert replies[1]["result"]["capabilities"]["hoverProvider"]
    assert replies[2]["result"] is None          # the shutdown's answer



def test_outline(client):
    text = TIGER.read_text(encoding="utf-8")
    uri = TIGER.as_uri()
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    syms = client.request("textDocument/documentSymbol", {"textDocument": {"uri": uri}})
    names = [s["name"] for s in syms]
    assert names == ["tiger", "sure", "opened", "safe", "mission", "listen_only"]
    model = syms[0]
    assert model["detail"] == "model"
    inner = {c["name"]: c["detail"] for c in model["children"]}
    assert inner["tiger_left"] == "state" and inner["listen"] == "action"
    assert inner["hear_left"] == "observation"
    sure = syms[1]
    line = _pos(text, "pred sure")[0]
    assert sure["range"]["start"] == {"line": line, "character": 0}
    assert sure["selectionRange"]["start"] == {"line": line, "character": 5}


def test_completion(client):
    """While a line is typed the text does not parse: completion offers what the file declared
    when it last did."""
    text = TIGER.read_text(encoding="utf-8")
    uri = TIGER.as_uri()
    client.notify("textDocument/didOpen", {"textDocument": {
        "uri": uri, "languageId": "sciltl", "version": 1, "text": text}})
    assert client.diagnostics(uri, 1) == []
    typed = "spec more := F sa"
    line = text.count("\n")
    client.notify("textDocument/didChange", {
        "textDocument": {"uri": uri, "version": 2},
        "contentChanges": [{"range": {"start": {"line": line, "character": 0},
                                      "end": {"line": line, "character": 0}},
                            "text": typed}]})
    assert client.diagnostics(uri, 2)                # a syntax error, for now
    res = client.request("textDocument/completion", {
        "textDocument": {"uri": uri}, "position": {"line": line, "character": len(typed)}})
    labels = {i["label"]: i["detail"] for i in res["items"]}
    assert labels == {"safe": "predicate"}


@pytest.mark.parametrize("bad", [
    b"Content-Length: " + b"9" * 5000 + b"\r\n\r\n{}",          # int() refuses 5,000 digits
    b"Content-Length: 1000000000000\r\n\r\n{}",                  # a terabyte
    b"Content-Length: 99999999999999999999999\r\n\r\n{}",        # past 2**63
    b"Content-Length: \xd9\xa3\r\n\r\n{}",                       # Arabic-Indic 3
    b"Content-Length: -5\r\n\r\n{}",
    b"X-Junk: " + b"a" * 100000 + b"\r\n\r\n{}",                 # a huge header, no length
    b"garbage without any header\r\n\r\n",
])
def test_the_server_survives_bad_framing_and_answers_what_follows(bad):
    # The command as an editor runs it: a malformed frame is dropped (a line on stderr), the
    # server lives on, and the well-formed requests after it get their one answer each.
    import subprocess

    def frame(msg: dict) -> bytes:
        data = json.dumps({"jsonrpc": "2.0", **msg}).encode()
        return b"Content-Length: %d\r\n\r\n" % len(data) + data

    stdin = (bad + frame({"id": 1, "method": "initialize",
                          "params": {"processId": None, "rootUri": None, "capabilities": {}}})
             + frame({"method": "initialized", "params": {}})
             + frame({"id": 2, "method": "shutdown"}) + frame({"method": "exit"}))
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "lsp"], input=stdin,
                       capture_output=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    assert b"dropped a malformed message" in r.stderr and b"Traceback" not in r.stderr
    ids = []
    out = r.stdout
    while out:
        head, _, rest = out.partition(b"\r\n\r\n")
        n = int(dict(line.split(b":", 1) for line in head.split(b"\r\n"))[b"Content-Length"])
        ids.append(json.loads(rest[:n]).get("id"))
        out = rest[n:]
    assert ids == [1, 2]


def test_framing_passes_well_formed_messages_unchanged():
    import io

    from sciltl.tools.lsp_framing import MAX_MESSAGE, FramedInput

    body = json.dumps({"jsonrpc": "2.0", "id": 7, "method": "x"}).encode()
    raw = (b"Content-Type: application/vscode-jsonrpc; charset=utf-8\r\n"
           b"Content-Length: %d\r\n\r\n" % len(body) + body
           + b"Content-Length: %d\r\n\r\n" % (MAX_MESSAGE + 1) + b"{}"
           + b"Content-Length: %d\r\n\r\n" % len(body) + body)
    f = FramedInput(io.BytesIO(raw), log=io.BytesIO())
    for _ in range(2):        # the first message, then the third (the second is dropped)
        assert f.readline() == b"Content-Length: %d\r\n" % len(body)
        assert f.readline() == b"\r\n"
        assert f.read(len(body)) == body
    assert f.readline() == b"" and f.dropped == 1
