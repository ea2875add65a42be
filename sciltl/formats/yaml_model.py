"""Explicit POMDP models in YAML: the loader and the writer (schema in docs/model-yaml.md).

Speed matters (the exporter writes models of up to ~65536 states), so the file is read once with
libyaml (``CSafeLoader``) into plain Python data, without positions. Each problem found is
remembered with its *path* in the document (``("transitions", "N", 17)``); only when there is a
problem to report is the text composed again, with marks, to turn those paths into line:col spans.

The YAML dialect is tightened so that names stay names: only ``true``/``false`` are booleans
(``on``, ``off``, ``yes``, ``no`` are strings), integers are decimal (``012`` is a string), floats
may be written ``1e-5``, and ``~``/``null``/empty are null. The writer quotes by the same rules,
so ``write_yaml`` then ``load_yaml`` gives back the same model exactly.
"""
from __future__ import annotations

import difflib
import io
import json
import re
import warnings
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import IO, Any, TypeGuard

import numpy as np
import yaml

from sciltl.errors import Diagnostic, SciltlError, Span, read_text
from sciltl.core.limits import MAX_STATES, entries_problem, size_problem
from sciltl.core.model import Model, csr_rows
from sciltl.core.validate import validate_model

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_BaseDumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

_RESOLVERS = [
    ("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")),
    ("tag:yaml.org,2002:int", re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$"), list("-+0123456789")),
    ("tag:yaml.org,2002:float",
     re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"), list("-+.0123456789")),
    ("tag:yaml.org,2002:null", re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""]),
]


class _Loader(_BaseLoader):  # type: ignore[misc, valid-type]
    yaml_implicit_resolvers: dict = {}

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        # A key written twice in one mapping is refused: YAML's loaders keep the last one
        # silently, and a model whose second `transitions:` replaced the first is not the one
        # the file shows. (Keys merged in with `<<` may be overridden, as YAML means them.)
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:           # an unhashable key: the base class says so
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {key!r} is given twice in one mapping (first at line "
                    f"{first.line + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep)


class _Dumper(_BaseDumper):  # type: ignore[misc, valid-type]
    yaml_implicit_resolvers: dict = {}


for _cls in (_Loader, _Dumper):
    for _tag, _rx, _first in _RESOLVERS:
        _cls.add_implicit_resolver(_tag, _rx, _first)

TOP_KEYS = ("name", "variables", "states", "actions", "observations", "initial", "transitions",
            "observation", "unavailable", "meta")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# What numpy's loadtxt reads in a packed table, in ASCII: Python's int()/float() also take
# full-width digits and underscores, which numpy does not, so the slow path uses these.
_TABLE_INT = re.compile(r"[0-9]+\Z")
_TABLE_FLOAT = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")
MAX_ERRORS = 20
Path_ = tuple  # a path into the YAML document: mapping keys and list indices


class _Problems(Exception):
    """Raised when the problems found so far make going on pointless."""


class _Ctx:
    def __init__(self) -> None:
        self.errors: list[tuple[str, Path_]] = []

    def add(self, msg: str, path: Path_) -> None:
        self.errors.append((msg, path))
        if len(self.errors) >= MAX_ERRORS:
            raise _Problems

    def fatal(self, msg: str, path: Path_) -> None:
        self.errors.append((msg, path))
        raise _Problems

    def check(self) -> None:
        if self.errors:
            raise _Problems


# -- positions ----------------------------------------------------------------------------------
_KEY = object()  # path marker: the key of the previous mapping entry, not its value


def _key_matches(node: yaml.Node, key: Any) -> bool:
    raw = node.value if isinstance(node, yaml.ScalarNode) else None
    if raw is None:
        return False
    if raw == str(key):
        return True
    if isinstance(key, int) and not isinstance(key, bool):
        try:
            return int(raw) == key
        except ValueError:
            return False
    return False


def _locate(root: yaml.Node | None, path: Path_, file: str) -> Span | None:
    """The span of the node at ``path`` (the deepest node that exists along it)."""
    if root is None:
        return Span(file, 1, 1, 1, 1)
    node = root
    pair: tuple[yaml.Node, yaml.Node] | None = None
    for step in path:
        if step is _KEY:
            if pair is not None:
                node = pair[0]
            break
        if isinstance(node, yaml.MappingNode):
            found = [kv for kv in node.value if _key_matches(kv[0], step)]
            if not found:
                break
            pair = found[-1]
            node = pair[1]
        elif (isinstance(node, yaml.SequenceNode) and isinstance(step, int)
              and 0 <= step < len(node.value)):
            pair = None
            node = node.value[step]
        else:
            break
    a, b = node.start_mark, node.end_mark
    return Span(file, a.line + 1, a.column + 1, b.line + 1, b.column + 1)


class _Spans:
    """Composes the document with marks on first use only."""

    def __init__(self, text: str, file: str) -> None:
        self.text, self.file = text, file
        self._root: yaml.Node | None = None
        self._done = False

    def __call__(self, path: Path_) -> Span | None:
        if not self._done:
            self._done = True
            try:
                self._root = yaml.compose(self.text, Loader=_Loader)
            except yaml.YAMLError:
                self._root = None
        if path and isinstance(path[-1], _Line):
            # A block string's content starts on the line after its `|` indicator.
            node = _locate(self._root, path[:-1], self.file)
            if node is None:
                return None
            ln = node.line + 1 + path[-1].k
            lines = self.text.splitlines()
            if ln > len(lines):
                return node
            text = lines[ln - 1]
            col = len(text) - len(text.lstrip()) + 1
            return Span(self.file, ln, col, ln, len(text.rstrip()) + 1)
        return _locate(self._root, path, self.file)


def _mark_span(file: str, err: yaml.YAMLError) -> Span:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    if mark is None:
        return Span(file, 1, 1, 1, 1)
    return Span(file, mark.line + 1, mark.column + 1, mark.line + 1, mark.column + 2)


# -- values -------------------------------------------------------------------------------------
def _is_int(x: Any) -> TypeGuard[int]:
    return isinstance(x, int) and not isinstance(x, bool)


def _prob(x: Any) -> float | None:
    """A probability as written: a number, or a string such as ``1/3`` or ``1e-5``."""
    try:
        if _is_int(x) or isinstance(x, float):
            return float(x)
        if isinstance(x, str):
            return float(Fraction(x.strip())) if "/" in x else float(x)
    except (ValueError, ZeroDivisionError, OverflowError):  # OverflowError: 10**400 as a float
        return None
    return None


def _desc(x: Any) -> str:
    if isinstance(x, dict):
        return "a mapping"
    if isinstance(x, list):
        return "a list"
    if x is None:
        return "nothing (null)"
    return repr(x)


def _names(ctx: _Ctx, data: Any, key: str, what: str) -> tuple[str, ...]:
    if not isinstance(data, list) or not data:
        ctx.fatal(f"'{key}' must be a non-empty list of {what} names, found {_desc(data)}", (key,))
    out: list[str] = []
    seen: set[str] = set()
    for i, x in enumerate(data):
        if _is_int(x):
            x = str(x)
        if not isinstance(x, str) or not x:
            ctx.add(f"{what} names must be strings, found {_desc(x)}", (key, i))
            continue
        if x in seen:
            ctx.add(f"{what} {x!r} is listed twice", (key, i))
        seen.add(x)
        out.append(x)
    ctx.check()
    return tuple(out)


class _States:
    """Resolves state references: an index, a value list, a var→value mapping, or a name."""

    def __init__(self, var_names: tuple[str, ...], domains: tuple[tuple, ...], values: np.ndarray):
        self.var_names, self.domains, self.values = var_names, domains, values
        self.S = int(values.shape[0])
        self._by_values: dict[tuple, int] | None = None
        self._by_name: dict[str, int] | None = None

    def _tuples(self) -> dict[tuple, int]:
        if self._by_values is None:
            cols = [np.asarray(d, dtype=object)[self.values[:, v]]
                    for v, d in enumerate(self.domains)]
            self._by_values = {t: s for s, t in enumerate(zip(*cols))}
        return self._by_values

    def _names(self) -> dict[str, int]:
        if self._by_name is None:
            self._by_name = {",".join(map(str, t)): s for t, s in self._tuples().items()}
        return self._by_name

    def resolve(self, ref: Any) -> int | str:
        """The index of the state, or a message saying why ``ref`` names none."""
        if _is_int(ref):
            if 0 <= ref < self.S:
                return ref
            return f"state index {ref} is out of range (0..{self.S - 1})"
        if isinstance(ref, list):
            if len(ref) != len(self.var_names):
                return f"a state as a list needs {len(self.var_names)} values, found {len(ref)}"
            s = self._tuples().get(tuple(ref))
            return s if s is not None else f"no state has the values {ref}"
        if isinstance(ref, dict):
            if set(ref) != set(self.var_names):
                return f"a state as a mapping needs exactly the variables {list(self.var_names)}"
            key = tuple(ref[v] for v in self.var_names)
            s = self._tuples().get(key)
            return s if s is not None else f"no state has the values {dict(ref)}"
        if isinstance(ref, str):
            s = self._names().get(ref.replace(" ", "") if len(self.var_names) > 1 else ref)
            if s is not None:
                return s
            hint = difflib.get_close_matches(ref, self._names(), n=1) if self.S <= 5000 else []
            return f"unknown state {ref!r}" + (f"; did you mean {hint[0]!r}?" if hint else "")
        return f"expected a state (an index, a list of values, or a name), found {_desc(ref)}"


# -- the reader ---------------------------------------------------------------------------------
def _variables(ctx: _Ctx, data: Any) -> tuple[tuple[str, ...], tuple[tuple, ...]]:
    items: list[tuple[Any, Any, Path_]] = []
    if isinstance(data, dict):
        items = [(k, v, ("variables", k)) for k, v in data.items()]
    elif isinstance(data, list):
        for i, x in enumerate(data):
            if not isinstance(x, dict) or set(x) != {"name", "domain"}:
                ctx.add("each variable in a list must be a mapping {name: ..., domain: ...}",
                        ("variables", i))
                continue
            items.append((x["name"], x["domain"], ("variables", i, "domain")))
    else:
        ctx.fatal(f"'variables' must be a mapping from variable names to domains, "
                  f"found {_desc(data)}", ("variables",))
    if not items:
        ctx.fatal("'variables' declares no variable", ("variables",))
    names: list[str] = []
    domains: list[tuple] = []
    for name, dom, path in items:
        if not isinstance(name, str) or not _IDENT.match(name):
            ctx.add(f"variable names must be identifiers, found {_desc(name)}", path[:-1] + (_KEY,)
                    if isinstance(data, dict) else path[:-1] + ("name",))
        elif name in names:
            ctx.add(f"variable {name!r} is declared twice", path)
        if isinstance(dom, dict):
            lo, hi = dom.get("min"), dom.get("max")
            if set(dom) != {"min", "max"} or not _is_int(lo) or not _is_int(hi) or lo > hi:
                ctx.add("an integer range domain is {min: <int>, max: <int>} with min <= max", path)
                continue
            if hi - lo + 1 > MAX_STATES:    # before the values are made: 0..10**12 is 8 TB
                ctx.add(f"the domain of {name} has {hi - lo + 1:,} values, more than the limit "
                        f"of {MAX_STATES:,} states (MAX_STATES)", path)
                continue
            dvals: tuple = tuple(range(lo, hi + 1))
        elif isinstance(dom, list) and dom:
            bad = [i for i, x in enumerate(dom) if not (_is_int(x) or (isinstance(x, str) and x))]
            if bad:
                ctx.add(f"domain values must be names or integers, found {_desc(dom[bad[0]])}",
                        path + (bad[0],))
                continue
            if len(set(dom)) != len(dom):
                dup = next(i for i, x in enumerate(dom) if x in dom[:i])
                ctx.add(f"value {dom[dup]!r} appears twice in the domain of {name}", path + (dup,))
                continue
            dvals = tuple(dom)
        else:
            ctx.add(f"a domain is {{min: .., max: ..}} or a non-empty list of values, "
                    f"found {_desc(dom)}", path)
            continue
        names.append(name)
        domains.append(dvals)
    ctx.check()
    return tuple(names), tuple(domains)


def _state_values(ctx: _Ctx, data: Any, var_names: tuple[str, ...],
                  domains: tuple[tuple, ...]) -> np.ndarray:
    V = len(var_names)
    if data == "product":
        count = 1
        for d in domains:          # Python ints: the product cannot overflow
            count *= len(d)
        if count > MAX_STATES:
            ctx.fatal(f"'states: product' has {count:,} states, more than the limit of "
                      f"{MAX_STATES:,} (MAX_STATES)", ("states",))
        grids = np.indices([len(d) for d in domains]).reshape(V, -1).T
        return np.ascontiguousarray(grids, dtype=np.int32)
    if not isinstance(data, list) or not data:
        ctx.fatal(f"'states' must be 'product' or a non-empty list of states, "
                  f"found {_desc(data)}", ("states",))
    lookup = [{x: k for k, x in enumerate(d)} for d in domains]
    values = np.empty((len(data), V), np.int32)
    seen: dict[tuple, int] = {}
    for s, x in enumerate(data):
        if isinstance(x, dict):
            if set(x) != set(var_names):
                ctx.add(f"state {s} must give exactly the variables {list(var_names)}",
                        ("states", s))
                continue
            vals = [x[v] for v in var_names]
        elif isinstance(x, list):
            vals = x
        elif V == 1:
            vals = [x]
        else:
            ctx.add(f"state {s} must be a list of {V} values (one per variable), "
                    f"found {_desc(x)}", ("states", s))
            continue
        if len(vals) != V:
            ctx.add(f"state {s} has {len(vals)} values, the model has {V} variables", ("states", s))
            continue
        row = []
        for v, val in enumerate(vals):
            k = lookup[v].get(val) if (_is_int(val) or isinstance(val, str)) else None
            if k is None:
                # A bare value (one variable) is the state's own node; else point inside it.
                step: Path_ = ((var_names[v],) if isinstance(x, dict)
                               else (v,) if isinstance(x, list) else ())
                ctx.add(f"{_desc(val)} is not in the domain of variable {var_names[v]}",
                        ("states", s) + step)
                break
            row.append(k)
        else:
            t = tuple(row)
            if t in seen:
                ctx.add(f"state {s} repeats state {seen[t]}", ("states", s))
            seen[t] = s
            values[s] = row
    ctx.check()
    return values


class _Actions:
    def __init__(self, names: tuple[str, ...]):
        self.names = names
        self.index = {n: k for k, n in enumerate(names)}

    def resolve(self, ref: Any, allow_star: bool = True) -> int | str:
        """Index, -1 for ``*`` (all actions), or a message."""
        if _is_int(ref):
            ref = str(ref)
        if isinstance(ref, str):
            if ref in self.index:
                return self.index[ref]
            if ref == "*" and allow_star:
                return -1
            hint = difflib.get_close_matches(ref, self.index, n=1)
            return f"unknown action {ref!r}" + (f"; did you mean {hint[0]!r}?" if hint else "")
        return f"expected an action name, found {_desc(ref)}"


def _blocks(ctx: _Ctx, data: Any, key: str, acts: _Actions, fields: tuple[str, ...],
            packable: bool = True) -> list[tuple[int, Path_, Any]]:
    """Split ``transitions``/``observation``/``unavailable`` into (action, path, entries) blocks.

    Either a mapping action → list of entries, or one list whose entries start with the action."""
    if isinstance(data, dict):
        out = []
        for a_name, entries in data.items():
            a = acts.resolve(a_name)
            if isinstance(a, str):
                ctx.add(a, (key, a_name, _KEY))
                continue
            if not isinstance(entries, list) and not (packable and isinstance(entries, str)):
                ctx.add(f"the entries of '{key}' for action {a_name} must be a list"
                        + (" or a packed table (a block string)" if packable else "")
                        + f", found {_desc(entries)}", (key, a_name))
                continue
            out.append((a, (key, a_name), entries))
        return out
    if isinstance(data, list):
        return [(-2, (key,), data)]   # -2: the action is each entry's first field
    ctx.fatal(f"'{key}' must be a mapping from actions to lists of {list(fields)}, or a list of "
              f"[action, {', '.join(fields)}], found {_desc(data)}", (key,))
    return []


class _Line:
    """Path step: content line ``k`` (0-based) of a packed table (a block string)."""

    __slots__ = ("k",)

    def __init__(self, k: int) -> None:
        self.k = k


def _entry_path(block: tuple[int, Path_, Any], pos: int) -> Path_:
    return block[1] + ((_Line(pos),) if isinstance(block[2], str) else (pos,))


def _packed(ctx: _Ctx, text: str, path: Path_, fields: tuple[str, ...],
            limits: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A packed table: one entry per line, ``field.. prob`` separated by blanks, all by index.

    Read by numpy in one go; only when that fails is it read line by line to say where."""
    k = len(fields)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty table is fine
            arr = np.loadtxt(io.StringIO(text), ndmin=2, comments=None)
        if arr.size == 0:
            arr = arr.reshape(0, k + 1)
        good = arr.shape[1] == k + 1
    except ValueError:
        good = False
    if good:
        idx = arr[:, :k]
        ok = (idx == np.floor(idx)) & (idx >= 0) & (idx < np.array(limits))
        if ok.all():
            n_lines = len(text.split("\n")) - (1 if text.endswith("\n") else 0)
            lines = (np.arange(arr.shape[0], dtype=np.int64) if n_lines == arr.shape[0]
                     else np.array(_content_lines(text), np.int64))
            return idx.T.astype(np.int64), arr[:, k].copy(), lines
    # The slow path: find the offending lines.
    for ln, line in enumerate(text.split("\n")):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != k + 1:
            ctx.add(f"a line of this table is '{' '.join(fields)} prob' ({k + 1} numbers), found "
                    f"{len(parts)}", path + (_Line(ln),))
            continue
        for q in range(k):
            tok = parts[q]
            # Short ASCII digit runs only: int() would take '１' and raise past 4,300 digits.
            v = int(tok) if _TABLE_INT.match(tok) and len(tok) <= 18 else -1
            if not 0 <= v < limits[q]:
                ctx.add(f"{fields[q]} must be an index 0..{limits[q] - 1} here, found {parts[q]!r}",
                        path + (_Line(ln),))
                break
        else:
            if not _TABLE_FLOAT.match(parts[k]) and parts[k].lower() not in (
                    "nan", "inf", "-inf", "+inf"):
                ctx.add(f"expected a probability, found {parts[k][:40]!r}", path + (_Line(ln),))
    ctx.check()
    # numpy refused the table, yet no line is wrong by the rules above: say so, not crash.
    ctx.fatal("this table could not be read as numbers (one entry per line: "
              f"'{' '.join(fields)} prob')", path)
    raise AssertionError("ctx.fatal raises")


def _content_lines(text: str) -> list[int]:
    """The 0-based line of each non-blank line of a table (numpy skips blank lines)."""
    return [ln for ln, line in enumerate(text.split("\n")) if line.strip()]


def _entries(ctx: _Ctx, blocks: list[tuple[int, Path_, Any]], acts: _Actions,
             fields: tuple[str, ...], resolvers: list[Callable[[Any], int | str]],
             limits: list[int]) -> tuple[np.ndarray, ...]:
    """Flatten blocks into arrays: action (-1 = ``*``), one column per field, probability, block,
    and the entry's position in its block (list index, or line of a packed table)."""
    k = len(fields)
    parts: list[tuple[np.ndarray, ...]] = []
    for b, (a_block, path, entries) in enumerate(blocks):
        if isinstance(entries, str):
            cols_b, prob_b, lines_b = _packed(ctx, entries, path, fields, limits)
            n_b = prob_b.size
            parts.append((np.full(n_b, a_block, np.int64), cols_b, prob_b,
                          np.full(n_b, b, np.int64), lines_b))
            continue
        inline = a_block == -2
        names = (("action",) if inline else ()) + fields + ("prob",)
        positions = tuple(range(len(names)))
        n_b = len(entries)
        act = np.empty(n_b, np.int64)
        cols = np.empty((k, n_b), np.int64)
        prob = np.empty(n_b, np.float64)
        pos = np.empty(n_b, np.int64)
        j = 0
        for i, e in enumerate(entries):
            if isinstance(e, dict):
                if set(e) != set(names):
                    ctx.add(f"an entry here is {{{', '.join(names)}}}, found keys {list(e)}",
                            path + (i,))
                    continue
                e = [e[f] for f in names]
                steps: tuple = names        # field q of a mapping entry is under its key
            elif isinstance(e, list) and len(e) == len(names):
                steps = positions           # ... of a list entry, at its position
            else:
                ctx.add(f"an entry here is [{', '.join(names)}], found {_desc(e)}"
                        + (f" of length {len(e)}" if isinstance(e, list) else ""), path + (i,))
                continue
            off = 0
            if inline:
                a = acts.resolve(e[0])
                if isinstance(a, str):
                    ctx.add(a, path + (i, steps[0]))
                    continue
                off = 1
            else:
                a = a_block
            ok = True
            for q in range(k):
                r = resolvers[q](e[off + q])
                if isinstance(r, str):
                    ctx.add(r, path + (i, steps[off + q]))
                    ok = False
                    break
                cols[q, j] = r
            if not ok:
                continue
            p = _prob(e[-1])
            if p is None:
                ctx.add(f"expected a probability, found {_desc(e[-1])}", path + (i, steps[-1]))
                continue
            act[j], prob[j], pos[j] = a, p, i
            j += 1
        parts.append((act[:j], cols[:, :j], prob[:j], np.full(j, b, np.int64), pos[:j]))
    ctx.check()
    if not parts:
        return (np.empty(0, np.int64), np.empty((k, 0), np.int64), np.empty(0),
                np.empty(0, np.int64), np.empty(0, np.int64))
    return (np.concatenate([q[0] for q in parts]), np.concatenate([q[1] for q in parts], axis=1),
            np.concatenate([q[2] for q in parts]), np.concatenate([q[3] for q in parts]),
            np.concatenate([q[4] for q in parts]))


def _selected_count(act: np.ndarray, rows: np.ndarray, A: int, S: int) -> int:
    """How many entries ``_row_selection`` selects, all actions together (a ``*`` entry once
    per action that does not give its row), counted without selecting them."""
    own = act >= 0
    star_rows = np.bincount(rows[~own], minlength=S)
    pairs = np.unique(act[own] * S + rows[own])      # the rows each action gives itself
    overridden = int(star_rows[pairs % S].sum()) if pairs.size else 0
    return int(own.sum()) + A * int(star_rows.sum()) - overridden


def _row_selection(act: np.ndarray, rows: np.ndarray, A: int, S: int) -> list[np.ndarray]:
    """Per action, the entries that define its rows: its own, plus ``*`` entries for rows it
    does not give itself (a row given for an action replaces the ``*`` row)."""
    star = act == -1
    out = []
    for a in range(A):
        own = act == a
        mine = np.zeros(S, bool)
        mine[rows[own]] = True
        out.append(np.flatnonzero(own | (star & ~mine[rows])))
    return out


def _duplicates(act: np.ndarray, row: np.ndarray, col: np.ndarray, ncol: int) -> np.ndarray:
    """Entries that repeat an earlier entry's (action, row, column); ``*`` counts as its own action.
    (An action's own row overriding the ``*`` row is not a repeat.)"""
    key = ((act + 1) * (row.max(initial=0) + 1) + row) * ncol + col
    order = np.argsort(key, kind="stable")
    return order[1:][np.diff(key[order]) == 0]


def _act_label(actions: tuple[str, ...], a: int) -> str:
    return "*" if a == -1 else actions[a]


def _parse(text: str, file: str, default_name: str) -> Model:
    ctx = _Ctx()
    spans = _Spans(text, file)
    try:
        try:
            data = yaml.load(text, Loader=_Loader)
        except yaml.YAMLError as e:
            msg = getattr(e, "problem", None) or str(e)
            ctx_msg = getattr(e, "context", None)
            raise SciltlError(f"YAML syntax: {msg}" + (f" ({ctx_msg})" if ctx_msg else ""),
                              _mark_span(file, e)) from None
        except ValueError as e:  # libyaml rejects some non-printable characters this way
            raise SciltlError(f"YAML syntax: {e}", Span(file, 1, 1, 1, 1)) from None
        try:
            return _build(ctx, data, file, default_name, spans)
        except _Problems:
            pass
    except _Problems:
        pass
    diags = [Diagnostic(msg, spans(path)) for msg, path in ctx.errors]
    if len(ctx.errors) >= MAX_ERRORS:
        diags.append(Diagnostic(f"stopped after {MAX_ERRORS} errors"))
    raise SciltlError(diags)


def _build(ctx: _Ctx, data: Any, file: str, default_name: str, spans: _Spans) -> Model:
    if not isinstance(data, dict):
        ctx.fatal(f"a model file is a mapping with keys {', '.join(TOP_KEYS)}; "
                  f"found {_desc(data)}", ())
    for k in data:
        if k not in TOP_KEYS:
            hint = difflib.get_close_matches(str(k), TOP_KEYS, n=1)
            ctx.add(f"unknown key {k!r}" + (f"; did you mean {hint[0]!r}?" if hint else ""),
                    (k, _KEY))
    for k in ("states", "actions", "observations", "initial", "transitions", "observation"):
        if k not in data:
            ctx.add(f"the model has no '{k}'", ())
    ctx.check()
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        ctx.add(f"'name' must be a string, found {_desc(name)}", ("name",))
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        ctx.add(f"'meta' must be a mapping, found {_desc(meta)}", ("meta",))
    if "variables" in data:
        var_names, domains = _variables(ctx, data["variables"])
        values = _state_values(ctx, data["states"], var_names, domains)
    else:
        # No variables: the states are a list of names, one variable called `state`.
        st = data["states"]
        if (not isinstance(st, list) or not st
                or any(not (_is_int(x) or isinstance(x, str)) for x in st)):
            ctx.fatal("without 'variables', 'states' must be a list of state names", ("states",))
        var_names, domains = ("state",), (tuple(st),)
        if len(set(st)) != len(st):
            dup = next(i for i, x in enumerate(st) if x in st[:i])
            ctx.fatal(f"state {st[dup]!r} is listed twice", ("states", dup))
        values = np.arange(len(st), dtype=np.int32)[:, None]
    actions = _names(ctx, data["actions"], "actions", "action")
    observations = _names(ctx, data["observations"], "observations", "observation")
    S, A, Z = int(values.shape[0]), len(actions), len(observations)
    too_big = size_problem(S, A, Z)
    if too_big is not None:    # before the (A, S) availability and row pointers
        ctx.fatal(f"the model has {too_big}", ("states",))
    states = _States(var_names, domains, values)
    acts = _Actions(actions)
    obs_index = {o: k for k, o in enumerate(observations)}

    def obs_ref(x: Any) -> int | str:
        key = str(x) if _is_int(x) else x
        if isinstance(key, str) and key in obs_index:
            return obs_index[key]
        hint = difflib.get_close_matches(str(x), obs_index, n=1)
        return f"unknown observation {_desc(x)}" + (f"; did you mean {hint[0]!r}?" if hint else "")

    # -- unavailable ------------------------------------------------------------------------------
    available: np.ndarray | None = None
    if "unavailable" in data:
        available = np.ones((A, S), bool)
        ublocks = _blocks(ctx, data["unavailable"], "unavailable", acts, ("state",),
                          packable=False)
        # Per-action blocks here are plain lists of states, not [state, prob] pairs.
        for a_block, path, entries in ublocks:
            for i, e in enumerate(entries):
                if a_block == -2:
                    if not isinstance(e, list) or len(e) != 2:
                        ctx.add(f"an entry of 'unavailable' is [action, state], "
                                f"found {_desc(e)}", path + (i,))
                        continue
                    a = acts.resolve(e[0])
                    if isinstance(a, str):
                        ctx.add(a, path + (i, 0))
                        continue
                    s, spath = states.resolve(e[1]), path + (i, 1)
                else:
                    a, s, spath = a_block, states.resolve(e), path + (i,)
                if isinstance(s, str):
                    ctx.add(s, spath)
                    continue
                available[slice(None) if a == -1 else a, s] = False
        ctx.check()

    # -- initial ----------------------------------------------------------------------------------
    init = np.zeros(S)
    init_path: dict[int, Path_] = {}
    idata = data["initial"]
    if idata == "uniform":
        init[:] = 1.0 / S
    elif isinstance(idata, str):
        cols_i, prob_i, lines_i = _packed(ctx, idata, ("initial",), ("state",), [S])
        st_i = cols_i[0]
        dups = _duplicates(np.zeros_like(st_i), st_i, np.zeros_like(st_i), 1)
        for e in dups[:MAX_ERRORS].tolist():
            ctx.add(f"state {states_name(var_names, domains, values, int(st_i[e]))} appears "
                    "twice in 'initial'", ("initial", _Line(int(lines_i[e]))))
        ctx.check()
        init[st_i] = prob_i
        init_path = {s: ("initial", _Line(int(ln)))
                     for s, ln in zip(st_i.tolist(), lines_i.tolist())}
    else:
        # (state ref, probability, entry path, probability path, state ref path)
        pairs: list[tuple[Any, Any, Path_, Path_, Path_]]
        if isinstance(idata, dict):
            pairs = [(k, v, ("initial", k), ("initial", k), ("initial", k, _KEY))
                     for k, v in idata.items()]
        elif isinstance(idata, list):
            pairs = []
            for i, e in enumerate(idata):
                if not isinstance(e, list) or len(e) != 2:
                    ctx.add(f"an entry of 'initial' is [state, probability], found {_desc(e)}",
                            ("initial", i))
                    continue
                pairs.append((e[0], e[1], ("initial", i), ("initial", i, 1), ("initial", i, 0)))
        else:
            ctx.fatal("'initial' is 'uniform', a list of [state, probability] or a mapping "
                      f"state: probability; found {_desc(idata)}", ("initial",))
            pairs = []
        for ref, pv, epath, ppath, rpath in pairs:
            s = states.resolve(ref)
            if isinstance(s, str):
                ctx.add(s, rpath)
                continue
            p = _prob(pv)
            if p is None:
                ctx.add(f"expected a probability, found {_desc(pv)}", ppath)
                continue
            if s in init_path:
                ctx.add(f"state {states_name(var_names, domains, values, s)} appears twice "
                        "in 'initial'", rpath)
                continue
            init[s] = p
            init_path[s] = epath
        ctx.check()

    # -- transitions ------------------------------------------------------------------------------
    tblocks = _blocks(ctx, data["transitions"], "transitions", acts, ("from", "to"))
    t_act, t_cols, t_prob, t_blk, t_pos = _entries(ctx, tblocks, acts, ("from", "to"),
                                                  [states.resolve, states.resolve], [S, S])
    t_from, t_to = t_cols[0], t_cols[1]

    def t_path(e: int) -> Path_:
        return _entry_path(tblocks[int(t_blk[e])], int(t_pos[e]))

    for e in _duplicates(t_act, t_from, t_to, S)[:MAX_ERRORS].tolist():
        ctx.add(f"transition ({_act_label(actions, int(t_act[e]))}, "
                f"{states_name(var_names, domains, values, int(t_from[e]))} -> "
                f"{states_name(var_names, domains, values, int(t_to[e]))}) is given twice",
                t_path(e))
    ctx.check()
    problem = entries_problem(_selected_count(t_act, t_from, A, S))
    if problem is not None:     # before the rows are selected ('*' entries repeat per action)
        ctx.fatal(problem, ("transitions",))

    indptr = np.zeros((A, S + 1), np.int64)
    T_indices: list[np.ndarray] = []
    T_probs: list[np.ndarray] = []
    for a, sel in enumerate(_row_selection(t_act, t_from, A, S)):
        if available is not None:
            blocked = ~available[a, t_from[sel]]
            for e in sel[blocked & (t_act[sel] == a)][:MAX_ERRORS].tolist():
                ctx.add(f"a transition is given for action {actions[a]} in state "
                        f"{states_name(var_names, domains, values, int(t_from[e]))}, "
                        "where 'unavailable' says it cannot be taken", t_path(e))
            sel = sel[~blocked]
        # Stable: within a row, entries keep the order of the file (so write/load round-trips).
        sel = sel[np.argsort(t_from[sel], kind="stable")]
        indptr[a, 1:] = np.cumsum(np.bincount(t_from[sel], minlength=S))
        T_indices.append(t_to[sel].astype(np.int32))
        T_probs.append(t_prob[sel].copy())
    ctx.check()

    # -- observation ------------------------------------------------------------------------------
    oblocks = _blocks(ctx, data["observation"], "observation", acts, ("state", "obs"))
    o_act, o_cols, o_prob, o_blk, o_pos = _entries(ctx, oblocks, acts, ("state", "obs"),
                                                  [states.resolve, obs_ref], [S, Z])
    o_state, o_obs = o_cols[0], o_cols[1]

    def o_path(e: int) -> Path_:
        return _entry_path(oblocks[int(o_blk[e])], int(o_pos[e]))

    for e in _duplicates(o_act, o_state, o_obs, Z)[:MAX_ERRORS].tolist():
        ctx.add(f"observation ({_act_label(actions, int(o_act[e]))}, "
                f"{states_name(var_names, domains, values, int(o_state[e]))}, "
                f"{observations[int(o_obs[e])]}) is given twice", o_path(e))
    ctx.check()
    problem = entries_problem(_selected_count(o_act, o_state, A, S), "the observation table")
    if problem is not None:
        ctx.fatal(problem, ("observation",))
    # Each (action, state, observation) is given once (duplicates were refused above), so the
    # CSR rows hold the file's probabilities as written.
    o_sel = _row_selection(o_act, o_state, A, S)
    o_all = np.concatenate(o_sel) if o_sel else np.zeros(0, np.int64)
    O_indptr, O_indices, O_probs = csr_rows(
        A, S, np.repeat(np.arange(A), [x.size for x in o_sel]), o_state[o_all], o_obs[o_all],
        o_prob[o_all])
    del o_sel, o_all

    model = Model(name=name, var_names=var_names, domains=domains, values=values, actions=actions,
                  observations=observations, T_indptr=indptr, T_indices=T_indices, T_probs=T_probs,
                  O_indptr=O_indptr, O_indices=O_indices, O_probs=O_probs, init=init,
                  available=available, meta={**meta, "source": file})

    def last_entry(kind: str, a: int, s: int) -> Path_:
        if kind == "T":
            hit = np.flatnonzero(((t_act == a) | (t_act == -1)) & (t_from == s))
            if hit.size:
                return t_path(int(hit[-1]))
            if isinstance(data["transitions"], dict):
                return ("transitions", actions[a])
            return ("transitions",)
        hit = np.flatnonzero(((o_act == a) | (o_act == -1)) & (o_state == s))
        if hit.size:
            return o_path(int(hit[-1]))
        return ("observation",)

    def where(kind: str, a: int, s: int) -> Span | None:
        if kind == "init":
            return spans(init_path.get(s, ("initial",)))
        return spans(last_entry(kind, a, s))

    validate_model(model, where)
    return model


def states_name(var_names: tuple[str, ...], domains: tuple[tuple, ...], values: np.ndarray,
                s: int) -> str:
    """The compact name of state ``s`` as references write it: ``tiger-left`` or ``0,1,3,2``."""
    vals = [domains[v][values[s, v]] for v in range(len(var_names))]
    return str(vals[0]) if len(vals) == 1 else ",".join(map(str, vals))


def load_yaml(path: str | Path) -> Model:
    """Read a YAML model file (docs/model-yaml.md); its name defaults to the file's stem."""
    path = Path(path)
    text = read_text(path, "model file")
    return _parse(text, str(path), path.stem)


def parse_yaml(text: str, file: str = "<string>", name: str = "model") -> Model:
    """Parse the text of a YAML model (for tests and inline use)."""
    return _parse(text, file, name)


# -- the writer ---------------------------------------------------------------------------------
# A name both dumpers write plain: a letter or '_' first (no number, no '.inf'), then letters,
# digits and '_', and none of the words YAML 1.1 reads as a boolean or null.
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_YAML11_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null"}


def _flow(x: Any) -> str:
    """One YAML flow value quoted by the loader's rules (so names come back as the same names),
    and also by YAML 1.1's, which standard readers (``yaml.safe_load``) apply: there ``yes``,
    ``no``, ``on``, ``off``, ``0x10`` or ``12:30`` are not strings unless quoted."""
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in x) + "]"
    if isinstance(x, str) and _PLAIN.match(x) and x.lower() not in _YAML11_WORDS:
        return x     # what the dumper writes, without its cost (65,536 names take seconds)
    if isinstance(x, str) and any(c in x for c in ",[]{}"):
        # The writer puts names in flow collections, where these split a plain scalar: a
        # composite observation (`sensor=good,cell=s00`) or an action of a family (`ping[0]`)
        # would read back as two names or a list. JSON's string is YAML's double-quoted one.
        return json.dumps(x, ensure_ascii=False)
    s = _dump_flow(x, _Dumper)
    if isinstance(x, str) and yaml.safe_load(s) != x:
        s = _dump_flow(x, yaml.SafeDumper)
    return s


def _dump_flow(x: Any, dumper: Any) -> str:
    s = yaml.dump(x, Dumper=dumper, default_flow_style=True, width=1 << 30)
    return s[:-5] if s.endswith("\n...\n") else s.rstrip("\n")


def _float(x: float) -> str:
    r = repr(float(x))
    if r in ("inf", "-inf", "nan"):
        return {"inf": ".inf", "-inf": "-.inf", "nan": ".nan"}[r]
    if "e" in r and "." not in r:
        m, e = r.split("e")
        r = f"{m}.0e{e}"
    return r


def _plain(x: Any) -> Any:
    """Meta values as plain YAML data (numpy scalars/arrays, tuples)."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return str(x)


PACK_ABOVE = 20000


def write_yaml(model: Model, out: str | Path | IO[str], packed: bool | None = None) -> None:
    """Write ``model`` in the YAML schema, compactly: states as ``product`` when they are the full
    product of the domains, states referred to by index, entries as one flow list per line or,
    when ``packed`` (default: more than ``PACK_ABOVE`` entries), as packed tables (block strings,
    read ~100x faster). ``load_model`` on the result gives back equal arrays (``meta`` too,
    except ``source``)."""
    if isinstance(out, (str, Path)):
        with open(out, "w", encoding="utf-8") as fh:
            write_yaml(model, fh, packed)
        return
    m = model
    if packed is None:
        packed = (sum(int(x.size) for x in m.T_probs)
                  + sum(int(np.count_nonzero(p)) for p in m.O_probs)) > PACK_ABOVE
    S, A = m.n_states, m.n_actions
    w = out.write
    w("# sciltl explicit POMDP model; schema: docs/model-yaml.md\n")
    w(f"name: {_flow(m.name)}\n")
    w("variables:\n")
    for v, (vn, dom) in enumerate(zip(m.var_names, m.domains)):
        if (dom and all(_is_int(x) for x in dom)
                and tuple(dom) == tuple(range(dom[0], dom[0] + len(dom)))):
            w(f"  {_flow(vn)}: {{min: {dom[0]}, max: {dom[-1]}}}\n")
        else:
            w(f"  {_flow(vn)}: {_flow(list(dom))}\n")
    prod = np.indices([len(d) for d in m.domains]).reshape(len(m.domains), -1).T
    if prod.shape == m.values.shape and np.array_equal(prod, m.values):
        w("states: product\n")
    else:
        w("states:\n")
        cells = [[_flow(x) for x in dom] for dom in m.domains]
        for row in m.values.tolist():
            w("- [" + ", ".join(cells[v][k] for v, k in enumerate(row)) + "]\n")
    w(f"actions: {_flow(list(m.actions))}\n")
    w(f"observations: {_flow(list(m.observations))}\n")
    nz = np.flatnonzero(m.init)
    if not nz.size:
        w("initial: []\n")
    else:
        w("initial: |\n" if packed else "initial:\n")
        fmt = "  {} {}\n" if packed else "- [{}, {}]\n"
        w("".join(fmt.format(s, _float(p)) for s, p in zip(nz.tolist(), m.init[nz].tolist())))
    # A name '*' would be read as the wildcard only if no action had that name; see the loader.
    w("transitions:\n")
    for a in range(A):
        w(f"  {_flow(m.actions[a])}:")
        ptr = m.T_indptr[a]
        rows = np.repeat(np.arange(S), np.diff(ptr)).tolist()
        if not rows:
            w(" []\n")
            continue
        fmt = "    {} {} {}\n" if packed else "  - [{}, {}, {}]\n"
        w(" |\n" if packed else "\n")
        w("".join(fmt.format(s, t, _float(p))
                  for s, t, p in zip(rows, m.T_indices[a].tolist(), m.T_probs[a].tolist())))
    w("observation:\n")
    # Each action's rows as (state, observation, probability), zeros left out, by state and
    # then observation (the CSR order).
    o_rows = []
    for a in range(A):
        keep = m.O_probs[a] != 0.0
        o_rows.append((np.repeat(np.arange(S), np.diff(m.O_indptr[a]))[keep],
                       m.O_indices[a][keep], m.O_probs[a][keep]))
    same = (A > 1 and "*" not in m.actions
            and all(all(np.array_equal(x, y) for x, y in zip(o_rows[0], o_rows[a]))
                    for a in range(1, A)))
    # Every action observing alike is written once, as '*' (None here).
    o_acts: list[int | None] = [None] if same else list(range(A))
    for oa in o_acts:
        ss, oo, pp = o_rows[0 if oa is None else oa]
        w(f"  {_flow('*' if oa is None else m.actions[oa])}:")
        if not ss.size:
            w(" []\n")
            continue
        if packed:
            w(" |\n")
            w("".join(f"    {s} {o} {_float(p)}\n"
                      for s, o, p in zip(ss.tolist(), oo.tolist(), pp.tolist())))
        else:
            w("\n")
            w("".join(f"  - [{s}, {_flow(m.observations[o])}, {_float(p)}]\n"
                      for s, o, p in zip(ss.tolist(), oo.tolist(), pp.tolist())))
    if m.available is not None:
        w("unavailable:")
        blocked = [(a, np.flatnonzero(~m.available[a])) for a in range(A)]
        blocked = [(a, ss) for a, ss in blocked if ss.size]
        if not blocked:
            w(" {}\n")
        else:
            w("\n")
            for a, ss in blocked:
                w(f"  {_flow(m.actions[a])}: [{', '.join(map(str, ss.tolist()))}]\n")
    meta = {k: v for k, v in m.meta.items() if k != "source"}
    if meta:
        w("meta: " + yaml.dump(_plain(meta), Dumper=_Dumper, default_flow_style=True,
                               width=1 << 30))


def dump_yaml(model: Model) -> str:
    """``write_yaml`` into a string."""
    buf = io.StringIO()
    write_yaml(model, buf)
    return buf.getvalue()
