"""The package build's hook: compile the search kernels ahead of time into the wheel.

Hatchling runs it for every wheel, editable ones included. It runs
``sciltl/runtime/mcts/aot_build.py`` (numba's ``pycc``; about a minute and a half) and puts
``_kernels_aot`` beside ``kernels.py``: in the wheel for a normal install, in the source folder
for an editable one. The wheel is then platform-specific. When the build cannot be done (no C
compilers (C and C++) or Python headers, ``SCILTL_NO_AOT=1``), the wheel stays pure Python
and the search compiles with numba's JIT at first use, saying so and why then (pip shows a
build hook's warnings only with ``-v``); the install never fails for it.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
import time
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

PACKAGE = os.path.join("sciltl", "runtime", "mcts")


class CustomBuildHook(BuildHookInterface):
    """Adds the ahead-of-time kernels to the wheel (see the module docstring)."""

    _tmp: str | None = None

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel":
            return
        if os.environ.get("SCILTL_NO_AOT", "0") not in ("", "0"):
            self.app.display_info("sciltl: SCILTL_NO_AOT is set: the kernels compile at first use")
            return
        src = os.path.join(self.root, PACKAGE)
        spec = importlib.util.spec_from_file_location("_sciltl_aot_build",
                                                      os.path.join(src, "aot_build.py"))
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        if version == "editable":
            out = src
        else:
            out = self._tmp = tempfile.mkdtemp(prefix="sciltl-wheel-aot-")
        self.app.display_info("sciltl: compiling the search kernels ahead of time "
                              "(about a minute and a half, once)")
        t0 = time.perf_counter()
        try:
            path = mod.build(out)
        except Exception as e:      # no compiler, no headers, a numba without pycc
            self.app.display_warning(f"sciltl: the ahead-of-time kernels could not be built "
                                     f"({type(e).__name__}: {e}); the search will compile "
                                     f"them with numba at first use")
            return
        self.app.display_info(f"sciltl: built {os.path.basename(path)} in "
                              f"{time.perf_counter() - t0:.0f} s")
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version != "editable":
            build_data["force_include"][path] = os.path.join(PACKAGE, os.path.basename(path))

    def finalize(self, version: str, build_data: dict[str, Any], artifact_path: str) -> None:
        """Remove the folder the module was built in, now that the wheel holds it."""
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
