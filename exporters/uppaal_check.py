"""An independent format check of an UPPAAL export (XML + .q), from the files alone.

UPPAAL cannot be installed here, so the export is checked against what UPPAAL 4.1/5
demands of a flat XML system, by a reader that shares no code with the printer (it
parses the text back; it never sees the model):

* the XML parses (so every `<`, `&` in an expression was escaped) and is valid for the
  flat-1_2 DTD below (element order: declaration, templates, system, queries; in a
  template name, parameter, declaration, locations, init, transitions); every location
  id is unique and every reference names a location of the same template; label kinds
  are the ones UPPAAL knows for the element;
* the global declaration declares every name once: bounded ints and arrays with their
  initial values in range, clocks, the channel, `const int[lo,hi] T[n] = {...}` tables
  with n values, each inside [lo, hi];
* every identifier in an invariant, guard, select, synchronisation, assignment or query
  is declared (globally, as a template parameter, or by the edge's select; `P.L` names a
  process and a location of its template); nothing is a reserved word;
* every array, clock-array and table read is in range, *proved*: an interval of each
  index from the declared ranges of the variables and parameters, the declared value
  ranges of the tables and the tests that guard the read (`a && b`: b is read only
  where a holds; `c ? x : y`: x only where c holds); no intermediate value leaves
  UPPAAL's 32-bit int;
* invariants are conjunctions of `clock <= e`; urgent-channel edges have no clock in
  their guard; clocks are only reset to 0; the system line instantiates every process
  once, with arguments in the parameters' ranges, and has a priority order (`<`);
* the .q file holds one query per property (`A[]`, `A<>`, `E<>`), each after a comment
  that names it, and the same queries as the XML's `<queries>`.

Run it on files: `python -m exporters.uppaal_check model.xml [model.q]` (needs lxml,
a dev dependency). The tests also read `Decoded` to compare the file with the model.
"""

from __future__ import annotations

import io
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree  # type: ignore[import-untyped]

FLAT_DTD = """
<!ELEMENT nta (imports?, declaration?, template+, instantiation?, system, queries?)>
<!ELEMENT imports (#PCDATA)>
<!ELEMENT declaration (#PCDATA)>
<!ELEMENT template (name, parameter?, declaration?, location*, branchpoint*, init?,
                    transition*)>
<!ELEMENT name (#PCDATA)>
<!ATTLIST name x CDATA #IMPLIED y CDATA #IMPLIED>
<!ELEMENT parameter (#PCDATA)>
<!ATTLIST parameter x CDATA #IMPLIED y CDATA #IMPLIED>
<!ELEMENT location (name?, label*, urgent?, committed?)>
<!ATTLIST location id ID #REQUIRED x CDATA #IMPLIED y CDATA #IMPLIED
                   color CDATA #IMPLIED>
<!ELEMENT branchpoint EMPTY>
<!ATTLIST branchpoint id ID #REQUIRED x CDATA #IMPLIED y CDATA #IMPLIED>
<!ELEMENT init EMPTY>
<!ATTLIST init ref IDREF #REQUIRED>
<!ELEMENT urgent EMPTY>
<!ELEMENT committed EMPTY>
<!ELEMENT transition (source, target, label*, nail*)>
<!ATTLIST transition id ID #IMPLIED x CDATA #IMPLIED y CDATA #IMPLIED
                     color CDATA #IMPLIED>
<!ELEMENT source EMPTY>
<!ATTLIST source ref IDREF #REQUIRED>
<!ELEMENT target EMPTY>
<!ATTLIST target ref IDREF #REQUIRED>
<!ELEMENT label (#PCDATA)>
<!ATTLIST label kind CDATA #REQUIRED x CDATA #IMPLIED y CDATA #IMPLIED>
<!ELEMENT nail EMPTY>
<!ATTLIST nail x CDATA #REQUIRED y CDATA #REQUIRED>
<!ELEMENT instantiation (#PCDATA)>
<!ELEMENT system (#PCDATA)>
<!ELEMENT queries (query*)>
<!ELEMENT query (formula, comment?)>
<!ELEMENT formula (#PCDATA)>
<!ELEMENT comment (#PCDATA)>
"""

LOCATION_LABELS = {"invariant", "comments", "exponentialrate"}
TRANSITION_LABELS = {"select", "guard", "synchronisation", "assignment", "comments",
                     "probability"}
RESERVED = frozenset("""
chan clock double bool int commit const urgent broadcast init process state invariant
location guard sync assign system trans deadlock and or not imply true false for forall
exists while do if else return typedef struct rate before_update after_update meta
priority progress scalar select void default string minE maxE Pr switch case continue
break enum sum
""".split())  # docs.uppaal.org, "Reserved Keywords" (and reserved for future use; `sum`)
INT_MIN, INT_MAX = -(1 << 31), (1 << 31) - 1

Node = tuple[Any, ...]  # ("num", v) | ("id", name) | ("index", base, idx) | ("dot", p, loc) | ...


class CheckError(Exception):
    pass


# -- expressions --------------------------------------------------------------------
_BINARY = {"imply": 1, "||": 3, "&&": 4, "==": 5, "!=": 5, "<": 6, "<=": 6, ">": 6, ">=": 6,
           "+": 7, "-": 7, "*": 8, "/": 8, "%": 8}


_TOKENS = re.compile(r"\d+|[A-Za-z_]\w*|&&|\|\||==|!=|<=|>=|[-+*/%<>!?:()\[\],.=]|\S")
_SINGLE = set("-+*/%<>!?:()[],.=")


def tokens(text: str) -> list[str]:
    out: list[str] = _TOKENS.findall(text)
    bad = {t for t in set(out) if len(t) == 1 and not t.isalnum() and t != "_"
           and t not in _SINGLE}  # each distinct token tested once
    if bad:
        first = next(t for t in out if t in bad)
        raise CheckError(f"cannot read {first!r}")
    return out


class Parser:
    """A precedence-climbing parser for the C-like expressions UPPAAL reads.

    The token list ends in a `None` sentinel, so reading the next token is one index
    (the queries of a 20-robot export are a million tokens; a bounds test and a method
    call per look-ahead were half of the format check).
    """

    def __init__(self, text: str) -> None:
        self.toks: list[str | None] = [*tokens(text), None]
        self.k = 0

    def peek(self) -> str | None:
        return self.toks[self.k]

    def take(self, want: str | None = None) -> str:
        t = self.toks[self.k]
        if t is None or (want is not None and t != want):
            raise CheckError(f"expected {want or 'more'}, found {t!r}")
        self.k += 1
        return t

    def done(self) -> None:
        if self.peek() is not None:
            raise CheckError(f"unexpected {self.peek()!r}")

    def expr(self, level: int = 0) -> Node:
        """Precedence climbing: operators binding at least as tight as `level`."""
        left = self.unary()
        toks = self.toks
        while True:
            t = toks[self.k]
            if t == "?" and level <= 2:  # the conditional binds weaker than ||
                self.k += 1
                then = self.expr(0)
                self.take(":")
                left = ("ite", left, then, self.expr(2))
                continue
            prec = _BINARY.get(t) if t is not None else None
            if prec is None or prec < level:
                return left
            self.k += 1
            left = ("bin", t, left, self.expr(prec + 1))

    def unary(self) -> Node:
        t = self.toks[self.k]
        if t == "!" or t == "-":
            self.k += 1
            return ("un", t, self.unary())
        if t == "(":
            self.k += 1
            e = self.expr(0)
            self.take(")")
            return self.postfix(e)
        if t is not None and t.isdigit():
            self.k += 1
            return ("num", int(t))
        if t is not None and (t[0].isalpha() or t[0] == "_"):
            self.k += 1
            return self.postfix(("id", t))
        raise CheckError(f"expected an expression, found {t!r}")

    def postfix(self, e: Node) -> Node:
        toks = self.toks
        while True:
            t = toks[self.k]
            if t == "[":
                self.k += 1
                idx = self.expr(0)
                self.take("]")
                e = ("index", e, idx)
            elif t == "." and e[0] == "id":
                self.k += 1
                e = ("dot", e[1], self.take())
            else:
                return e


def parse(text: str) -> Node:
    p = Parser(text)
    e = p.expr()
    p.done()
    return e


def split_top(text: str, sep: str = ",") -> list[str]:
    """Split at `sep` outside brackets."""
    out: list[str] = []
    cur: list[str] = []
    depth = 0
    for ch in text:
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        if ch == sep and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return [x.strip() for x in out if x.strip()]


# -- declarations -------------------------------------------------------------------
@dataclass
class Decl:
    kind: str  # int | clock | table | chan
    lo: int = 0
    hi: int = 0
    size: int | None = None  # None: a scalar
    values: tuple[int, ...] = ()


@dataclass
class Edge:
    source: str
    target: str
    labels: dict[str, str]


@dataclass
class TemplateInfo:
    name: str
    params: dict[str, tuple[int, int]]
    locations: dict[str, str]  # id -> name
    invariants: dict[str, str]  # location name -> invariant text
    init: str
    edges: list[Edge]


@dataclass
class Decoded:
    """What the files say, for the tests' comparisons with the model."""

    decls: dict[str, Decl] = field(default_factory=dict)
    templates: dict[str, TemplateInfo] = field(default_factory=dict)
    processes: dict[str, tuple[str, tuple[int, ...]]] = field(default_factory=dict)
    priorities: list[list[str]] = field(default_factory=list)
    queries: list[tuple[str, str]] = field(default_factory=list)  # (comment, formula)
    xml_queries: list[tuple[str, str]] = field(default_factory=list)
    reads_checked: int = 0


_DECL = re.compile(r"^(const\s+)?int\s*\[\s*(-?\d+)\s*,\s*(-?\d+)\s*\]\s+([A-Za-z_]\w*)"
                   r"\s*(?:\[\s*(\d+)\s*\])?\s*(?:=\s*(.*))?$", re.S)


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def parse_declarations(text: str, problems: list[str]) -> dict[str, Decl]:
    out: dict[str, Decl] = {}
    for stmt in _strip_comments(text).split(";"):
        # whitespace normalized in the head only: an initializer can be a million values
        head, eq, init = stmt.partition("=")
        stmt = " ".join(head.split()) + (" = " + init.strip() if eq else "")
        if not stmt:
            continue
        m = _DECL.match(stmt)
        name: str
        if m:
            const, lo, hi, name, size, init = m.groups()
            lo_i, hi_i = int(lo), int(hi)
            values: tuple[int, ...] = ()
            if init is not None:
                text_vals = init.strip()
                if size is not None:
                    if not (text_vals.startswith("{") and text_vals.endswith("}")):
                        problems.append(f"{name}: array initializer is not {{...}}")
                        continue
                    values = tuple(map(int, filter(str.strip, text_vals[1:-1].split(","))))
                else:
                    values = (int(text_vals),)
            n = int(size) if size is not None else None
            if n is not None and values and len(values) != n:
                problems.append(f"{name}: {len(values)} initial values for size {n}")
            if const and not values:
                problems.append(f"{name}: a constant without a value")
            if lo_i > hi_i:
                problems.append(f"{name}: empty range [{lo_i},{hi_i}]")
            bad = [v for v in values if not lo_i <= v <= hi_i] if values and (
                min(values) < lo_i or max(values) > hi_i) else []
            if bad:
                problems.append(f"{name}: values {bad[:3]} outside [{lo_i},{hi_i}]")
            decl = Decl("table" if const else "int", lo_i, hi_i, n, values)
        elif (cm := re.match(r"^clock\s+([A-Za-z_]\w*)\s*(?:\[\s*(\d+)\s*\])?$", stmt)):
            name = cm.group(1)
            decl = Decl("clock", size=int(cm.group(2)) if cm.group(2) else None)
        elif (ch := re.match(r"^(?:urgent\s+)?(?:broadcast\s+)?chan\s+([A-Za-z_]\w*)$", stmt)):
            name = ch.group(1)
            decl = Decl("chan")
        else:
            problems.append(f"declaration not understood: {stmt[:60]!r}")
            continue
        if name in out:
            problems.append(f"{name} declared twice")
        if name in RESERVED:
            problems.append(f"{name} is a reserved word")
        out[name] = decl
    return out


# -- the range proof ----------------------------------------------------------------
Interval = tuple[int, int]


class Scope:
    """Names visible in one label and their ranges, with the facts guards established."""

    def __init__(self, decls: dict[str, Decl], locals_: dict[str, Interval],
                 processes: dict[str, set[str]] | None, where: str,
                 problems: list[str], counter: list[int]) -> None:
        self.decls = decls
        self.locals = locals_
        self.processes = processes or {}
        self.where = where
        self.problems = problems
        self.counter = counter

    def err(self, msg: str) -> None:
        self.problems.append(f"{self.where}: {msg}")

    def check(self, e: Node, facts: dict[Node, Interval] | None = None) -> Interval | None:
        """Check names and reads in e; return its interval (None: a clock or unknown)."""
        facts = facts or {}
        out = self._check(e, facts)
        if out is not None and facts and e in facts:  # (hashing e walks its whole tree)
            f = facts[e]
            out = (max(out[0], f[0]), min(out[1], f[1]))
        if out is not None and (out[0] < INT_MIN or out[1] > INT_MAX):
            self.err(f"a value may leave the 32-bit int range: {out}")
        return out

    def _check(self, e: Node, facts: dict[Node, Interval]) -> Interval | None:
        kind = e[0]
        if kind == "num":
            return (e[1], e[1])
        if kind == "id":
            name = e[1]
            if name in self.locals:
                return self.locals[name]
            d = self.decls.get(name)
            if d is None:
                self.err(f"{name} is not declared")
                return None
            if d.size is not None:
                self.err(f"array {name} used without an index")
            if d.kind == "int":
                return (d.lo, d.hi)
            if d.kind == "table":
                return (d.lo, d.hi)
            return None
        if kind == "index":
            base = e[1]
            if base[0] != "id":
                self.err("an index applied to an expression")
                return None
            name = base[1]
            d = self.decls.get(name)
            idx = self.check(e[2], facts)
            if d is None:
                self.err(f"{name} is not declared")
                return None
            if d.size is None:
                self.err(f"{name} is not an array")
                return None
            self.counter[0] += 1
            if idx is None or idx[0] < 0 or idx[1] >= d.size:
                self.err(f"read {name}[...] not proved in range 0..{d.size - 1}: index in {idx}")
            if d.kind == "table" and idx is not None and idx[0] == idx[1] and \
                    0 <= idx[0] < d.size and d.values:
                v = d.values[idx[0]]
                return (v, v)
            return (d.lo, d.hi) if d.kind in ("int", "table") else None
        if kind == "dot":
            proc, loc = e[1], e[2]
            if proc not in self.processes:
                self.err(f"{proc} is not a process")
            elif loc not in self.processes[proc]:
                self.err(f"{proc} has no location {loc}")
            return (0, 1)
        if kind == "un":
            x = self.check(e[2], facts)
            if e[1] == "!":
                return (0, 1)
            return None if x is None else (-x[1], -x[0])
        if kind == "ite":
            self.check(e[1], facts)
            a = self.check(e[2], _with(facts, _facts(e[1], self)))
            b = self.check(e[3], facts)
            if a is None or b is None:
                return None
            return (min(a[0], b[0]), max(a[1], b[1]))
        op, left, right = e[1], e[2], e[3]
        if op in ("&&", "imply"):
            self.check(left, facts)
            self.check(right, _with(facts, _facts(left, self)) if op == "&&" else facts)
            return (0, 1)
        a = self.check(left, facts)
        b = self.check(right, facts)
        if op in ("||", "==", "!=", "<", "<=", ">", ">="):
            return (0, 1)
        if a is None or b is None:
            return None
        if op == "+":
            return (a[0] + b[0], a[1] + b[1])
        if op == "-":
            return (a[0] - b[1], a[1] - b[0])
        if op == "*":
            ends = [x * y for x in a for y in b]
            return (min(ends), max(ends))
        if op in ("/", "%"):
            if b[0] <= 0 <= b[1]:
                self.err("a division by a value that may be 0")
                return None
            if b[0] < 0:
                return None
            if op == "%":  # C: the sign of the dividend, |remainder| < divisor
                top = max(0, min(a[1], b[1] - 1))
                return (0, top) if a[0] >= 0 else (-(b[1] - 1), top)
            if a[0] < 0:
                return None
            return (a[0] // b[1], a[1] // b[0])
        self.err(f"operator {op} not expected")
        return None

    def clocks_in(self, e: Node) -> bool:
        if e[0] == "id":
            d = self.decls.get(e[1])
            return d is not None and d.kind == "clock"
        if e[0] == "index":
            return self.clocks_in(e[1]) or self.clocks_in(e[2])
        return any(self.clocks_in(x) for x in e[1:] if isinstance(x, tuple))


def _clock_side(e: Node, scope: Scope) -> bool:
    """A clock (`x`, `x[k]`) or the difference of two clocks."""
    def clock(x: Node) -> bool:
        base = x if x[0] == "id" else x[1] if x[0] == "index" else None
        return base is not None and base[0] == "id" and \
            scope.decls.get(base[1], Decl("?")).kind == "clock"

    return clock(e) or (e[0] == "bin" and e[1] == "-" and clock(e[2]) and clock(e[3]))


def _with(facts: dict[Node, Interval], extra: dict[Node, Interval]) -> dict[Node, Interval]:
    out = dict(facts)
    for k, (lo, hi) in extra.items():
        if k in out:
            lo, hi = max(lo, out[k][0]), min(hi, out[k][1])
        out[k] = (lo, hi)
    return out


_FLIP = {"<=": ">=", "<": ">", ">=": "<=", ">": "<", "==": "=="}


def _conj(e: Node) -> list[Node]:
    if e[0] == "bin" and e[1] == "&&":
        return _conj(e[2]) + _conj(e[3])
    return [e]


def _facts(cond: Node, scope: Scope) -> dict[Node, Interval]:
    """What a true cond says: `X op c` with c a constant (after unary minus)."""
    out: dict[Node, Interval] = {}
    big = 1 << 62
    for c in _conj(cond):
        if not (c[0] == "bin" and c[1] in _FLIP):
            continue
        for x, k, op in ((c[2], c[3], c[1]), (c[3], c[2], _FLIP[c[1]])):
            v = _constant(k)
            if v is None or _constant(x) is not None:
                continue
            lo, hi = {"<=": (-big, v), "<": (-big, v - 1), ">=": (v, big),
                      ">": (v + 1, big), "==": (v, v)}[op]
            if x in out:
                lo, hi = max(lo, out[x][0]), min(hi, out[x][1])
            out[x] = (lo, hi)
    return out


def _constant(e: Node) -> int | None:
    if e[0] == "num":
        return int(e[1])
    if e[0] == "un" and e[1] == "-":
        v = _constant(e[2])
        return None if v is None else -v
    return None


# -- the whole file -----------------------------------------------------------------
def check_text(xml: str, queries: str | None = None) -> tuple[list[str], Decoded]:
    """Every problem found (empty: the export passes) and what the files declare."""
    problems: list[str] = []
    out = Decoded()
    try:
        root = etree.fromstring(xml.encode("utf-8"))
    except etree.XMLSyntaxError as e:
        return [f"XML does not parse: {e}"], out
    dtd = etree.DTD(io.StringIO(FLAT_DTD))
    if not dtd.validate(root):
        problems += [f"DTD: {err.message} (line {err.line})" for err in dtd.error_log]
    if "flat-1_2.dtd" not in xml[:400] or "<!DOCTYPE nta" not in xml[:400]:
        problems.append("no UPPAAL flat-1_2 DOCTYPE")
    glob = root.find("declaration")
    out.decls = parse_declarations(glob.text or "" if glob is not None else "", problems)
    counter = [0]
    for t in root.findall("template"):
        _template(t, out, problems, counter)
    system = root.find("system")
    _system(system.text or "" if system is not None else "", out, problems)
    procs = {p: set(out.templates[t].locations.values()) for p, (t, _) in out.processes.items()
             if t in out.templates}
    for q in root.findall("queries/query"):
        out.xml_queries.append((q.findtext("comment") or "", q.findtext("formula") or ""))
    if queries is not None:
        out.queries = parse_query_file(queries, problems)
        if [f for _, f in out.queries] != [f for _, f in out.xml_queries]:
            problems.append("the .q file and the XML's <queries> differ")
    for comment, formula in out.queries or out.xml_queries:
        name = comment.split(":")[0].strip() or "?"
        m = re.match(r"^\s*(A\[\]|A<>|E<>|E\[\])\s*(.*)$", formula, re.S)
        if m is None:
            problems.append(f"query {name}: not A[]/A<>/E<>/E[]: {formula[:40]!r}")
            continue
        scope = Scope(out.decls, {}, procs, f"query {name}", problems, counter)
        try:
            scope.check(parse(m.group(2)))
        except CheckError as e:
            problems.append(f"query {name}: {e}")
    out.reads_checked = counter[0]
    return problems, out


def parse_query_file(text: str, problems: list[str]) -> list[tuple[str, str]]:
    """(comment, query) pairs: each query line after the /* ... */ comment naming it."""
    out: list[tuple[str, str]] = []
    comment: str | None = None
    for block in re.split(r"(/\*.*?\*/)", text, flags=re.S):
        if block.startswith("/*"):
            comment = block[2:-2].strip()
            continue
        for line in block.splitlines():
            line = line.strip()
            if not line or line.startswith("//"):
                continue
            if comment is None:
                problems.append(f".q: a query without a comment naming it: {line[:40]!r}")
            out.append((comment or "", line))
            comment = None
    return out


def _template(t: etree._Element, out: Decoded, problems: list[str],
              counter: list[int]) -> None:
    name = t.findtext("name") or "?"
    params: dict[str, Interval] = {}
    for p in split_top(t.findtext("parameter") or ""):
        m = re.match(r"^const\s+int\s*\[\s*(-?\d+)\s*,\s*(-?\d+)\s*\]\s+([A-Za-z_]\w*)$", p)
        if m is None:
            problems.append(f"template {name}: parameter not understood: {p!r}")
            continue
        params[m.group(3)] = (int(m.group(1)), int(m.group(2)))
    locs: dict[str, str] = {}
    invariants: dict[str, str] = {}
    for loc in t.findall("location"):
        lname = loc.findtext("name") or ""
        locs[loc.get("id")] = lname
        if lname in locs.values() and list(locs.values()).count(lname) > 1:
            problems.append(f"template {name}: location {lname} twice")
        for lab in loc.findall("label"):
            kind = lab.get("kind")
            if kind not in LOCATION_LABELS:
                problems.append(f"{name}.{lname}: label kind {kind} not for a location")
            if kind == "invariant":
                invariants[lname] = lab.text or ""
                scope = Scope(out.decls, params, None, f"{name}.{lname} invariant", problems,
                              counter)
                try:
                    inv = parse(lab.text or "")
                    scope.check(inv)
                    for c in _conj(inv):
                        if not (c[0] == "bin" and c[1] in ("<=", "<")
                                and scope.clocks_in(c[2]) and not scope.clocks_in(c[3])):
                            scope.err("an invariant is not a conjunction of clock <= e")
                except CheckError as e:
                    scope.err(str(e))
    init = t.find("init")
    init_ref = init.get("ref") if init is not None else None
    if init_ref not in locs:
        problems.append(f"template {name}: init does not name one of its locations")
    edges: list[Edge] = []
    for k, tr in enumerate(t.findall("transition")):
        src, dst = tr.find("source").get("ref"), tr.find("target").get("ref")
        if src not in locs or dst not in locs:
            problems.append(f"template {name} transition {k}: source/target not in template")
        labels = {lab.get("kind"): lab.text or "" for lab in tr.findall("label")}
        edges.append(Edge(locs.get(src, "?"), locs.get(dst, "?"), labels))
        _transition(name, k, labels, params, out.decls, problems, counter)
    out.templates[name] = TemplateInfo(name, params, locs, invariants,
                                       locs.get(init_ref or "", "?"), edges)


def _transition(template: str, k: int, labels: dict[str, str],
                params: dict[str, Interval], decls: dict[str, Decl], problems: list[str],
                counter: list[int]) -> None:
    where = f"{template} transition {k} ({labels.get('comments', '')})"
    for kind in labels:
        if kind not in TRANSITION_LABELS:
            problems.append(f"{where}: label kind {kind} not for a transition")
    scope_vars = dict(params)
    for s in split_top(labels.get("select", "")):
        m = re.match(r"^([A-Za-z_]\w*)\s*:\s*int\s*\[\s*(-?\d+)\s*,\s*(-?\d+)\s*\]$", s)
        if m is None:
            problems.append(f"{where}: select not understood: {s!r}")
            continue
        if m.group(1) in decls or m.group(1) in RESERVED:
            problems.append(f"{where}: select {m.group(1)} shadows a declaration")
        scope_vars[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    guard_scope = Scope(decls, dict(params), None, where + " guard", problems, counter)
    scope = Scope(decls, scope_vars, None, where, problems, counter)
    guard = None
    try:
        if "guard" in labels:
            guard = parse(labels["guard"])
            guard_scope.check(guard)
            for c in _conj(guard):  # UPPAAL: clocks only in conjuncts `x ~ e`, `x - y ~ e`
                if guard_scope.clocks_in(c) and not (
                        c[0] == "bin" and c[1] in _FLIP and _clock_side(c[2], guard_scope)
                        and not guard_scope.clocks_in(c[3])):
                    guard_scope.err("a clock outside a conjunct x ~ e or x - y ~ e")
        for a in split_top(labels.get("assignment", "")):
            target, _, value = a.partition("=")
            t_node = parse(target.strip())
            v_node = parse(value.strip())
            scope.check(t_node)
            scope.check(v_node)
            base = t_node[1] if t_node[0] == "id" else t_node[1][1]
            d = decls.get(base)
            if d is None or d.kind not in ("int", "clock"):
                scope.err(f"assignment to {base}, not a variable or clock")
            elif d.kind == "clock" and v_node != ("num", 0):
                scope.err(f"clock {base} set to something other than 0")
    except CheckError as e:
        scope.err(str(e))
    sync = labels.get("synchronisation")
    if sync is not None:
        m = re.match(r"^([A-Za-z_]\w*)\s*!$", sync.strip())
        if m is None or decls.get(m.group(1), Decl("?")).kind != "chan":
            scope.err(f"synchronisation {sync!r} is not a declared channel")
        elif guard is not None and guard_scope.clocks_in(guard):
            scope.err("a clock guard on an urgent-channel edge")


def _system(text: str, out: Decoded, problems: list[str]) -> None:
    body = _strip_comments(text)
    for stmt in body.split(";"):
        stmt = " ".join(stmt.split())
        if not stmt:
            continue
        m = re.match(r"^([A-Za-z_]\w*)\s*=\s*([A-Za-z_]\w*)\s*\((.*)\)$", stmt)
        if m:
            name, template, args = m.groups()
            values = tuple(int(x) for x in split_top(args))
            out.processes[name] = (template, values)
            info = out.templates.get(template)
            if info is None:
                problems.append(f"system: {name} instantiates unknown template {template}")
                continue
            if len(values) != len(info.params):
                problems.append(f"system: {name} has {len(values)} arguments for "
                                f"{len(info.params)} parameters")
            for v, (lo, hi) in zip(values, info.params.values(), strict=False):
                if not lo <= v <= hi:
                    problems.append(f"system: {name} argument {v} outside [{lo},{hi}]")
            continue
        if stmt.startswith("system "):
            out.priorities = [split_top(g) for g in stmt[len("system "):].split("<")]
            continue
        problems.append(f"system: statement not understood: {stmt[:60]!r}")
    listed = [p for g in out.priorities for p in g]
    if not listed:
        problems.append("system: no system line")
    if sorted(listed) != sorted(out.processes):
        problems.append("system: the system line does not list every process exactly once")
    if len(out.priorities) < 2:
        problems.append("system: no priority order (`<`) in the system line")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not 1 <= len(args) <= 2:
        print("usage: python -m exporters.uppaal_check model.xml [model.q]", file=sys.stderr)
        return 2
    texts: list[str] = []
    for name in args:
        try:
            texts.append(Path(name).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as e:
            print(f"uppaal_check: error: {name}: cannot read: "
                  f"{getattr(e, 'strerror', None) or e}", file=sys.stderr)
            return 2
    xml, q = texts[0], (texts[1] if len(texts) > 1 else None)
    problems, decoded = check_text(xml, q)
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} problems")
        return 1
    print(f"no problems: {len(decoded.templates)} templates, {len(decoded.processes)} "
          f"processes, {len(decoded.queries or decoded.xml_queries)} queries, "
          f"{decoded.reads_checked} index reads proved in range")
    return 0


if __name__ == "__main__":
    sys.exit(main())
