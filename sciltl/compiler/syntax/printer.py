"""Print an AST back as .sciltl source, with just the parentheses the grammar needs.

``parse(print_program(p)) == p`` for every program (spans aside); the tests check it on random
trees.
"""
from __future__ import annotations

from sciltl.compiler.syntax import ast as A

# Precedence levels, loosest first, as in grammar/sciltl.lark.
_TOP, _IFF, _IMP, _OR, _AND, _UNTIL, _UNARY, _CMP, _ADD, _MUL, _NEG, _ATOM = range(12)
_BIN = {"<->": _IFF, "->": _IMP, "|": _OR, "&": _AND, "U": _UNTIL, "R": _UNTIL, "W": _UNTIL,
        "+": _ADD, "-": _ADD, "*": _MUL, "/": _MUL, "%": _MUL}


def expr(e: A.Node, ctx: int = _TOP) -> str:
    """An expression, parenthesized if its precedence is looser than ``ctx``."""
    s, level = _expr(e)
    return f"({s})" if level < ctx else s


def _expr(e: A.Node) -> tuple[str, int]:
    if isinstance(e, A.Num):
        return e.text, _ATOM
    if isinstance(e, A.Bool):
        return ("true" if e.value else "false"), _ATOM
    if isinstance(e, A.Name):
        return e.id, _ATOM
    if isinstance(e, A.Primed):
        return e.id + "'", _ATOM
    if isinstance(e, A.Call):
        return f"{e.fn}({', '.join(expr(a) for a in e.args)})", _ATOM
    if isinstance(e, A.Tuple):
        return "(" + ", ".join(expr(a) for a in e.items) + ")", _ATOM
    if isinstance(e, A.BeliefOf):
        return f"b[{expr(e.index)}]", _ATOM
    if isinstance(e, A.ProbOf):
        if e.given is not None:
            return f"P({expr(e.cond)} given {expr(e.given)})", _ATOM
        return f"P({expr(e.cond)})", _ATOM
    if isinstance(e, A.Str):
        return f'"{e.value}"', _ATOM
    if isinstance(e, A.Did):
        idx = f"[{expr(e.index)}]" if e.index is not None else ""
        return f"did({e.action}{idx})", _ATOM
    if isinstance(e, A.ExpectOf):
        return f"E[{expr(e.expr)}]", _ATOM
    if isinstance(e, A.Unary):
        if e.op == "-":
            return "-" + expr(e.arg, _NEG), _NEG
        sep = "" if e.op == "!" else " "
        return e.op + sep + expr(e.arg, _UNARY), _UNARY
    if isinstance(e, A.Bounded):
        bound = f"[{expr(e.bound)}]" if e.op == "X" else f"[<={expr(e.bound)}]"
        return f"{e.op}{bound} " + expr(e.arg, _UNARY), _UNARY
    if isinstance(e, A.BoundedUntil):
        return (f"{expr(e.left, _UNARY)} U[<={expr(e.bound)}] {expr(e.right, _UNTIL)}",
                _UNTIL)
    if isinstance(e, A.Compare):
        parts = [expr(e.operands[0], _ADD)]
        for op, x in zip(e.ops, e.operands[1:]):
            parts += [op, expr(x, _ADD)]
        return " ".join(parts), _CMP
    if isinstance(e, A.Binary):
        level = _BIN[e.op]
        if e.op == "<->":
            lc, rc = _IMP, _IMP
        elif e.op in ("->", "U", "R", "W"):
            lc, rc = level + 1, level
        else:
            lc, rc = level, level + 1
        return f"{expr(e.left, lc)} {e.op} {expr(e.right, rc)}", level
    if isinstance(e, A.IfExpr):
        return f"if {expr(e.cond)} then {expr(e.then)} else {expr(e.orelse)}", _TOP
    if isinstance(e, A.Quant):
        s = f"{e.kind} {e.var}"
        if e.domain is not None:
            s += " in " + _qdomain(e.domain)
        if e.where is not None:
            s += " where " + expr(e.where, _IFF)
        return s + ": " + expr(e.body), _TOP
    raise TypeError(f"not an expression: {type(e).__name__}")


def _qdomain(d: A.Node) -> str:
    if isinstance(d, A.RangeDomain):
        return f"{expr(d.lo, _OR)}..{expr(d.hi, _OR)}"
    if isinstance(d, A.ListDomain):
        return "[" + ", ".join(expr(x) for x in d.items) + "]"
    raise TypeError(f"not a quantifier domain: {type(d).__name__}")


def _choice(c) -> str:
    if isinstance(c, A.UniformChoice):
        items = ", ".join(expr(v, _IFF) + (f" if {expr(cond, _IFF)}" if cond is not None else "")
                          for v, cond in c.items)
        return f"uniform [{items}]" + (f" where {expr(c.where)}" if c.where is not None else "")
    if isinstance(c, A.WeightedChoice):
        return "{" + ", ".join(f"{expr(p, _IFF)}: {expr(v, _IFF)}" for p, v in c.entries) + "}"
    return expr(c)


def _stmt(s: A.Node) -> str:
    if isinstance(s, A.Assign):
        tgt = (s.targets[0] + "'") if len(s.targets) == 1 else \
            "(" + ", ".join(t + "'" for t in s.targets) + ")"
        return f"{tgt} {'~' if s.random else '='} {_choice(s.choice)};"
    if isinstance(s, A.Table):
        if s.kind in ("identity", "uniform"):
            return f"{s.which} = {s.kind};"
        rows = ", ".join("[" + ", ".join(expr(x) for x in r) + "]" for r in s.rows)
        return f"{s.which} = [{rows}];"
    raise TypeError(f"not a statement: {type(s).__name__}")


def _domain(d: A.Node) -> str:
    if isinstance(d, A.EnumDomain):
        return "{" + ", ".join(d.values) + "}"
    if isinstance(d, A.RangeDomain):
        return f"{expr(d.lo, _OR)}..{expr(d.hi, _OR)}"
    raise TypeError(f"not a variable domain: {type(d).__name__}")


def _item(it: A.Node, ind: str) -> list[str]:
    if isinstance(it, A.VarDecl):
        init = f" = {expr(it.init)}" if it.init is not None else ""
        return [f"{ind}var {', '.join(it.names)} : {_domain(it.domain)}{init};"]
    if isinstance(it, A.NamesDecl):
        return [f"{ind}{it.kind} {', '.join(it.names)};"]
    if isinstance(it, A.InitUniform):
        return [f"{ind}init uniform" + (f" where {expr(it.where)}" if it.where else "") + ";"]
    if isinstance(it, A.InitExpr):
        return [f"{ind}init weights {expr(it.weight)}"
                + (f" where {expr(it.where)}" if it.where else "") + ";"]
    if isinstance(it, A.ObsRange):
        return [f"{ind}observations range : {expr(it.lo, _OR)}..{expr(it.hi, _OR)};"]
    if isinstance(it, A.InitWeights):
        return [f"{ind}init {{" + ", ".join(f"{expr(k, _IFF)}: {expr(p, _IFF)}"
                                            for k, p in it.entries)
                + "}"]
    if isinstance(it, A.ActionDecl):
        req = f" requires {expr(it.requires)}" if it.requires is not None else ""
        name = it.name
        if it.family is not None:
            j, lo, hi = it.family
            name += f"[{j} in {expr(lo, _OR)}..{expr(hi, _OR)}]"
        body = " ".join(_stmt(s) for s in it.body)
        return [f"{ind}action {name}{req} {{ {body} }}" if body else
                f"{ind}action {name}{req} {{ }}"]
    if isinstance(it, A.EveryStep):
        return [f"{ind}every step {{"] + [f"{ind}  {_stmt(s)}" for s in it.body] + [f"{ind}}}"]
    if isinstance(it, A.Observe):
        idx = it.after_index or (None,) * len(it.after)
        names = [n if i is None else f"{n}[{expr(i)}]" for n, i in zip(it.after, idx)]
        after = f" after {', '.join(names)}" if it.after else ""
        lines = [f"{ind}observe{after} {{"]
        for c in it.cases:
            head = "otherwise" if c.guard is None else f"when {expr(c.guard)}"
            lines.append(f"{ind}  {head} => {_choice(c.outcome)};")
        return lines + [f"{ind}}}"]
    if isinstance(it, A.Table):
        return [ind + _stmt(it)]
    raise TypeError(f"not a model item: {type(it).__name__}")


def print_program(p: A.Program) -> str:
    """The whole program as source text."""
    out: list[str] = []
    for d in p.decls:
        if isinstance(d, A.ConstDecl):
            out.append(f"const {d.name} = {expr(d.value)};")
        elif isinstance(d, A.DefDecl):
            out.append(f"def {d.name}({', '.join(d.params)}) = {expr(d.body)};")
        elif isinstance(d, A.ModelRef):
            out.append(f'model "{d.path}";')
        elif isinstance(d, A.PredDecl):
            ps = f"({', '.join(d.params)})" if d.params is not None else ""
            out.append(f"pred {d.name}{ps} := {expr(d.body)};")
        elif isinstance(d, A.SpecDecl):
            out.append(f"spec {d.name} := {expr(d.body)};")
        elif isinstance(d, A.PomdpDecl):
            out.append(f"pomdp {d.name}{' reachable' if d.reachable else ''} {{")
            for it in d.items:
                out.extend(_item(it, "  "))
            out.append("}")
        else:
            raise TypeError(f"not a declaration: {type(d).__name__}")
    return "\n".join(out) + "\n"
