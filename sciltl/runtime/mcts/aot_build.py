"""Build the ahead-of-time search kernels (``_kernels_aot``) with numba's ``pycc``.

Run by the package build (``hatch_build.py``, at ``pip install``), by ``sciltlc warmup`` when
the module is missing or stale and a folder can take it, and by hand::

    python sciltl/runtime/mcts/aot_build.py            # into the package folder
    python sciltl/runtime/mcts/aot_build.py --out DIR

It reads only ``kernels.py`` and ``aot.py`` (loaded from their files, so the build needs
numpy and numba and nothing else of sciltl) and compiles each entry kernel of
``aot.SIGNATURES`` into one extension module, with the JIT's options: the GIL released
inside, for ``--threads``. Numba is imported by this module, which nothing else imports.

Two details of ``pycc``, handled here: it compiles without the ``nogil`` flag the JIT kernels
carry (the flag is set on its compile calls: ``--threads`` runs its trees at once), and the
module is built for a generic CPU of the architecture (no instruction this machine has and
another may lack: a module in a shared cache or a wheel runs anywhere the wheel installs; its
throughput is the JIT's, docs/performance.md). It needs a C and a C++ compiler (numba's
runtime is C++) and the Python headers.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import sys
import tempfile
import time
from types import ModuleType
from typing import Any

HERE = os.path.dirname(os.path.abspath(__file__))


def _load(name: str, path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod         # a NamedTuple class looks its module up while it is made
    spec.loader.exec_module(mod)
    return mod


def jit_kernels() -> ModuleType:
    """The kernels as numba's JIT functions, whichever the package runs: its own ``kernels``
    when it runs the JIT, else ``kernels.py`` loaded once more from its file (the reference
    the ahead-of-time module is compared with, and what tests of single kernels call)."""
    pkg = sys.modules.get("sciltl.runtime.mcts.aot")
    if pkg is not None and pkg.chosen()[0] is None:
        import sciltl.runtime.mcts.kernels as kernels
        return kernels
    name = "_sciltl_kernels_jit"
    mod = sys.modules.get(name)
    if mod is not None:
        return mod
    # A numba cache folder of its own: numba keys a cached kernel by its source file, and an
    # entry compiled here refers to this module's name, which another process does not have
    # ("No module named '_sciltl_kernels_jit'" from the package's own JIT, or from
    # `sciltlc warmup --jit`, after this copy compiled a stale kernel first).
    from numba.core import config as numba_config

    config: Any = numba_config      # CACHE_DIR is set at run time: no stub declares it
    saved = config.CACHE_DIR
    base = saved or os.path.join(HERE, "__pycache__")
    config.CACHE_DIR = os.path.join(base, "sciltl-kernels-copy")
    try:
        return _load(name, os.path.join(HERE, "kernels.py"))
    finally:
        config.CACHE_DIR = saved


def numba_types(K: ModuleType, aot: ModuleType) -> dict:
    """``aot.SIGNATURES`` as numba signatures over the bundle classes of ``K`` (kernels)."""
    from numba import types
    from numba.core.typing import signature

    scalars = {"int": types.int64, "float": types.float64, "bool": types.boolean,
               "none": types.none}

    def ty(code: str):
        if code in scalars:
            return scalars[code]
        if code in aot.BUNDLES:
            fields = [ty(c) for c in aot.BUNDLES[code]]
            return types.NamedTuple(fields, getattr(K, code))
        dt, nd = code.split(":")
        return types.Array(types.boolean if dt == "bool" else getattr(types, dt), int(nd), "C")

    return {name: signature(ty(ret), *[ty(a) for a in args])
            for name, (args, ret) in aot.SIGNATURES.items()}


def build(out_dir: str, verbose: bool = False) -> str:
    """Compile the module into ``out_dir`` and return its path (about a minute and a half of
    one core: LLVM at -O3 for every entry kernel and what it inlines). Must run before numba
    is imported in this process (its cache folder is set for the build)."""
    # A cache of its own, removed after: the JIT compiles the callees once more on the way and
    # must not write into the package's (or the user's) numba cache from a build.
    nbcache = tempfile.mkdtemp(prefix="sciltl-aot-nbcache-")
    os.environ["NUMBA_CACHE_DIR"] = nbcache
    try:
        return _build(out_dir, verbose)
    finally:
        shutil.rmtree(nbcache, ignore_errors=True)


def _build(out_dir: str, verbose: bool) -> str:
    aot = _load("_sciltl_aot_spec", os.path.join(HERE, "aot.py"))
    K = _load("_sciltl_kernels_src", os.path.join(HERE, "kernels.py"))
    import numba.pycc.compiler as pycc_compiler
    from numba.pycc import CC

    sigs = numba_types(K, aot)
    tag = aot.source_tag(HERE)
    compile_extra = pycc_compiler.compile_extra

    def nogil_compile_extra(typingctx, targetctx, func, args, return_type, flags, *a, **k):
        flags.release_gil = True        # as the JIT's nogil=True: --threads needs it
        return compile_extra(typingctx, targetctx, func, args, return_type, flags, *a, **k)

    work = tempfile.mkdtemp(prefix="sciltl-aot-")
    cc = CC(aot.MODULE)
    cc.output_dir = work
    cc.verbose = verbose
    cc.target_cpu = ""              # generic: see the module docstring
    for name, sig in sigs.items():
        cc.export(name, sig)(getattr(K, name).py_func)

    def tag_fn():
        return 0
    cc.export("tag_" + tag, "int64()")(tag_fn)
    pycc_compiler.compile_extra = nogil_compile_extra
    try:
        cc.compile()
    finally:
        pycc_compiler.compile_extra = compile_extra
    built = [f for f in os.listdir(work) if f.startswith(aot.MODULE)]
    if len(built) != 1:
        raise RuntimeError(f"pycc left {built} in {work}")
    os.makedirs(out_dir, exist_ok=True)
    dest = os.path.join(out_dir, aot.filename())
    tmp = dest + f".tmp{os.getpid()}"
    shutil.copyfile(os.path.join(work, built[0]), tmp)
    os.replace(tmp, dest)       # a process loading the old module meanwhile keeps its copy
    shutil.rmtree(work, ignore_errors=True)
    return dest


def main(argv: list[str] | None = None) -> int:
    """Command line: build into ``--out`` (the package folder by default)."""
    ap = argparse.ArgumentParser(prog="python sciltl/runtime/mcts/aot_build.py",
                                 description="compile the search kernels ahead of time")
    ap.add_argument("--out", default=HERE, help="folder for the module (default: the package)")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    path = build(args.out, verbose=args.verbose)
    print(f"built {path} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
