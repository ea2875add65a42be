"""Reader for POMDPX, the XML format of APPL/SARSOP and DESPOT (RockSample ships in it).

A POMDPX model is a dynamic Bayesian network over factored variables:

- each ``StateVar`` (``vnamePrev``/``vnameCurr``, ``fullyObs``) becomes one sciltl variable,
  named after what its two names share (``rover_0``/``rover_1`` -> ``rover``; otherwise
  ``vnameCurr``), so predicates can say ``P(rover == 2) > 0.9``; its domain is the
  ``ValueEnum`` names, or the integers ``0..n-1`` for ``NumValues n`` (written ``s0``, ``s1``..
  in the tables, as APPL does);
- the states are every combination of the variables' values (the last variable fastest);
- the one ``ActionVar``'s values are the actions (``a0``.. for ``NumValues``);
- an observation is one value of each ``ObsVar`` (``o0``.. for ``NumValues``) and of each fully
  observable state variable (its value after the step); with several, its name joins
  ``var=value`` parts with commas;
- ``InitialStateBelief``, ``StateTransitionFunction`` and ``ObsFunction`` are products of
  their ``CondProb`` tables: ``T(s'|s,a) = prod_i P(x_i' | parents)``, where parents are the
  action, previous-step variables and (a DAG) current-step ones; ``O(o|a,s')`` likewise;
- a table is ``TBL`` (``Entry`` = ``Instance`` + ``ProbTable``; ``*`` repeats the numbers for
  every value of its position, ``-`` takes one number per value, row-major over the ``-``
  positions; ``identity`` and ``uniform``; later entries override earlier ones; entries not
  given are 0) or ``DD``, a decision diagram (see ``_DD``); both become one dense table, as the
  file spells it out (``dense_problem`` bounds it), and then its rows' non-zeros (``_Rows``);
- a distribution (a table's row) must sum to 1: within ``ROW_TOL`` it is kept as written; within
  what rounding its numbers to 6 significant digits explains (``ROUNDING_PER_ENTRY`` per
  non-zero number: SARSOP's ``pomdpconvert`` writes such files) it is rescaled to sum to 1 and
  noted in ``meta["notes"]``; further off, it is an error at the ``Entry`` that wrote the row;
- ``Discount`` is kept in ``meta``; ``RewardFunction`` is checked to be XML and dropped.

The model's rows are built from the factors' non-zeros only: a state's successors (its
observations) are the combinations of the non-zero entries of its factors' rows, so the work
and memory follow the model's non-zeros, never ``S x S`` or ``A x S x Z``.

The XML is read with the standard library's expat parser, with document type declarations
refused (so no entity can expand: no "billion laughs"), and every size (the product of the
domains, each table, the transitions' and observations' non-zeros) is checked against
``sciltl.core.limits`` before its array is made.
"""
from __future__ import annotations

import re
import xml.parsers.expat
from dataclasses import dataclass, field
from math import prod
from pathlib import Path

import numpy as np

from sciltl.core.limits import (MAX_ACTIONS, MAX_OBSERVATIONS, MAX_STATES, MAX_TABLE_ENTRIES,
                                dense_problem, entries_problem, size_problem)
from sciltl.core.model import ROW_TOL, Model
from sciltl.core.validate import validate_model
from sciltl.errors import SciltlError, Span, read_bytes

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_MAX_VALUES = max(MAX_STATES, MAX_ACTIONS, MAX_OBSERVATIONS)


# -- XML with positions ---------------------------------------------------------------------------

@dataclass
class _El:
    tag: str
    attrib: dict[str, str]
    line: int
    col: int
    text: str = ""
    children: list[_El] = field(default_factory=list)

    def find(self, tag: str) -> _El | None:
        return next((c for c in self.children if c.tag == tag), None)

    def all(self, tag: str) -> list[_El]:
        return [c for c in self.children if c.tag == tag]


class _Doc:
    """The parsed file: the element tree and the helpers that locate errors in it."""

    def __init__(self, text: str | bytes, file: str) -> None:
        self.file = file
        self.root = self._parse(text)

    def span(self, el: _El) -> Span:
        return Span(self.file, el.line, el.col, el.line, el.col + len(el.tag) + 1)

    def err(self, msg: str, el: _El) -> SciltlError:
        return SciltlError(msg, self.span(el))

    def _parse(self, text: str | bytes) -> _El:
        p = xml.parsers.expat.ParserCreate()
        p.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
        stack: list[_El] = []
        top: list[_El] = []
        texts: list[list[str]] = []

        def refuse(*_: object) -> None:
            # A DTD is where entities are declared: a POMDPX file needs none, and refusing it
            # is what keeps an entity from expanding into gigabytes ("billion laughs").
            raise SciltlError("POMDPX files must not contain a document type declaration "
                              "(<!DOCTYPE ...>) or entities",
                              Span(self.file, p.CurrentLineNumber, p.CurrentColumnNumber + 1,
                                   p.CurrentLineNumber, p.CurrentColumnNumber + 2))

        def start(tag: str, attrib: dict[str, str]) -> None:
            el = _El(tag, attrib, p.CurrentLineNumber, p.CurrentColumnNumber + 1)
            (stack[-1].children if stack else top).append(el)
            stack.append(el)
            texts.append([])

        def end(tag: str) -> None:
            stack.pop().text = "".join(texts.pop())

        def chars(data: str) -> None:
            if texts:
                texts[-1].append(data)

        p.StartDoctypeDeclHandler = refuse
        p.EntityDeclHandler = refuse
        p.StartElementHandler = start
        p.EndElementHandler = end
        p.CharacterDataHandler = chars
        try:
            p.Parse(text, True)
        except xml.parsers.expat.ExpatError as e:
            raise SciltlError(f"not well-formed XML: {xml.parsers.expat.errors.messages[e.code]}",
                              Span(self.file, e.lineno, e.offset + 1, e.lineno, e.offset + 2)
                              ) from None
        root = top[0]
        if root.tag != "pomdpx":
            raise self.err(f"expected a <pomdpx> document, found <{root.tag}>", root)
        return root


# -- variables --------------------------------------------------------------------------------

@dataclass
class _Space:
    """A variable's values and how the tables name them: the ``ValueEnum`` names, or
    ``prefix`` + index for ``NumValues`` (made on demand: a count may be millions)."""

    kind: str               # "state", "action", "observation"
    name: str
    n: int
    names: tuple[str, ...] | None     # None: NumValues, named prefix0, prefix1, ..
    prefix: str
    el: _El
    prev: str | None = None          # a current-step state variable: its previous-step name
    _ix: dict[str, int] | None = field(default=None, init=False, repr=False)

    @property
    def values(self) -> tuple:
        """The sciltl domain: the names, or the integers 0..n-1."""
        return self.names if self.names is not None else tuple(range(self.n))

    def label(self, k: int) -> str:
        return self.names[k] if self.names is not None else f"{self.prefix}{k}"

    def index(self, tok: str) -> int | None:
        if self.names is not None:
            if self._ix is None:
                self._ix = {nm: k for k, nm in enumerate(self.names)}
            return self._ix.get(tok)
        digits = tok[len(self.prefix):]
        if (tok.startswith(self.prefix) and digits.isascii() and digits.isdigit()
                and len(digits) <= 18 and (digits == "0" or not digits.startswith("0"))):
            k = int(digits)
            return k if k < self.n else None
        return None


def _space(doc: _Doc, el: _El, kind: str, name: str, prefix: str) -> _Space:
    enum, num = el.find("ValueEnum"), el.find("NumValues")
    if (enum is None) == (num is None):
        raise doc.err(f"a {kind} variable needs one of <ValueEnum> and <NumValues>", el)
    if num is not None:
        tok = num.text.strip()
        if not re.fullmatch(r"[0-9]{1,18}", tok) or int(tok) < 1:
            raise doc.err(f"<NumValues> must be a positive integer, not {tok[:30]!r}", num)
        n = int(tok)
        if n > _MAX_VALUES:
            raise doc.err(f"{n:,} values, more than any limit allows ({_MAX_VALUES:,})", num)
        return _Space(kind, name, n, None, prefix, el)
    assert enum is not None
    names = tuple(enum.text.split())
    if not names:
        raise doc.err("<ValueEnum> lists no values", enum)
    if len(set(names)) < len(names):
        dup = next(x for x in names if names.count(x) > 1)
        raise doc.err(f"the value {dup!r} is listed twice", enum)
    bad = next((x for x in names if x in ("*", "-")), None)
    if bad is not None:
        raise doc.err(f"{bad!r} is a wildcard in the tables and cannot be a value", enum)
    return _Space(kind, name, len(names), names, prefix, el)


def _var_name(prev: str, curr: str) -> str:
    """What the two names share (``rock_0``, ``rock_1`` -> ``rock``), else ``curr``; made an
    identifier so that predicates can name it."""
    k = 0
    while k < min(len(prev), len(curr)) and prev[k] == curr[k]:
        k += 1
    base = prev[:k].rstrip("_")
    name = base if base and k < max(len(prev), len(curr)) else curr
    name = re.sub(r"\W", "_", name)
    return name if _IDENT.match(name) else f"v_{name}"


# -- tables -------------------------------------------------------------------------------------

_NUM = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")


@dataclass
class _CPT:
    """One ``CondProb``, read: the table ``P[parents..., var]`` as the file spells it out, and
    for a TBL which ``Entry`` last wrote each row (``src``, -1: none), to locate a bad row."""

    var: str
    parents: list[str]
    table: np.ndarray
    el: _El
    entries: list[_El]
    src: np.ndarray | None


def _table(doc: _Doc, cp: _El, spaces: dict[str, _Space], what: str) -> _CPT:
    """One ``CondProb`` as a dense table (its size checked first: ``dense_problem``)."""
    var_el, par_el, prm = cp.find("Var"), cp.find("Parent"), cp.find("Parameter")
    if var_el is None or prm is None:
        raise doc.err(f"a <CondProb> of {what} needs <Var> and <Parameter>", cp)
    names = var_el.text.split()
    if len(names) != 1:
        raise doc.err(f"<Var> must name one variable, not {len(names)}", var_el)
    parents = [] if par_el is None else par_el.text.split()
    if parents == ["null"]:
        parents = []
    for nm in names + parents:
        if nm not in spaces:
            raise doc.err(f"unknown variable {nm!r} in {what}",
                          var_el if nm in names else par_el or var_el)
    if len(set(parents)) < len(parents):
        raise doc.err("a parent is listed twice", par_el or cp)
    kind = prm.attrib.get("type", "TBL")
    if kind not in ("TBL", "DD"):
        raise doc.err(f"unknown parameter type {kind!r} (POMDPX has TBL and DD)", prm)
    order = parents + names
    dims = [spaces[nm].n for nm in order]
    problem = dense_problem(prod(dims), f"the table of {names[0]} given "
                                        f"{', '.join(parents) or 'nothing'}")
    if problem is not None:
        raise doc.err(problem, cp)
    table = np.zeros(dims)
    if kind == "DD":
        _DD(doc, prm, table, order, spaces).fill()
        return _CPT(names[0], parents, table, cp, [], None)
    entries = prm.all("Entry")
    # One int32 per row (a row is at least one float64: at most half the table's bytes), so a
    # bad row's error can point at the entry that wrote it.
    src = np.full(dims[:-1], -1, np.int32)
    for e_ix, entry in enumerate(entries):
        inst, pt = entry.find("Instance"), entry.find("ProbTable")
        if inst is None or pt is None:
            raise doc.err("an <Entry> needs <Instance> and <ProbTable>", entry)
        toks = inst.text.split()
        if len(toks) != len(order):
            raise doc.err(f"the instance names {len(toks)} values; {what} is over "
                          f"{len(order)} variables ({' '.join(order)})", inst)
        sel: list[slice | int] = []
        dash: list[int] = []
        for pos, tok in enumerate(toks):
            if tok in ("*", "-"):
                sel.append(slice(None))
                if tok == "-":
                    dash.append(pos)
            else:
                sp = spaces[order[pos]]
                k = sp.index(tok)
                if k is None:
                    some = " ".join(sp.label(i) for i in range(min(sp.n, 10)))
                    raise doc.err(f"{tok!r} is not a value of {order[pos]} (its values: "
                                  f"{some}{' ..' if sp.n > 10 else ''})", inst)
                sel.append(k)
        body = pt.text.split()
        shape = [dims[k] if k in dash else 1 for k in range(len(order))
                 if isinstance(sel[k], slice)]
        if body == ["identity"]:
            if len(dash) != 2 or dims[dash[0]] != dims[dash[1]]:
                raise doc.err("'identity' needs two '-' positions over as many values", pt)
            vals = np.eye(dims[dash[0]]).reshape(shape)
        elif body == ["uniform"]:
            vals = np.full(shape, 1.0 / dims[-1])
        else:
            need = prod(dims[k] for k in dash)
            bad = next((t for t in body if not _NUM.match(t)), None)
            if bad is not None:
                raise doc.err(f"expected numbers, 'identity' or 'uniform', found {bad[:30]!r}", pt)
            if len(body) != need:
                raise doc.err(f"expected {need} number{'s' if need != 1 else ''} for the "
                              f"{len(dash)} '-' position{'s' if len(dash) != 1 else ''}, found "
                              f"{len(body)}", pt)
            vals = np.array([float(t) for t in body]).reshape(shape)
        table[tuple(sel)] = vals
        src[tuple(sel[:-1])] = e_ix
    return _CPT(names[0], parents, table, cp, entries, src)


class _DD:
    """A ``type="DD"`` parameter: a decision diagram (``Node``/``Edge`` tests, ``Terminal``
    values, ``SubDAG`` of type ``deterministic``, ``persistent``, ``uniform`` or ``template``
    (a ``SubDAGTemplate`` by ``idref``)), written into the same dense table as TBL. A variable
    a path does not test takes every value, as ``*`` does; an ``Edge`` ``val="*"`` too."""

    def __init__(self, doc: _Doc, prm: _El, table: np.ndarray, order: list[str],
                 spaces: dict[str, _Space]) -> None:
        self.doc, self.table, self.order, self.spaces = doc, table, order, spaces
        self.pos = {nm: k for k, nm in enumerate(order)}
        self.templates = {t.attrib.get("id", ""): t for t in prm.all("SubDAGTemplate")}
        self.dag = prm.find("DAG")
        if self.dag is None:
            raise doc.err("a DD parameter needs a <DAG>", prm)
        self.visits = 0
        self.active: list[str] = []

    def fill(self) -> None:
        assert self.dag is not None
        self.walk(self._only(self.dag), [slice(None)] * len(self.order))

    def _only(self, el: _El) -> _El:
        kids = [c for c in el.children if c.tag in ("Node", "Terminal", "SubDAG")]
        if len(kids) != 1:
            raise self.doc.err(f"<{el.tag}> must hold one <Node>, <Terminal> or <SubDAG>, not "
                               f"{len(kids)}", el)
        return kids[0]

    def _var(self, el: _El, nm: str, sel: list) -> int:
        if nm not in self.pos:
            raise self.doc.err(f"the diagram tests {nm!r}, which is not among the table's "
                               f"variables ({' '.join(self.order)})", el)
        return self.pos[nm]

    def walk(self, el: _El, sel: list) -> None:
        # Every step costs a visit: templates used twice in a chain would double the work at
        # each level, so the visits are bounded like a table's entries.
        self.visits += 1
        if self.visits > MAX_TABLE_ENTRIES:
            raise self.doc.err(f"the diagram needs more than {MAX_TABLE_ENTRIES:,} steps "
                               f"(MAX_TABLE_ENTRIES)", el)
        doc, last = self.doc, len(self.order) - 1
        if el.tag == "Terminal":
            tok = el.text.strip()
            if not _NUM.match(tok):
                raise doc.err(f"a <Terminal> holds a number, not {tok[:30]!r}", el)
            self.table[tuple(sel)] = float(tok)
            return
        if el.tag == "Node":
            k = self._var(el, el.attrib.get("var", ""), sel)
            if not isinstance(sel[k], slice):
                raise doc.err(f"{self.order[k]!r} is tested twice on one path", el)
            for edge in el.all("Edge"):
                val = edge.attrib.get("val", "")
                sub = list(sel)
                if val != "*":
                    i = self.spaces[self.order[k]].index(val)
                    if i is None:
                        raise doc.err(f"{val!r} is not a value of {self.order[k]}", edge)
                    sub[k] = i
                self.walk(self._only(edge), sub)
            return
        kind, nm = el.attrib.get("type", ""), el.attrib.get("var", "")
        if kind == "template":
            ref = el.attrib.get("idref", "")
            t = self.templates.get(ref)
            if t is None:
                raise doc.err(f"no <SubDAGTemplate id={ref!r}>", el)
            if ref in self.active:
                raise doc.err(f"the template {ref!r} uses itself", el)
            self.active.append(ref)
            self.walk(self._only(t), sel)
            self.active.pop()
            return
        if kind not in ("deterministic", "persistent", "uniform"):
            raise doc.err(f"unknown <SubDAG> type {kind!r} (deterministic, persistent, uniform "
                          f"or template)", el)
        if nm != self.order[last]:
            raise doc.err(f"a {kind} <SubDAG> gives the table's own variable "
                          f"{self.order[last]!r}, not {nm!r}", el)
        sp = self.spaces[nm]
        rows = list(sel)
        rows[last] = slice(None)
        if kind == "uniform":
            self.table[tuple(rows)] = 1.0 / sp.n
        elif kind == "deterministic":
            i = sp.index(el.attrib.get("val", ""))
            if i is None:
                raise doc.err(f"{el.attrib.get('val', '')!r} is not a value of {nm}", el)
            self.table[tuple(rows)] = 0.0
            rows[last] = i
            self.table[tuple(rows)] = 1.0
        else:
            if sp.prev is None or sp.prev not in self.pos:
                raise doc.err(f"'persistent' keeps {nm}'s previous value, so the table must "
                              f"have {sp.prev or 'it'} as a parent", el)
            k = self.pos[sp.prev]
            fixed = [sel[k]] if not isinstance(sel[k], slice) else range(sp.n)
            for i in fixed:
                rows[k], rows[last] = i, slice(None)
                self.table[tuple(rows)] = 0.0
                rows[last] = i
                self.table[tuple(rows)] = 1.0


# SARSOP's ``pomdpconvert`` writes every probability with C++'s default stream precision, 6
# significant digits (``0.0166667`` for 1/60), and zeros as ``0``: a non-zero entry p <= 1 is
# off by at most half a unit in its 6th digit, at most 5e-7, and a zero is exact. A row of k
# non-zero entries then sums to within k·5e-7 of 1; on top of it, ROW_TOL is what an exact row
# already may be off by (the float sum). Such a row is rescaled (and noted), as the .POMDP
# reader does with its RENORM_TOL; one further off is an error.
ROUNDING_PER_ENTRY = 5e-7


def _row_where(doc: _Doc, cpt: _CPT, spaces: dict[str, _Space], at: tuple[int, ...]
               ) -> tuple[str, _El]:
    """`` when a=x, b=y`` for the row ``at`` of the table, and the element that wrote it."""
    where = (" when " + ", ".join(f"{nm}={spaces[nm].label(k)}"
                                  for nm, k in zip(cpt.parents, at))) if cpt.parents else ""
    el = cpt.el
    if cpt.src is not None and int(cpt.src[at]) >= 0:
        el = cpt.entries[int(cpt.src[at])]
    return where, el


def _check_rows(doc: _Doc, cpt: _CPT, spaces: dict[str, _Space], what: str,
                notes: list[str]) -> None:
    """Every distribution of the table (its last axis) has no negative entry and sums to 1:
    within ROW_TOL as it is, or within the file's rounding (``ROUNDING_PER_ENTRY``), rescaled
    in place and noted in ``notes``. A row further off is an error at the entry that wrote
    it."""
    table, var = cpt.table, cpt.var
    if table.min() < 0:
        neg = (table < 0).any(axis=-1)
        at = tuple(int(k) for k in np.argwhere(np.atleast_1d(neg))[0])[:neg.ndim]
        where, el = _row_where(doc, cpt, spaces, at)
        raise doc.err(f"the table of {var} in {what} has a negative probability{where}", el)
    sums = np.asarray(table.sum(axis=-1))
    dev = np.abs(sums - 1.0)
    fix = ~(dev <= ROW_TOL)
    bad = np.zeros(sums.shape, bool)
    if fix.any():
        tol = np.count_nonzero(table[fix], axis=-1) * ROUNDING_PER_ENTRY + ROW_TOL
        bad[fix] = ~(dev[fix] <= tol)
    if bad.any():
        at = tuple(int(k) for k in np.argwhere(np.atleast_1d(bad))[0])[:bad.ndim]
        where, el = _row_where(doc, cpt, spaces, at)
        more = int(bad.sum()) - 1
        off = float(dev[at])
        k = int(np.count_nonzero(table[at]))
        why = (f" (off by {off:.2g}: more than rounding its {k} non-zero number"
               f"{'s' if k != 1 else ''} to 6 digits explains, {k * ROUNDING_PER_ENTRY:.2g})"
               if off < 1e-3 else "")
        raise doc.err(f"the distribution of {var} in {what} sums to {float(sums[at]):.12g}, "
                      f"not 1{where}{why}" + (f", and {more} more row{'s' if more > 1 else ''}"
                                              if more else ""), el)
    if fix.any():
        # Only these rows change: one that sums to 1 within ROW_TOL keeps its bits.
        if table.ndim == 1:
            table /= sums
        else:
            table[fix] /= sums[fix][:, None]
        n = int(fix.sum())
        notes.append(f"{n} row{'s' if n > 1 else ''} of the table of {var} in {what} summed "
                     f"to within {float(dev[fix].max()):.2g} of 1 (rounded numbers in the "
                     f"file) and {'were' if n > 1 else 'was'} rescaled to sum to 1")


class _Rows:
    """A table's distributions by their non-zeros: row ``r`` (the parents' values, row-major)
    has ``count[r]`` entries, columns ``cols[ptr[r]:ptr[r+1]]`` (ascending) with ``vals``."""

    def __init__(self, count: np.ndarray, ptr: np.ndarray, cols: np.ndarray,
                 vals: np.ndarray) -> None:
        self.count, self.ptr, self.cols, self.vals = count, ptr, cols, vals
        self.single = bool((count == 1).all())      # a deterministic table: no row grows

    @classmethod
    def of_table(cls, table: np.ndarray) -> _Rows:
        flat = table.reshape(-1, table.shape[-1])
        r, c = np.nonzero(flat)                 # row-major: columns ascending in each row
        vals = flat[r, c]
        # int32: a row has at most its variable's domain (<= MAX_STATES) entries, and a column
        # times its stride stays below S or Z, so no product of them below overflows.
        count = np.bincount(r, minlength=flat.shape[0]).astype(np.int32)
        del r
        ptr = np.zeros(flat.shape[0] + 1, np.int64)
        np.cumsum(count, out=ptr[1:])
        return cls(count, ptr, c.astype(np.int32), vals)

    @classmethod
    def identity(cls, n: int) -> _Rows:
        """Row k is the value k with probability 1 (a fully observable variable), without the
        n x n table."""
        return cls(np.ones(n, np.int32), np.arange(n + 1, dtype=np.int64),
                   np.arange(n, dtype=np.int32), np.ones(n))

    def expand(self, r: np.ndarray) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """For entries in rows ``r``: each entry repeated once per non-zero of its row, in
        order (``rep``, the entry each comes from; None: each once), with that non-zero's
        column and value."""
        if self.single:
            pos = self.ptr[r]
            return None, self.cols[pos], self.vals[pos]
        c = self.count[r]
        n = int(c.sum())
        rep = np.repeat(np.arange(r.size), c)
        pos = np.repeat(self.ptr[r] - (np.cumsum(c) - c), c) + np.arange(n)
        return rep, self.cols[pos], self.vals[pos]


def _strides(shape: tuple[int, ...]) -> list[int]:
    """Row-major strides of a table's parent axes, to number its rows."""
    return [prod(shape[k + 1:]) for k in range(len(shape))]


# -- the model ------------------------------------------------------------------------------------

def parse_pomdpx(text: str | bytes, file: str = "<string>", name: str | None = None) -> Model:
    """Parse a POMDPX document into a validated Model (see the module doc); as bytes, it is
    decoded as its XML declaration says (APPL's files declare ISO-8859-1)."""
    doc = _Doc(text, file)
    root = doc.root
    var_el = root.find("Variable")
    if var_el is None:
        raise doc.err("the model declares no <Variable> section", root)
    spaces: dict[str, _Space] = {}
    svars: list[tuple[str, str, str, bool, _El]] = []   # (sciltl name, prev, curr, fullyObs, el)
    actions: list[_Space] = []
    obsvars: list[_Space] = []

    def declare(nm: str, sp: _Space, el: _El) -> None:
        if not nm:
            raise doc.err(f"a {sp.kind} variable needs a name", el)
        if nm in spaces:
            raise doc.err(f"the variable name {nm!r} is declared twice", el)
        spaces[nm] = sp

    for el in var_el.children:
        if el.tag == "StateVar":
            prev, curr = el.attrib.get("vnamePrev", ""), el.attrib.get("vnameCurr", "")
            fobs = el.attrib.get("fullyObs", "false").strip().lower() == "true"
            vn = _var_name(prev, curr)
            if any(v[0] == vn for v in svars):
                vn = re.sub(r"\W", "_", curr)
            declare(prev, _space(doc, el, "state", prev, "s"), el)
            declare(curr, _space(doc, el, "state", curr, "s"), el)
            spaces[curr].prev = prev
            svars.append((vn, prev, curr, fobs, el))
        elif el.tag == "ActionVar":
            sp = _space(doc, el, "action", el.attrib.get("vname", ""), "a")
            declare(sp.name, sp, el)
            actions.append(sp)
        elif el.tag == "ObsVar":
            sp = _space(doc, el, "observation", el.attrib.get("vname", ""), "o")
            declare(sp.name, sp, el)
            obsvars.append(sp)
        elif el.tag == "RewardVar":
            continue
        else:
            raise doc.err(f"unknown element <{el.tag}> in <Variable>", el)
    if not svars:
        raise doc.err("the model declares no <StateVar>", var_el)
    if len(actions) != 1:
        raise doc.err(f"sciltl reads models with one <ActionVar>; this one has {len(actions)}",
                      actions[1].el if actions else var_el)
    act = actions[0]
    dims = [spaces[v[1]].n for v in svars]
    S = prod(dims)
    full = [v for v in svars if v[3]]
    zdims = [o.n for o in obsvars] + [spaces[v[2]].n for v in full]
    A, Z = act.n, prod(zdims)
    too_big = size_problem(S, A, Z)
    if too_big is not None:
        raise doc.err(f"the model has {too_big}", var_el)
    values = np.indices(dims).reshape(len(dims), -1).T.astype(np.int32)    # (S, V)
    prev_col = {v[1]: j for j, v in enumerate(svars)}
    curr_col = {v[2]: j for j, v in enumerate(svars)}
    notes: list[str] = []

    def tables(section: str, targets: dict[str, int]) -> dict[int, _CPT]:
        sec = root.find(section)
        if sec is None:
            raise doc.err(f"the model has no <{section}>", root)
        out: dict[int, _CPT] = {}
        for cp in sec.all("CondProb"):
            cpt = _table(doc, cp, spaces, f"<{section}>")
            var = cpt.var
            if var not in targets:
                raise doc.err(f"<{section}> gives {var!r}, which it cannot: it gives "
                              f"{', '.join(targets)}", cp.find("Var") or cp)
            if targets[var] in out:
                raise doc.err(f"<{section}> gives {var!r} twice", cp.find("Var") or cp)
            _check_rows(doc, cpt, spaces, f"<{section}>", notes)
            out[targets[var]] = cpt
        missing = [nm for nm, k in targets.items() if k not in out]
        if missing:
            raise doc.err(f"<{section}> gives no table for {', '.join(missing)}", sec)
        return out

    # -- initial belief: P(s) = prod_i P(x_i | parents among the first step's variables) ------
    init = np.ones(S)
    for j, cpt in tables("InitialStateBelief", prev_col).items():   # (small: S entries each)
        for nm in cpt.parents:
            if nm not in prev_col:
                raise doc.err(f"an initial belief can depend only on other state variables' "
                              f"first values, not on {nm!r}", root.find("InitialStateBelief")
                              or root)
        at = tuple(values[:, prev_col[nm]] for nm in cpt.parents) + (values[:, j],)
        init *= cpt.table[at]

    # -- transitions: T(s'|s,a) = prod_j P(x_j' | parents), one variable at a time -------------
    trans = tables("StateTransitionFunction", curr_col)
    t_where = root.find("StateTransitionFunction") or root
    order = _dag_order(doc, trans, curr_col, t_where)
    for nm in (nm for j in trans for nm in trans[j].parents):
        if nm != act.name and nm not in prev_col and nm not in curr_col:
            raise doc.err(f"a transition cannot depend on the observation {nm!r}", t_where)
    # Each table is dropped once its rows' non-zeros are taken (as are these below, before the
    # model is validated): only the model's own arrays stay.
    t_fac = {j: _Factor.of(trans.pop(j)) for j in sorted(trans)}
    vcol = [values[:, j].astype(np.int64) for j in range(len(dims))]
    T_indptr, T_indices, T_probs = _transitions(doc, t_fac, order, act, dims, vcol, prev_col,
                                                curr_col, [v[2] for v in svars], t_where)
    del t_fac

    # -- observations: O(o | a, s') = prod_k P(o_k | a, s'), fully observed variables exactly ----
    # The factors: each ObsVar's table, then each fully observable variable as the identity of
    # its value after the step; an observation is their values, the first one slowest.
    o_where = root.find("ObsFunction") or root
    o_fac: list[_Factor] = []
    if obsvars:
        obs_t = tables("ObsFunction", {o.name: k for k, o in enumerate(obsvars)})
        for k in range(len(obsvars)):
            for nm in obs_t[k].parents:
                if nm != act.name and nm not in curr_col:
                    raise doc.err(f"an observation can depend on the action and the state "
                                  f"reached, not on {nm!r}", o_where)
            o_fac.append(_Factor.of(obs_t.pop(k)))
    for v in full:
        d = spaces[v[2]].n
        o_fac.append(_Factor([v[2]], (d,), _Rows.identity(d)))
    O_indptr, O_indices, O_probs = _observations(doc, o_fac, A, act, zdims, vcol, curr_col,
                                                 o_where)
    del o_fac, vcol

    parts = [[(o.name, o.label(k)) for k in range(o.n)] for o in obsvars]
    parts += [[(v[0], str(x)) for x in spaces[v[2]].values] for v in full]
    if not parts:
        obs_names: tuple[str, ...] = ("none",)
    elif len(parts) == 1 and obsvars:
        obs_names = tuple(obsvars[0].label(k) for k in range(obsvars[0].n))
    else:
        grid = np.indices([len(p) for p in parts]).reshape(len(parts), -1).T
        obs_names = tuple(",".join(f"{parts[i][k][0]}={parts[i][k][1]}"
                                   for i, k in enumerate(row)) for row in grid.tolist())
    discount = None
    d_el = root.find("Discount")
    if d_el is not None:
        if not _NUM.match(d_el.text.strip()):
            raise doc.err(f"<Discount> must be a number, not {d_el.text.strip()[:30]!r}", d_el)
        discount = float(d_el.text)
    model = Model(
        name=name if name is not None else root.attrib.get("id") or Path(file).stem,
        var_names=tuple(v[0] for v in svars),
        domains=tuple(spaces[v[1]].values for v in svars), values=values,
        actions=tuple(act.label(k) for k in range(A)), observations=obs_names,
        T_indptr=T_indptr, T_indices=T_indices, T_probs=T_probs, O_indptr=O_indptr,
        O_indices=O_indices, O_probs=O_probs, init=init,
        meta={"format": "pomdpx", "source": file, "discount": discount, "notes": notes})
    validate_model(model, lambda kind, a, s: None)   # each table's rows were checked above
    return model


@dataclass
class _Factor:
    """One factor of a product (a table's variable given its parents): its parents, their
    domains' sizes (the table's row axes) and the rows' non-zeros."""

    parents: list[str]
    shape: tuple[int, ...]
    rows: _Rows

    @classmethod
    def of(cls, cpt: _CPT) -> _Factor:
        return cls(cpt.parents, cpt.table.shape[:-1], _Rows.of_table(cpt.table))

    def strides(self) -> list[int]:
        return _strides(self.shape)


_CSR = tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]


def _transitions(doc: _Doc, fac: dict[int, _Factor], order: list[int], act: _Space,
                 dims: list[int], vcol: list[np.ndarray], prev_col: dict[str, int],
                 curr_col: dict[str, int], names: list[str], where: _El) -> _CSR:
    """``T(s' | s, a)`` as CSR rows per action: the state variables' factors multiplied in
    ``order`` (a current-step parent before its child), each entry of a row one combination
    of the factors' non-zeros (``_Rows.expand``), so the work and memory follow the
    transitions' non-zeros, never ``S x S``. The entries are counted before each step makes
    them (``entries_problem``)."""
    A, S = act.n, len(vcol[0])
    strides = _strides(tuple(dims))
    T_indices: list[np.ndarray] = []
    T_probs: list[np.ndarray] = []
    T_indptr = np.zeros((A, S + 1), np.int64)
    total = 0
    for a in range(A):
        row = np.arange(S, dtype=np.int64)     # each entry's state s, its successor so far
        succ = np.zeros(S, np.int64)           # (the variables set so far), its probability
        prob = np.ones(S)
        every = True                           # row is still 0..S-1
        for j in order:
            f = fac[j]
            r = np.zeros(row.size, np.int64)
            for nm, st in zip(f.parents, f.strides()):
                if nm == act.name:
                    r += a * st
                elif nm in prev_col:
                    col_s = vcol[prev_col[nm]]
                    r += (col_s if every else col_s[row]) * st
                else:
                    c = curr_col[nm]
                    r += (succ // strides[c]) % dims[c] * st
            problem = entries_problem(total + int(f.rows.count[r].sum()))
            if problem is not None:
                raise doc.err(f"expanding the transitions of {names[j]} (action "
                              f"{act.label(a)}): {problem}", where)
            rep, col, val = f.rows.expand(r)
            if rep is not None:
                row, succ, prob, every = row[rep], succ[rep], prob[rep], False
            # The same products, in the same order, as the dense expansion made.
            succ = succ + col * strides[j]
            prob = prob * val
            if not (prob > 0).all():           # a product that underflows is no entry
                keep = prob > 0
                row, succ, prob, every = row[keep], succ[keep], prob[keep], False
        key = row * S + succ
        if key.size > 1 and not (key[1:] > key[:-1]).all():
            # A current-step parent sets a later variable first: order by successor.
            o = np.argsort(key, kind="stable")
            row, succ, prob = row[o], succ[o], prob[o]
        total += row.size
        np.cumsum(np.bincount(row, minlength=S), out=T_indptr[a, 1:])
        T_indices.append(succ.astype(np.int32))
        T_probs.append(prob)
    return T_indptr, T_indices, T_probs


def _observations(doc: _Doc, fac: list[_Factor], A: int, act: _Space, zdims: list[int],
                  vcol: list[np.ndarray], curr_col: dict[str, int], where: _El) -> _CSR:
    """``O(o | a, s')`` as CSR rows per action: a row's observations are the combinations of
    its factors' non-zeros, made factor by factor (the first slowest), so they come out
    ascending, and nothing is ``S x Z``. Every entry is counted before any is made: a state's
    row has the product of its factors' non-zero counts."""
    S = len(vcol[0])
    zstrides = _strides(tuple(zdims))

    def rows_of(f: _Factor, a: int) -> np.ndarray:
        """The row of the factor's table for (a, s'), for every s'."""
        r = np.zeros(S, np.int64)
        for nm, st in zip(f.parents, f.strides()):
            r += a * st if nm == act.name else vcol[curr_col[nm]] * st
        return r

    total = 0
    for a in range(A):
        n_row = np.ones(S, np.int64)
        for f in fac:
            n_row *= f.rows.count[rows_of(f, a)]
        total += int(n_row.sum())
    problem = entries_problem(total, "the observation table")
    if problem is not None:
        raise doc.err(f"the model has {problem}", where)
    O_indices: list[np.ndarray] = []
    O_probs: list[np.ndarray] = []
    O_indptr = np.zeros((A, S + 1), np.int64)
    for a in range(A):
        row = np.arange(S, dtype=np.int64)
        obs = np.zeros(S, np.int64)
        prob = np.ones(S)
        for k, f in enumerate(fac):
            rep, col, val = f.rows.expand(rows_of(f, a)[row])
            if rep is not None:
                row, obs, prob = row[rep], obs[rep], prob[rep]
            obs = obs + col * zstrides[k]
            prob = prob * val
        if not (prob > 0).all():               # a product that underflows is no entry
            keep = prob > 0
            row, obs, prob = row[keep], obs[keep], prob[keep]
        np.cumsum(np.bincount(row, minlength=S), out=O_indptr[a, 1:])
        O_indices.append(obs.astype(np.int32))
        O_probs.append(prob)
    return O_indptr, O_indices, O_probs


def _dag_order(doc: _Doc, trans: dict[int, _CPT],
               curr_col: dict[str, int], where: _El) -> list[int]:
    """The state variables in an order where a current-step parent comes before its child."""
    done: list[int] = []
    active: set[int] = set()

    def visit(j: int) -> None:
        if j in done:
            return
        if j in active:
            raise doc.err("the current-step variables depend on each other in a cycle", where)
        active.add(j)
        for nm in trans[j].parents:
            if nm in curr_col:
                visit(curr_col[nm])
        active.discard(j)
        done.append(j)
    for j in sorted(trans):
        visit(j)
    return done


def load_pomdpx(path: str | Path) -> Model:
    """Read a ``.pomdpx`` file; the model's name is its ``id`` attribute, else the file's stem."""
    path = Path(path)
    return parse_pomdpx(read_bytes(path, "model file"), str(path))


__all__ = ["load_pomdpx", "parse_pomdpx"]
