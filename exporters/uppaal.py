"""The model network as an UPPAAL 4.1/5 flat XML system and a query file (DESIGN §8).

Everything printed comes from the `Model`: the network (variables, clocks, constant
tables, templates with their locations, invariants, edges, selects, guards, updates,
urgency and priorities) and its properties. Nothing here knows a robot, a role or a
scenario; a different network prints the same way.

How the network's semantics (tamodel.model.network) reads in UPPAAL:

* **Eager edges.** An urgent edge (its guard reads no clock) synchronises on the
  urgent broadcast channel `eager` that nobody receives: it may fire alone, and while it
  is enabled time cannot pass (UPPAAL forbids clock guards on urgent channels, which is
  what the model's `urgent` flag already guarantees). A timed edge `x == e` sits on a
  location with invariant `x <= e`, so it fires exactly when due, as in the model.
* **Priorities.** `system A, B < C, D < ...;` from the templates' priorities: a process
  of higher priority fires first within an instant (arrival > scan > decision); equal
  priorities interleave freely in UPPAAL, which the builder guarantees commute.
* **Selects** print as `name : int[lo,hi]`; updates in order, comma separated.
* **Table and array reads.** Every read at a non-constant index is proved in range from
  the declared ranges of the variables it reads, the tables' values, the template
  parameter's and selects' ranges, and the tests that guard it (`&&` and `?:` evaluate
  left to right, so `x >= -2 && T[x + 2]` proves the read). A read that cannot be proved
  so (the model guarantees it only on reachable states, e.g. a route index that stays
  below the route's length) prints as `T[(I % n + n) % n]`: the same entry wherever I is
  in range — on every state where the interpreter evaluates the read, since it raises a
  model error on any out-of-range read — and provably in range everywhere, so UPPAAL
  never stops with an index error. (A guard `0 <= I && I < n ? T[I] : 0` would print I
  three times, and nested reads 3^depth times: 1.9 MB formulas for warehouse-20.)
  `UppaalExport.protected` counts them.
* **Window atoms** (DESIGN §7) are the state predicate `lo - 1 < x < hi + 1` (the
  integer window, exact because every reset is at an integer ms); two crossing robots'
  window is the diagonal constraint `lo <= x_a - x_b <= hi`.

Properties (one query each, in `.q` and in the XML's `<queries>`; DESIGN-NOTES "UPPAAL
export" gives the argument for each): bad states (no_collision, no_stuck,
in_free_space) as `A[] !(bad)`; all_reach as the bounded response `A[] (now > H imply
goals)` on the clock no edge resets; no_livelock as `A<> (quiescent || goals)`, where
`quiescent` — no edge can fire again — is read off the network (every process in a
location without an invariant, no urgent edge enabled).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields
from xml.sax.saxutils import escape, quoteattr

from exporters.c_syntax import CSyntax
from exporters.uppaal_tables import Rewrite, TablePlan, plan_tables
from tamodel.model.expr import (
    COMPARE,
    TRUE,
    And,
    BinOp,
    Clock,
    Const,
    Expr,
    InLoc,
    Ite,
    Or,
    Param,
    Sel,
    Table,
    Var,
    Window,
    neg,
    substituter,
)
from tamodel.model.intervals import Interval, IntervalWalker
from tamodel.model.model import BadState, Deadline, Model, NoCollision, NoCycle, Property
from tamodel.model.network import ConstTable, Edge, Network, Template

DOCTYPE = ("<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.1//EN' "
           "'http://www.it.uu.se/research/group/darts/uppaal/flat-1_2.dtd'>")
CHANNEL = "eager"
VALUES_PER_LINE = 24

# UPPAAL's reserved keywords (docs.uppaal.org, "Reserved Keywords", with those reserved
# for future use, and `sum` of the expression grammar): a model name must not be one
KEYWORDS = frozenset("""
chan clock double bool int commit const urgent broadcast init process state invariant
location guard sync assign system trans deadlock and or not imply true false for forall
exists while do if else return typedef struct rate before_update after_update meta
priority progress scalar select void default string minE maxE Pr switch case continue
break enum sum
""".split())


Facts = dict[int, Interval]  # by _Canon number: structurally equal nodes share one


_FIELDS: dict[type, tuple[str, ...]] = {}  # an expression class's field names, in order


class _Canon:
    """A number per structurally distinct expression (hash-consing, one per export).

    The facts are looked up for every node a printer reads, by structure (the guard's
    `x >= -2` and the read's `x + 2` are different objects); hashing an expression tree
    hashes its whole subtree, every time, and was a third of an export. Numbered here
    bottom-up, by node identity, a node costs one small tuple once.
    """

    def __init__(self) -> None:
        self.by_id: dict[int, tuple[Expr, int]] = {}
        self.by_shape: dict[tuple[object, ...], int] = {}

    def of(self, e: Expr) -> int:
        hit = self.by_id.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        names = _FIELDS.get(type(e))
        if names is None:
            names = _FIELDS[type(e)] = tuple(f.name for f in fields(e))  # type: ignore[arg-type]
        shape = (type(e), *(self.of(x) if isinstance(x, Expr) else x
                            for x in (getattr(e, f) for f in names)))
        n = self.by_shape.setdefault(shape, len(self.by_shape))
        self.by_id[id(e)] = (e, n)  # keeps e alive, so its id is never reused
        return n


class _Ranges(IntervalWalker):
    """The values an integer expression can take, from declared ranges and known facts.

    `facts` holds what the tests guarding the expression established (`x >= -2` ...);
    a sub-expression with a fact takes the meet of the fact and its own interval.
    """

    def __init__(self, vars_: dict[str, Interval], tables: dict[str, ConstTable],
                 table_ranges: dict[str, Interval], params: dict[str, Interval],
                 sels: dict[str, Interval], facts: Facts, canon: _Canon) -> None:
        self.vars = vars_
        self.tables = tables
        self.params = params
        self.sels = sels
        self.facts = facts
        self.canon = canon
        # value ranges computed once per export (min/max of a million values on every
        # read was most of an export's time)
        self.table_ranges = table_ranges
        # results by node identity: one walker serves one set of facts, and the printer
        # asks for the range of the same index (and of its sub-expressions) many times
        self.memo: dict[int, tuple[Expr, Interval | None]] = {}

    def walk(self, e: Expr) -> Interval | None:
        hit = self.memo.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = super().walk(e)
        if self.facts:
            fact = self.facts.get(self.canon.of(e))
            if fact is not None:
                out = fact if out is None else out.meet(fact)
        self.memo[id(e)] = (e, out)  # keeps e alive, so its id is never reused
        return out

    def var(self, e: Var) -> Interval | None:
        return self.vars.get(e.name)

    def table(self, e: Table) -> Interval | None:
        t = self.tables.get(e.name)
        if t is None:
            return None
        if isinstance(e.index, Const) and 0 <= e.index.value < len(t.values):
            v = t.values[e.index.value]
            return Interval(v, v)
        return self.table_ranges[e.name]

    def param(self, e: Param) -> Interval | None:
        return self.params.get(e.name)

    def sel(self, e: Sel) -> Interval | None:
        return self.sels.get(e.name)



def _conjuncts(e: Expr) -> list[Expr]:
    if isinstance(e, BinOp) and e.op == "&&":
        return _conjuncts(e.a) + _conjuncts(e.b)
    return [e]


def _facts(cond: Expr, ranges: _Ranges) -> Facts:
    """What a true `cond` says of its sub-expressions: `X op c` with c a known constant."""
    out: Facts = {}
    big = 1 << 62
    for c in _conjuncts(cond):
        if not (isinstance(c, BinOp) and c.op in COMPARE and c.op != "!="):
            continue
        for x, k, op in ((c.a, c.b, c.op), (c.b, c.a, _FLIP[c.op])):
            r = ranges.walk(k)
            if r is None or r.lo != r.hi or isinstance(x, Const):
                continue
            v = r.lo
            lo, hi = {"<=": (-big, v), "<": (-big, v - 1), ">=": (v, big), ">": (v + 1, big),
                      "==": (v, v)}[op]
            new = Interval(lo, hi)
            key = ranges.canon.of(x)
            out[key] = out[key].meet(new) if key in out else new
    return out


_FLIP = {"<=": ">=", "<": ">", ">=": "<=", ">": "<", "==": "=="}


class _PrintContext:
    """A printer's memos for one set of facts (see UppaalPrinter.__init__)."""

    def __init__(self, ranges: _Ranges) -> None:
        self.ranges = ranges
        self.text: dict[int, tuple[Expr, str, int, int]] = {}
        self.facts: dict[int, tuple[Expr, Facts]] = {}


class UppaalPrinter(CSyntax):
    """The model's expressions in UPPAAL syntax, with every index read proved or guarded."""

    def __init__(self, vars_: dict[str, Interval], tables: dict[str, ConstTable],
                 table_ranges: dict[str, Interval], sizes: dict[str, int],
                 rewrites: dict[str, Rewrite],
                 params: dict[str, Interval] | None = None,
                 sels: dict[str, Interval] | None = None,
                 canon: _Canon | None = None) -> None:
        self.vars = vars_
        self.tables = tables
        self.table_ranges = table_ranges
        self.sizes = sizes  # arrays and tables: element count (scalars absent)
        self.rewrites = rewrites
        self.params = params or {}
        self.sels = sels or {}
        self.facts: Facts = {}
        self.canon = canon or _Canon()
        self.protected = 0
        self.proved = 0
        # What one set of facts decides, by node identity: the range walker, each node's
        # text (with the read counts it added) and each condition's facts. A printed
        # subtree is a function of the node and the facts alone, and the properties
        # share subtrees widely (no_livelock's `&&` chains over every process), so each is
        # printed once per set of facts instead of once per occurrence.
        self._context = _PrintContext(self._new_ranges())

    def _new_ranges(self) -> _Ranges:
        return _Ranges(self.vars, self.tables, self.table_ranges, self.params, self.sels,
                       self.facts, self.canon)

    def ranges(self) -> _Ranges:
        return self._context.ranges

    def walk(self, e: Expr) -> str:
        memo = self._context.text
        hit = memo.get(id(e))
        if hit is not None and hit[0] is e:
            self.proved += hit[2]
            self.protected += hit[3]
            return hit[1]
        proved, protected = self.proved, self.protected
        out = super().walk(e)
        memo[id(e)] = (e, out, self.proved - proved, self.protected - protected)
        return out

    def facts_of(self, cond: Expr) -> Facts:
        """_facts(cond) under the current facts; a `&&` chain from its two sides (the
        same dict: conjuncts in order, each fact the meet of all on its node)."""
        memo = self._context.facts
        hit = memo.get(id(cond))
        if hit is not None and hit[0] is cond:
            return hit[1]
        if isinstance(cond, BinOp) and cond.op == "&&":
            out = dict(self.facts_of(cond.a))
            for k, v in self.facts_of(cond.b).items():
                out[k] = out[k].meet(v) if k in out else v
        else:
            out = _facts(cond, self.ranges())
        memo[id(cond)] = (cond, out)
        return out

    def under(self, cond: Expr, e: Expr) -> str:
        """Print e where cond is known to hold."""
        extra = self.facts_of(cond)
        if not extra:
            return self.walk(e)
        saved, saved_context = self.facts, self._context
        merged = dict(saved)
        for k, v in extra.items():
            merged[k] = merged[k].meet(v) if k in merged else v
        self.facts = merged
        self._context = _PrintContext(self._new_ranges())
        try:
            return self.walk(e)
        finally:
            self.facts, self._context = saved, saved_context

    def proves(self, index: Expr, size: int) -> bool:
        r = self.ranges().walk(index)
        return r is not None and 0 <= r.lo and r.hi < size

    def indexed(self, base: str, index: Expr, size: int) -> str:
        """`base[index]`, the index wrapped into range when it is not proved in range."""
        if self.proves(index, size):
            self.proved += 1
            return f"{base}[{self.walk(index)}]"
        self.protected += 1
        return f"{base}[{self.walk(_wrap(index, size))}]"

    def name(self, base: str, index: Expr | None) -> str:
        raise AssertionError("UppaalPrinter prints names through var/clock/table")

    def var(self, e: Var) -> str:
        if e.index is None:
            return e.name
        return self.indexed(e.name, e.index, self.sizes[e.name])

    def target(self, e: Var | Clock) -> str:
        """An assignment target: its index must be proved (a target cannot be wrapped)."""
        if e.index is None:
            return e.name
        if not self.proves(e.index, self.sizes[e.name]):
            raise ValueError(f"cannot prove the index of assignment target {e.name} in range")
        self.proved += 1
        return f"{e.name}[{self.walk(e.index)}]"

    def clock(self, e: Clock) -> str:
        if e.index is None:
            return e.name
        return self.indexed(e.name, e.index, self.sizes[e.name])

    def table(self, e: Table) -> str:
        rw = self.rewrites.get(e.name)
        if rw is None:
            return self.indexed(e.name, e.index, self.sizes[e.name])
        # a hull read: the exact table's index, in range, split into its digits
        index = e.index
        if not self.proves(index, self.sizes[e.name]):
            self.protected += 1
            index = _wrap(index, self.sizes[e.name])
        new = _hull_index(rw, index)
        return self.indexed(rw.new_name, new, self.sizes[rw.new_name])

    def binop(self, e: BinOp) -> str:
        if e.op == "&&":
            return f"({self.walk(e.a)} && {self.under(e.a, e.b)})"
        return super().binop(e)

    def ite(self, e: Ite) -> str:
        return f"({self.walk(e.cond)} ? {self.under(e.cond, e.then)} : {self.walk(e.other)})"

    def inloc(self, e: InLoc) -> str:
        return f"{e.process}.{e.location}"

    def window(self, e: Window) -> str:
        x = self.walk(e.clock)
        return f"({x} > ({self.walk(e.lo)} - 1) && {x} < ({self.walk(e.hi)} + 1))"



def _wrap(index: Expr, size: int) -> Expr:
    """`(I % n + n) % n`: I itself wherever 0 <= I < n, and provably in range elsewhere."""
    return ((index % size) + size) % size


def _hull_index(rw: Rewrite, index: Expr) -> Expr:
    """The hull table's index from the exact table's index I (see uppaal_tables)."""
    k, g, gc = rw.stride, rw.geometries, rw.classes
    off = index % k
    if rw.pair:
        ga = Table("GCLASS", index // (g * k))
        gb = Table("GCLASS", (index // k) % g)
        return (ga * gc + gb) * k + off
    return Table("GCLASS", index // k) * k + off


@dataclass
class UppaalExport:
    xml: str
    queries: str
    plan: TablePlan
    processes: int
    priority_line: str
    protected: int
    proved: int
    table_bytes: int  # bytes of the tables' declarations
    table_entries: int
    notes: list[str] = field(default_factory=list)


class _Context:
    """What every printer of one export shares, and the read counts over all of them."""

    def __init__(self, model: Model, plan: TablePlan) -> None:
        net = model.network
        self.vars = {v.name: Interval(v.lo, v.hi) for v in net.variables}
        self.tables = {t.name: t for t in plan.tables}
        self.sizes: dict[str, int] = {v.name: v.size for v in net.variables
                                      if v.is_array or v.size > 1}
        self.sizes.update({c.name: c.size for c in net.clocks if c.is_array or c.size > 1})
        self.sizes.update({t.name: len(t.values) for t in plan.tables})
        for name in plan.rewrites:  # the exact tables the hull stands for: sizes only
            self.sizes[name] = len(net.table(name).values)
            self.tables.setdefault(name, net.table(name))
        self.rewrites = plan.rewrites
        self.table_ranges = {name: Interval(*t.value_range()) for name, t in self.tables.items()}
        self.protected = 0
        self.proved = 0
        self.canon = _Canon()  # shared by every printer of the export

    def printer(self, params: dict[str, Interval] | None = None,
                sels: dict[str, Interval] | None = None) -> UppaalPrinter:
        return UppaalPrinter(self.vars, self.tables, self.table_ranges, self.sizes,
                             self.rewrites, params, sels, self.canon)

    def done(self, p: UppaalPrinter) -> None:
        self.protected += p.protected
        self.proved += p.proved

    def text(self, e: Expr) -> str:
        p = self.printer()
        out = p.walk(e)
        self.done(p)
        return out


def export_uppaal(model: Model, tables: str = "auto") -> UppaalExport:
    """Print `model` as UPPAAL XML and queries. `tables`: exact | hull | auto."""
    net = model.network
    plan = plan_tables(model, tables, model.source)
    names = _check_names(net, plan.tables)
    ctx = _Context(model, plan)
    chan = CHANNEL
    while chan in names:
        chan += "_"
    header = _header(model, plan)
    decl, table_bytes = _declarations(net, plan, chan, header)
    parts = ["<?xml version=\"1.0\" encoding=\"utf-8\"?>", DOCTYPE, "<nta>",
             _elem("declaration", decl)]
    ids = iter(range(1 << 30))
    for t in net.templates:
        args = [dict(p.args) for p in net.processes if p.template is t]
        params = {name: Interval(min(a[name] for a in args), max(a[name] for a in args))
                  for name in t.params} if args else {}
        parts.append(_template(t, params, ctx, chan, ids))
    system, priority_line = _system(net)
    parts.append(_elem("system", system))
    queries = [_query(net, prop, ctx) for prop in model.properties]
    qparts = ["<queries>"]
    qtext = [f"// {line}" for line in header]
    for name, comment, formula in queries:
        qparts.append("<query>" + _elem("formula", formula) + _elem("comment", f"{name}: {comment}")
                      + "</query>")
        qtext += ["", "/*", f"{name}: {comment}", "*/", formula]
    qparts.append("</queries>")
    parts += qparts + ["</nta>", ""]
    return UppaalExport("\n".join(parts), "\n".join(qtext) + "\n", plan,
                        len(net.processes), priority_line, ctx.protected, ctx.proved,
                        table_bytes, sum(len(t.values) for t in plan.tables))


def _elem(tag: str, text: str, attrs: str = "") -> str:
    return f"<{tag}{attrs}>{escape(text)}</{tag}>"


def _header(model: Model, plan: TablePlan) -> list[str]:
    lines = [f"tamodel UPPAAL export of scenario {model.network.name!r} ({model.source}, "
             f"digest {model.digest[:16]})",
             "UPPAAL 4.1/5 flat XML; check with: verifyta model.xml model.q",
             "time unit: 1 ms; every event is at an integer ms (digitization, DESIGN §6)"]
    if plan.mode == "hull":
        lines += [
            "OVER-APPROXIMATION of no_collision: the collision-window tables are the hull of",
            f"the windows over each move class's crossing times ({plan.lazy_entries:,} exact "
            f"entries, {len(plan.classes)} classes).",
            "A no_collision violation found here may be a false alarm; 'Property is "
            "satisfied' is sound.",
            "The other properties are exact.",
        ]
    else:
        lines.append("every table is exact")
    return lines


def _check_names(net: Network, tables: Sequence[ConstTable]) -> set[str]:
    names = ([v.name for v in net.variables] + [c.name for c in net.clocks]
             + [t.name for t in tables] + [t.name for t in net.templates]
             + [p.name for p in net.processes])
    for t in net.templates:
        names += list(t.params) + [loc.name for loc in t.locations]
        names += [s.name for e in t.edges for s in e.selects]
    bad = sorted({n for n in names if n in KEYWORDS or not n.isidentifier()})
    if bad:
        raise ValueError(f"names that are UPPAAL keywords or not identifiers: {bad}")
    return set(names)


def _values(values: Iterable[int]) -> str:
    vs = [str(v) for v in values]
    rows = [", ".join(vs[k:k + VALUES_PER_LINE]) for k in range(0, len(vs), VALUES_PER_LINE)]
    return "{\n    " + ",\n    ".join(rows) + "\n}"


def _declarations(net: Network, plan: TablePlan, chan: str,
                  header: list[str]) -> tuple[str, int]:
    out = [f"// {line}" for line in header]
    out += ["", "// urgent edges synchronise on this channel, which nobody receives: an",
            "// enabled urgent edge fires before any time passes (the model's eager edges)",
            f"urgent broadcast chan {chan};", "", "// variables"]
    for v in net.variables:
        if v.is_array or v.size > 1:
            init = "{" + ", ".join(str(x) for x in v.init) + "}"
            out.append(f"int[{v.lo},{v.hi}] {v.name}[{v.size}] = {init};  // {v.comment}")
        else:
            out.append(f"int[{v.lo},{v.hi}] {v.name} = {v.init[0]};  // {v.comment}")
    out += ["", "// clocks (ms)"]
    for c in net.clocks:
        size = f"[{c.size}]" if c.is_array or c.size > 1 else ""
        out.append(f"clock {c.name}{size};  // {c.comment}")
    out += ["", "// constant tables: `const int[lo,hi]` declares each one's value range",
            "// (some exceed UPPAAL's default int range [-32768,32767])"]
    start = sum(len(x) + 1 for x in out)
    for t in plan.tables:
        lo, hi = t.value_range()
        out.append(f"// {t.name}[{len(t.values)}]: {t.comment}")
        out.append(f"const int[{lo},{hi}] {t.name}[{len(t.values)}] = {_values(t.values)};")
    table_bytes = sum(len(x) + 1 for x in out) - start
    return "\n".join(out) + "\n", table_bytes


def _template(t: Template, params: dict[str, Interval], ctx: _Context, chan: str,
              ids: Iterator[int]) -> str:
    loc_id = {loc.name: f"id{next(ids)}" for loc in t.locations}
    plist = ", ".join(f"const int[{r.lo},{r.hi}] {name}" for name, r in params.items())
    parts = ["<template>", _elem("name", t.name)]
    if plist:
        parts.append(_elem("parameter", plist))
    if t.comment:
        parts.append(_elem("declaration", f"// {t.comment}\n"))
    for loc in t.locations:
        body = _elem("name", loc.name)
        if loc.invariant != TRUE:
            p = ctx.printer(params)
            body += _elem("label", p.walk(loc.invariant), ' kind="invariant"')
            ctx.done(p)
        parts.append(f"<location id={quoteattr(loc_id[loc.name])}>{body}</location>")
    parts.append(f"<init ref={quoteattr(loc_id[t.initial])}/>")
    for e in t.edges:
        parts.append(_edge(e, loc_id, params, ctx, chan))
    parts.append("</template>")
    return "\n".join(parts)


def _edge(e: Edge, loc_id: dict[str, str], params: dict[str, Interval], ctx: _Context,
          chan: str) -> str:
    p = ctx.printer(params, {s.name: Interval(s.lo, s.hi) for s in e.selects})
    body = f"<source ref={quoteattr(loc_id[e.src])}/><target ref={quoteattr(loc_id[e.dst])}/>"
    if e.selects:
        body += _elem("label", ", ".join(f"{s.name} : int[{s.lo},{s.hi}]" for s in e.selects),
                      ' kind="select"')
    if e.guard != TRUE:
        body += _elem("label", p.walk(e.guard), ' kind="guard"')
    if e.urgent:
        body += _elem("label", f"{chan}!", ' kind="synchronisation"')
    if e.updates:
        text = ", ".join(f"{p.target(a.target)} = {p.walk(a.value)}" for a in e.updates)
        body += _elem("label", text, ' kind="assignment"')
    body += _elem("label", f"{e.id} {e.label}".strip(), ' kind="comments"')
    ctx.done(p)
    return f"<transition>{body}</transition>"


def _system(net: Network) -> tuple[str, str]:
    lines = ["// one process per template and robot"]
    for p in net.processes:
        args = dict(p.args)
        lines.append(f"{p.name} = {p.template.name}("
                     + ", ".join(str(args[name]) for name in p.template.params) + ");")
    levels = sorted({p.priority for p in net.processes})
    groups = [", ".join(p.name for p in net.processes if p.priority == lv) for lv in levels]
    order = " > ".join(t.name for t in sorted(net.templates, key=lambda t: -t.priority))
    line = "system " + " < ".join(groups) + ";"
    lines += [f"// priorities (left lowest): {order}", line]
    return "\n".join(lines) + "\n", line


def _never_reset_clock(net: Network) -> str | None:
    reset = {a.target.name for t in net.templates for e in t.edges for a in e.updates
             if isinstance(a.target, Clock)}
    for c in net.clocks:
        if c.name not in reset and not c.is_array and c.size == 1:
            return c.name
    return None


def _quiescent(net: Network) -> Expr:
    """No edge can fire again: every process in a location without invariant and with no
    urgent edge enabled (timed edges leave only locations with an invariant, and urgent
    guards read no clock, so nothing becomes enabled by waiting)."""
    out: list[Expr] = []
    for p in net.processes:
        sub = substituter(dict(p.args))  # a guard's subtrees shared by several edges: once
        options: list[Expr] = []
        for loc in p.template.locations:
            if loc.invariant != TRUE:
                continue
            edges = [e for e in p.template.edges if e.src == loc.name]
            if any(not e.urgent for e in edges):
                continue  # a timed edge here could still fire
            blocked = [neg(sub(e.guard)) for e in edges]
            options.append(And(InLoc(p.name, loc.name), *blocked))
        out.append(Or(*options))
    return And(*out)


def _absorbing(net: Network, e: Expr) -> bool:
    """e is a location test of a location with no outgoing edge (once true, true forever)."""
    if not isinstance(e, InLoc):
        return False
    p = net.process(e.process)
    return not any(x.src == e.location for x in p.template.edges)


def _query(net: Network, prop: Property, ctx: _Context) -> tuple[str, str, str]:
    """(name, comment, formula) of one property."""
    if isinstance(prop, NoCollision):
        return (prop.name, "no two robots closer than their collision distance, at any "
                "instant: the collision windows as clock(-difference) predicates",
                f"A[] !({ctx.text(prop.predicate())})")
    if isinstance(prop, BadState):
        what = "; ".join(c.message for c in prop.cases)
        return (prop.name, f"never a bad state ({what})",
                f"A[] !({ctx.text(prop.predicate())})")
    if isinstance(prop, Deadline):
        now = _never_reset_clock(net)
        if now is None:
            raise ValueError("all_reach needs a clock that no edge resets (global time)")
        goals = And(*prop.goal)
        return (prop.name, f"bounded response: every robot at its goal by {prop.horizon} ms "
                f"(global clock {now})",
                f"A[] ({now} > {prop.horizon} imply {ctx.text(goals)})")
    if isinstance(prop, NoCycle):
        if not all(_absorbing(net, g) for g in prop.progress):
            raise ValueError("no_livelock: a progress condition is not an absorbing location")
        goals = And(*prop.progress)
        return (prop.name, "every run ends (no edge can fire again) or reaches every goal: "
                "no reachable cycle of events with a robot never DONE",
                f"A<> ({ctx.text(_quiescent(net))} || {ctx.text(goals)})")
    raise ValueError(f"no UPPAAL query for property {prop!r}")
