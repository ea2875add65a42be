"""The search kernels compiled ahead of time: finding the module, checking it, calling it.

``kernels.py`` is the one source of the search. Numba compiles it at first use (``@njit``,
a minute of LLVM from an empty cache) or, when the package is built, ahead of time
(``aot_build``: numba's ``pycc``) into the extension module ``_kernels_aot`` beside this file.
When that module is there and was built from this very ``kernels.py`` (it exports a function
named after the file's SHA-256, ``tag_<16 hex digits>``), the search runs it and numba is not
imported at all: a fresh process plans within a second, with an empty numba cache, in a
read-only install or on a Dask worker. When it is missing, stale (``kernels.py`` edited since
the build, as in an editable checkout) or disabled (``SCILTL_KERNELS=jit``), the kernels are
numba's JIT functions, as before; the two are the same code and give the same trees bit for
bit (``tests/test_aot.py``).

An ahead-of-time function does not check its arguments' types (numba's dispatcher does, from
Python): an array of another dtype would be read as raw memory. So every call from Python goes
through ``checked``, which compares each argument with the signature the module was built for
(``SIGNATURES``, the one table both sides read) and raises ``TypeError`` on a mismatch.

This module imports neither numba nor the kernels.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sysconfig
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "kernels.py")
MODULE = "_kernels_aot"

# The entry kernels Python calls, with the argument types the engine passes: a bundle's name
# (``kernels.ModelArrays`` ...), ``int`` / ``float`` / ``bool`` scalars (int64, float64,
# boolean), or an array as ``dtype:ndim`` (C-contiguous, writable). The return type last.
SIGNATURES: dict[str, tuple[tuple[str, ...], str]] = {
    "_new_root": (("int", "int", "int", "int", "ModelArrays", "LabelArrays", "DFAArrays",
                   "HeurArrays", "Scratch", "Tree"), "none"),
    "_search": (("int", "int", "float", "int", "float", "int", "int", "int", "ModelArrays",
                 "LabelArrays", "DFAArrays", "HeurArrays", "Scratch", "Tree", "int64:1",
                 "float64:1", "float64:1", "float64:1", "uint64:1"), "int"),
    "_reroot": (("int", "int", "Tree", "Tree", "int64:1"), "int"),
    "_rollouts": (("int", "int", "int32:1", "float64:1", "int", "int", "int", "int", "float",
                   "int", "ModelArrays", "LabelArrays", "DFAArrays", "HeurArrays", "Scratch",
                   "uint64:1"), "float"),
    "_allowed": (("int32:1", "int", "int", "uint8:2", "bool", "uint8:1"), "int"),
    "_lookahead": (("int32:1", "float64:1", "int", "int", "float", "int", "ModelArrays",
                    "LabelArrays", "DFAArrays", "HeurArrays", "Scratch"), "float64:1"),
    "_lookahead2": (("int32:1", "float64:1", "int", "int", "int", "ModelArrays", "LabelArrays",
                     "DFAArrays", "HeurArrays", "Scratch", "float64:1"), "float64:1"),
    "_bupdate": (("int32:1", "float64:1", "int", "int", "int", "int", "ModelArrays",
                  "float64:1", "int32:1", "float64:1", "int"), "int"),
    "_letter": (("int32:1", "float64:1", "int", "int", "int", "int", "float", "float", "float",
                 "bool", "LabelArrays", "Scratch"), "int"),
}

# Each bundle's fields, in order, in the same notation (kernels.py documents them).
BUNDLES: dict[str, tuple[str, ...]] = {
    "ModelArrays": ("int64:2", "int32:1", "float64:1", "uint32:3", "float64:3", "int64:2",
                    "int64:2", "bool", "float64:3", "float64:3", "int64:1", "uint8:2", "bool"),
    "LabelArrays": ("int64:1", "int32:1", "float64:1", "int8:1", "int8:1", "float64:1",
                    "int64:1", "bool:1", "bool", "int32:1", "int32:1", "int64:1", "int32:1",
                    "bool", "float", "int64:1", "int"),
    "DFAArrays": ("int32:2", "bool:1", "int", "int32:1"),
    "HeurArrays": ("int64:1", "int64:1", "int", "float64:1", "float64:1", "bool:1",
                   "float64:1", "float64:1", "float64:1", "int64:1", "float64:2"),
    "Scratch": ("float64:1", "float64:1", "int32:1", "float64:1", "float64:1", "int64:1",
                "bool:1", "bool:1", "uint8:1", "int32:1", "int32:1", "float64:1", "float64:1",
                "float64:1", "float64:1", "float64:1", "float64:1", "int32:1"),
    "Tree": ("int32:1", "int8:1", "int64:1", "int64:1", "int32:1", "int32:1", "int32:1",
             "int64:1", "float64:1", "int32:1", "uint8:1", "int32:1", "float64:1", "int64:1"),
}


def source_tag(path: str = SOURCE) -> str:
    """The first 16 hex digits of the SHA-256 of ``kernels.py``: what a module built from it
    is named after (``tag_<this>``)."""
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:16]


def filename() -> str:
    """The extension module's file name for this interpreter (``_kernels_aot.cpython-…so``)."""
    return MODULE + str(sysconfig.get_config_var("EXT_SUFFIX") or ".so")


def user_dir() -> str:
    """Where ``sciltlc warmup`` builds the module when the package folder is read-only."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "sciltl", "aot")


def candidates() -> list[str]:
    """The paths the module is looked for at, first the package folder's."""
    return [os.path.join(HERE, filename()), os.path.join(user_dir(), filename())]


def _import(path: str) -> ModuleType | None:
    loader = importlib.machinery.ExtensionFileLoader(MODULE, path)
    spec = importlib.util.spec_from_file_location(MODULE, path, loader=loader)
    if spec is None:
        return None
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def find(tag: str | None = None) -> tuple[ModuleType | None, str]:
    """The module built from this ``kernels.py`` and why not when there is none (a missing
    file, a stale one, one that fails to load). ``SCILTL_KERNELS=jit`` disables it."""
    if os.environ.get("SCILTL_KERNELS", "auto") == "jit":
        return None, "SCILTL_KERNELS=jit"
    tag = source_tag() if tag is None else tag
    why = "no ahead-of-time module was built (a pure-Python install)"
    for path in candidates():
        if not os.path.exists(path):
            continue
        try:
            mod = _import(path)
        except ImportError as e:        # another interpreter's or a broken build
            why = f"{path} does not load: {e}"
            continue
        if mod is not None and hasattr(mod, "tag_" + tag):
            return mod, path
        why = f"{path} was built from another kernels.py (it is stale)"
    return None, why


_CHOSEN: list[tuple[ModuleType | None, str]] = []


def chosen() -> tuple[ModuleType | None, str]:
    """What this process runs, decided once (``find()``) before the kernels are imported:
    the ahead-of-time module and its path, or None and why not (then numba's JIT)."""
    if not _CHOSEN:
        _CHOSEN.append(find())
    return _CHOSEN[0]


# -- checking the arguments -------------------------------------------------------------------

def _parse(code: str) -> tuple:
    """A code of ``SIGNATURES`` / ``BUNDLES`` as the checker reads it."""
    if code in BUNDLES:
        return ("bundle", code, tuple(_parse(c) for c in BUNDLES[code]))
    if code in ("int", "float", "bool", "none"):
        return (code,)
    dt, nd = code.split(":")
    return ("array", np.dtype(dt), int(nd))


def _check_value(spec: tuple, x: Any, where: str, bundles: dict[str, type]) -> None:
    kind = spec[0]
    if kind == "array":
        if (type(x) is not np.ndarray or x.dtype != spec[1] or x.ndim != spec[2]
                or not x.flags.c_contiguous or not x.flags.writeable):
            got = (f"{x.dtype}, {x.ndim}-d, C-contiguous={x.flags.c_contiguous}, "
                   f"writable={x.flags.writeable}" if isinstance(x, np.ndarray)
                   else type(x).__name__)
            raise TypeError(f"{where}: expected a writable C-contiguous {spec[2]}-d "
                            f"{spec[1]} array, got {got}")
    elif kind == "bundle":
        cls: Any = bundles[spec[1]]
        if type(x) is not cls:
            raise TypeError(f"{where}: expected a {spec[1]}, got {type(x).__name__}")
        tup: Any = x
        for name, sub, v in zip(tup._fields, spec[2], tup):
            _check_value(sub, v, f"{where}.{name}", bundles)
    elif kind == "int":
        if not isinstance(x, (int, np.integer)) or isinstance(x, (bool, np.bool_)):
            raise TypeError(f"{where}: expected an integer, got {type(x).__name__}")
    elif kind == "float":
        if not isinstance(x, (float, np.floating)):
            raise TypeError(f"{where}: expected a float, got {type(x).__name__}")
    elif kind == "bool":
        if not isinstance(x, (bool, np.bool_)):
            raise TypeError(f"{where}: expected a bool, got {type(x).__name__}")


def checked(name: str, fn: Callable[..., Any], bundles: dict[str, type]) -> Callable[..., Any]:
    """``fn`` (the ahead-of-time ``name``) behind a check of its arguments against
    ``SIGNATURES[name]`` (``bundles``: the bundle classes by name): a mismatch raises
    ``TypeError`` where the compiled code would have read the wrong memory."""
    specs = tuple(_parse(c) for c in SIGNATURES[name][0])
    wheres = tuple(f"{name} argument {i}" for i in range(len(specs)))
    # The bundle last checked in each place, kept (so its id is not reused): an engine passes
    # the same bundles to every call, and checking a tree's ~80 arrays each time cost ~0.1 ms,
    # a tenth of a cheap decision under a time budget. A bundle is a tuple: it cannot change.
    last: list[Any] = [None] * len(specs)

    def call(*args: Any) -> Any:
        if len(args) != len(specs):
            raise TypeError(f"{name} takes {len(specs)} arguments, got {len(args)}")
        for i, (spec, x, where) in enumerate(zip(specs, args, wheres)):
            if spec[0] == "bundle":
                if last[i] is x:
                    continue
                _check_value(spec, x, where, bundles)
                last[i] = x
            else:
                _check_value(spec, x, where, bundles)
        return fn(*args)

    call.__name__ = name
    call.__doc__ = f"The ahead-of-time {name}, its arguments checked (sciltl.runtime.mcts.aot)."
    return call
