"""The search kernels compiled ahead of time: finding the module, checking it, calling it.

``kernels.py`` is the one source of the search. Numba compiles it at first use (``@njit``,
a minute of LLVM from an empty cache) or, when the package is built, ahead of time
(``aot_build``: numba's ``pycc``) into the extension module ``_kernels_aot`` beside this file.
When that module is there and was built from this very ``kernels.py`` and these signature
tables (it exports a function named after their SHA-256, ``tag_<16 hex digits>``), the search
runs it and numba is not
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
import weakref
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
MODULE = "_kernels_aot"

# The entry kernels Python calls, with the argument types the engine passes: a bundle's name
# (``kernels.ModelArrays`` ...), ``int`` / ``float`` / ``bool`` scalars (int64, float64,
# boolean), or an array as ``dtype:ndim`` (C-contiguous, writable). The return type last.
SIGNATURES: dict[str, tuple[tuple[str, ...], str]] = {
    "_new_root": (("int", "int", "int", "int", "int", "ModelArrays", "LabelArrays", "DFAArrays",
                   "HeurArrays", "Scratch", "Tree"), "none"),
    "_search": (("int", "int", "float", "float", "int", "float", "int", "int", "int", "ModelArrays",
                 "LabelArrays", "DFAArrays", "HeurArrays", "Scratch", "Tree", "int64:1",
                 "float64:1", "float64:1", "float64:1", "uint64:1"), "int"),
    "_reroot": (("int", "int", "Tree", "Tree", "int64:1"), "int"),
    "_rollouts": (("int", "int", "int32:1", "float64:1", "int", "int", "int", "int", "float",
                   "int", "ModelArrays", "LabelArrays", "DFAArrays", "HeurArrays", "Scratch",
                   "uint64:1"), "float"),
    "_allowed": (("int32:1", "int", "int", "uint8:2", "bool", "uint8:1"), "int"),
    "_lookahead": (("int32:1", "float64:1", "int", "int", "float", "int", "ModelArrays",
                    "LabelArrays", "DFAArrays", "HeurArrays", "Scratch", "int"), "float64:1"),
    "_lookahead2": (("int32:1", "float64:1", "int", "int", "int", "ModelArrays", "LabelArrays",
                     "DFAArrays", "HeurArrays", "Scratch", "float64:1", "int"), "float64:1"),
    "_bupdate": (("int32:1", "float64:1", "int", "int", "int", "int", "ModelArrays",
                  "float64:1", "int32:1", "float64:1", "int"), "int"),
    "_letter": (("int32:1", "float64:1", "int", "int", "int", "int", "float", "float", "float",
                 "bool", "LabelArrays", "Scratch"), "int"),
}

# Each bundle's fields, in order, in the same notation (kernels.py documents them).
BUNDLES: dict[str, tuple[str, ...]] = {
    "ModelArrays": ("int64:2", "int32:1", "float64:1", "uint32:3", "float64:3", "int64:2",
                    "int64:2", "bool", "int64:2", "int32:1", "float64:1", "float64:3", "bool",
                    "int64:1", "int", "uint8:2", "bool"),
    "LabelArrays": ("int64:1", "int32:1", "float64:1", "int8:1", "int8:1", "float64:1",
                    "int64:1", "bool:1", "bool", "int32:1", "int32:1", "int64:1", "int32:1",
                    "bool", "float", "int64:1", "int"),
    "DFAArrays": ("int32:2", "bool:1", "int", "int32:1"),
    "HeurArrays": ("int64:1", "int64:1", "int", "float64:1", "float64:1", "bool:1",
                   "float64:1", "float64:1", "float64:1", "int64:1", "float64:2", "float64:1",
                   "float", "float"),
    "Scratch": ("float64:1", "float64:1", "int32:1", "float64:1", "float64:1", "int64:1",
                "bool:1", "bool:1", "uint8:1", "int32:1", "int32:1", "float64:1", "float64:1",
                "float64:1", "float64:1", "float64:1", "float64:1", "int32:1", "float64:1",
                "int64:1"),
    "Tree": ("int32:1", "int8:1", "int64:1", "int64:1", "int32:1", "int32:1", "int32:1",
             "int64:1", "float64:1", "int32:1", "uint8:1", "float64:1", "int32:1", "int32:1",
             "float64:1", "int64:1"),
}


def source_tag(folder: str = HERE) -> str:
    """The first 16 hex digits of the SHA-256 of what decides the compiled code: ``kernels.py``,
    the signature tables above (the types each entry is compiled for and checked against) and
    ``aot_build.py`` (its flags); a module built from them is named after it (``tag_<this>``)."""
    d = hashlib.sha256()
    for name in ("kernels.py", "aot_build.py"):
        with open(os.path.join(folder, name), "rb") as f:
            d.update(f.read())
    d.update(repr((SIGNATURES, BUNDLES)).encode())
    return d.hexdigest()[:16]


def filename() -> str:
    """The extension module's file name for this interpreter (``_kernels_aot.cpython-…so``)."""
    return MODULE + str(sysconfig.get_config_var("EXT_SUFFIX") or ".so")


def user_dir() -> str:
    """Where ``sciltlc warmup`` builds the module when the package folder is read-only."""
    from sciltl.core.paths import user_cache  # here: the build loads this file without sciltl

    return user_cache("aot")


def candidates(tag: str | None = None) -> list[str]:
    """The paths the module is looked for at: the package folder's, then the user cache's
    folder for this tag (every venv and version of the package shares that cache)."""
    tag = source_tag() if tag is None else tag
    return [os.path.join(HERE, filename()), os.path.join(user_dir(), tag, filename())]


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
    for path in candidates(tag):
        if not os.path.exists(path):
            continue
        try:
            mod = _import(path)
        except ImportError as e:        # another interpreter's or a broken build
            why = f"{path} does not load: {e}"
            continue
        if mod is not None and hasattr(mod, "tag_" + tag) and \
                all(hasattr(mod, name) for name in SIGNATURES):
            return mod, path
        why = f"{path} was built from other kernels or tables (it is stale)"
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
                or not x.flags.c_contiguous or not x.flags.writeable or not x.flags.aligned):
            got = (f"{x.dtype}, {x.ndim}-d, C-contiguous={x.flags.c_contiguous}, "
                   f"writable={x.flags.writeable}, aligned={x.flags.aligned}"
                   if isinstance(x, np.ndarray) else type(x).__name__)
            raise TypeError(f"{where}: expected a writable, aligned, C-contiguous {spec[2]}-d "
                            f"{spec[1]} array, got {got}")
    elif kind == "bundle":
        cls: Any = bundles[spec[1]]
        if type(x) is not cls:
            raise TypeError(f"{where}: expected a {spec[1]}, got {type(x).__name__}")
        tup: Any = x
        if len(tup) != len(spec[2]):        # a class and its table out of step
            raise TypeError(f"{where}: {spec[1]} has {len(tup)} fields, the table "
                            f"{len(spec[2])}")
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
    # Per place, what the bundle last checked there held: a weak reference to each of its
    # arrays (the type of each scalar). An engine passes the same bundles to every call, and
    # checking a tree's ~80 arrays each time cost ~0.1 ms, a tenth of a cheap decision under a
    # time budget; a bundle whose arrays are those same objects, still alive, has passed. The
    # references are weak: a dropped engine's tree is freed as with the JIT. (An array's dtype
    # or shape changed in place, private engine state, would not be seen again.)
    seen: list[tuple | None] = [None] * len(specs)

    def same(x: Any, held: tuple) -> bool:
        for v, r in zip(x, held):
            if type(r) is weakref.ref:
                if r() is not v:
                    return False
            elif type(v) is not r:
                return False
        return len(x) == len(held)

    def call(*args: Any) -> Any:
        if len(args) != len(specs):
            raise TypeError(f"{name} takes {len(specs)} arguments, got {len(args)}")
        for i, (spec, x, where) in enumerate(zip(specs, args, wheres)):
            if spec[0] == "bundle":
                held = seen[i]
                if held is not None and type(x) is bundles[spec[1]] and same(x, held):
                    continue
                _check_value(spec, x, where, bundles)
                seen[i] = tuple(weakref.ref(v) if type(v) is np.ndarray else type(v)
                                for v in x)
            else:
                _check_value(spec, x, where, bundles)
        return fn(*args)

    call.__name__ = name
    call.__doc__ = f"The ahead-of-time {name}, its arguments checked (sciltl.runtime.mcts.aot)."
    return call
