"""Run many ``sciltlc`` command lines from one interpreter: ``python tests/cli_forkserver.py``.

Reads a JSON list of argument lists on standard input; imports ``sciltl.cli`` once, then runs
each command line in a forked child exactly as ``python -m sciltl.cli ARGS`` runs it (standard
output to /dev/null, an uncaught exception printed as a traceback with exit status 1) and
writes, as one JSON list on standard output, ``[exit status, standard error, CPU seconds]`` for
each. Argument 1 is the hang limit in wall seconds (default 120): a child still running then is
killed, and its exit status is ``-SIGKILL``; argument 2 (default 2) is how many children run at
a time. The CPU seconds are the child's own (``os.wait4``) plus what this interpreter spent
starting and importing ``sciltl.cli`` before the fork, so they count what a fresh
``python -m sciltl.cli`` process would.

This process is a fresh, single-threaded interpreter (not the pytest process), so each fork
starts from the state a new ``python -m sciltl.cli`` reaches after its imports.
"""
from __future__ import annotations

import json
import os
import resource
import select
import signal
import sys
import time
import traceback

# As ``python -m`` does: the working folder, not this file's, is first on the path.
sys.path[0] = os.getcwd()

import sciltl.cli  # noqa: E402

START_CPU = (lambda u: u.ru_utime + u.ru_stime)(resource.getrusage(resource.RUSAGE_SELF))


def _child(argv: list[str], err_w: int) -> None:
    """In the forked child: run ``sciltlc ARGV`` as ``python -m sciltl.cli`` would; never
    returns."""
    code = 1
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(err_w, 2)
        os.close(devnull)
        os.close(err_w)
        sys.argv = [sciltl.cli.__file__, *argv]
        try:
            code = sciltl.cli.main(argv)
        except SystemExit as e:     # what sys.exit(main()) would have made of it
            if e.code is None:
                code = 0
            elif isinstance(e.code, int):
                code = e.code
            else:
                print(e.code, file=sys.stderr)
                code = 1
        except BaseException:       # noqa: BLE001 - the interpreter's own last resort
            traceback.print_exc()
            code = 1
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:       # noqa: BLE001
                code = code or 120  # as the interpreter does when it cannot flush at exit
    finally:
        os._exit(code & 0xFF if isinstance(code, int) else 1)


def _start(argv: list[str]) -> tuple[int, int]:
    """Fork a child running ``sciltlc ARGV``: its pid and the read end of its standard error."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        _child(argv, w)
    os.close(w)
    return pid, r


def run_all(commands: list[list[str]], hang_limit: float, parallel: int = 2
            ) -> list[tuple[int, str, float]]:
    """Exit status, standard error and CPU seconds of ``sciltlc ARGV`` for each command line,
    each in its own forked child, ``parallel`` at a time."""
    results: list[tuple[int, str, float]] = [(0, "", 0.0)] * len(commands)
    todo = list(enumerate(commands))[::-1]
    running: dict[int, tuple[int, int, float, list[bytes]]] = {}   # fd: index, pid, deadline, err
    while todo or running:
        while todo and len(running) < parallel:
            i, argv = todo.pop()
            pid, fd = _start(list(argv))
            running[fd] = (i, pid, time.monotonic() + hang_limit, [])
        now = time.monotonic()
        for fd, (i, pid, deadline, _) in list(running.items()):
            if now >= deadline:
                os.kill(pid, signal.SIGKILL)     # its pipe then reads as closed
                running[fd] = (i, pid, float("inf"), running[fd][3])
        wait = max(0.0, min(d for _, _, d, _ in running.values()) - now)
        ready, _, _ = select.select(list(running), [], [], min(wait, 1.0))
        for fd in ready:
            i, pid, _, chunks = running[fd]
            data = os.read(fd, 1 << 16)
            if data:
                chunks.append(data)
                continue
            os.close(fd)
            del running[fd]
            _, status, usage = os.wait4(pid, 0)
            results[i] = (os.waitstatus_to_exitcode(status),
                          b"".join(chunks).decode("utf-8", "replace"),
                          START_CPU + usage.ru_utime + usage.ru_stime)
    return results


def main() -> None:
    hang_limit = float(sys.argv[1]) if len(sys.argv) > 1 else 120.0
    parallel = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    json.dump(run_all(json.load(sys.stdin), hang_limit, parallel), sys.stdout)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
