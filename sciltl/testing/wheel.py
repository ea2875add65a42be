"""A wheel of a checkout installed into a new virtual environment, offline: what the wheel
tests (tests/test_wheel.py, tests/test_aot.py) and ``bench/coldstart.py --fresh-venv`` start
from."""
from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path
from typing import Mapping


def build_wheel(checkout: Path, dest: Path, env: Mapping[str, str]) -> Path:
    """``pip wheel`` of ``checkout`` into ``dest`` (with ``env``: the build hook reads
    SCILTL_NO_AOT), without build isolation or an index; returns the wheel."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "--no-index", str(checkout), "-w", str(dest)],
                   check=True, cwd=dest.parent, env=dict(env))
    (whl,) = dest.glob("sciltl-*.whl")
    return whl


def venv_with(wheel: Path, venv: Path) -> Path:
    """A new venv at ``venv`` with ``wheel`` installed, whose dependencies come from this
    interpreter's site-packages (a .pth line: offline; an editable sciltl's own .pth is not
    read there); returns its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])"], check=True, capture_output=True,
                               text=True).stdout.strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-index", str(wheel)], check=True)
    return py
