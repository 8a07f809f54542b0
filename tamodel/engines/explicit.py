"""Exhaustive exploration of the choice tree, state by state (explicit-state checking).

Where the model's choices are few (back-off lengths, a coarse phase grid, small
jitter), enumerating them is both exact and faster than a symbolic encoding: each
branch runs at interpreter speed and identical states are merged. The explorer
fires events exactly as the interpreter does (`tamodel.model.compiled`), branching
wherever an edge has several select bindings.

Bounded mode stops every run at the horizon: when the tree is exhausted, every
property that held is proved for the horizon. Unbounded mode (`tamodel prove`)
forgets absolute time and caps clocks above the largest constant they are
compared with (standard clock extrapolation, exact here because no guard or
invariant tells those values apart), so the state space is finite and an exhausted
search is a proof for all time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from tamodel.engines.results import CheckResult, OutOfTime, PropertyVerdict, replay_counterexample
from tamodel.model.check import clock_ceiling
from tamodel.model.compiled import Options, State
from tamodel.model.model import Model, NoCycle
from tamodel.properties import Violation, checker_of
from tamodel.trace import Choice


class _OutOfStates(Exception):
    """The state budget (--max-states) is used up, inside an instant or between them."""


@dataclass(frozen=True)
class _Path:
    """Choices from the root, as a linked list (shared between branches)."""

    choice: Choice
    parent: _Path | None

    def choices(self) -> list[Choice]:
        out: list[Choice] = []
        node: _Path | None = self
        while node is not None:
            out.append(node.choice)
            node = node.parent
        return out[::-1]


def default_max_states(model: Model) -> int:
    """A state budget that keeps the explorer's memory near limits.STATE_MEMORY_BYTES.

    A stored state is a key tuple (variables, clocks, locations, time) plus, while
    it waits on the stack, its three lists: about 3 x 8 bytes per entry and some
    object headers, measured at 24-40 KB per state with 50 robots (DESIGN-NOTES).
    """
    from tamodel.limits import STATE_MEMORY_BYTES

    net = model.network
    entries = (sum(v.size for v in net.variables) + sum(c.size for c in net.clocks)
               + len(net.processes) + 1)
    return max(1000, STATE_MEMORY_BYTES // (32 * entries + 400))


def clock_cap(model: Model) -> int:
    """A bound above every constant a clock is compared with (clock extrapolation)."""
    return clock_ceiling(model.network) + 1


class Explorer:
    def __init__(self, model: Model, properties: Sequence[str],
                 horizon: int | None = None, unbounded: bool = False,
                 progress: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.props = list(properties)
        self.unbounded = unbounded
        self.horizon = model.horizon if horizon is None else horizon
        self.cn = model.compiled
        self.checker = checker_of(model)
        self.progress = progress or (lambda _msg: None)
        cycle = next(p for p in model.properties if isinstance(p, NoCycle))
        self.timeless = {self.cn.clock_slot[name][0] for name in cycle.ignore_clocks}
        self.cap = clock_cap(model)
        self.names = [p.name for p in model.network.processes]
        # unbounded mode: keep every state a step can start from, flat (v + c + loc),
        # for the invariant engine (tamodel.engines.invariant)
        self.collect_states = False
        self.deadline: float | None = None  # set by run()
        self.max_states: int | None = None  # set by check_until(): an instant's branches count too
        self.states: set[tuple[int, ...]] = set()
        # set by check_until: every run was explored to its end, each before the horizon
        # (every robot DONE or STUCK and nothing due), so no run goes on forever
        self.every_run_ends = False

    def key(self, s: State) -> tuple[object, ...]:
        if not self.unbounded:
            return (tuple(s.v), tuple(s.c), tuple(s.loc), s.time)
        clocks = tuple(0 if j in self.timeless else min(x, self.cap) for j, x in enumerate(s.c))
        return (tuple(s.v), clocks, tuple(s.loc))

    def _flat(self, s: State) -> tuple[int, ...]:
        v, c, loc = self.key(s)[:3]
        assert isinstance(v, tuple) and isinstance(c, tuple) and isinstance(loc, tuple)
        return v + c + loc

    def instant(self, s: State, path: _Path | None) -> list[tuple[State, _Path | None]]:
        """Every way the events due now can fire (a branch per select binding)."""
        out: list[tuple[State, _Path | None]] = []
        opened = 1  # branches of this instant so far (each ends in `out` or is pending)

        def every_option(_s: State, _k: int, options: Options) -> range:
            nonlocal opened
            opened += len(options) - 1
            if self.max_states is not None and opened > self.max_states:
                raise _OutOfStates(opened)
            return range(len(options))

        for end, log in self.cn.instant(s, every_option):
            # one instant can have 10^5 branches (every phase vector): look at the clock
            if self.deadline is not None and len(out) % 1024 == 0 and \
                    time.monotonic() > self.deadline:
                raise OutOfTime
            p = path
            for fired in log.history() if log is not None else ():
                if fired.chosen:
                    p = _Path(Choice(s.time, self.names[fired.process], fired.edge.edge.label,
                                     fired.select_values()), p)
            out.append((end, p))
        return out

    def violations(self, s: State, delay: int | None, crosses: bool,
                   props: Sequence[str]) -> list[Violation]:
        """Violations of `props` (those still open) in s and over the delay after it;
        `crosses`: the horizon falls in it."""
        found = self.checker.state_violations(s, props)
        if "no_collision" in props:
            hit = self.checker.collision(s, delay or 0)
            if hit:
                found.append(hit)
        if "all_reach" in props and not self.unbounded:
            if s.time <= self.horizon and crosses and not self.checker.all_done(
                    s.v, s.c, s.loc):
                found.append(Violation("all_reach", self.horizon, (), "not every robot DONE"))
        if "all_reach" in props and self.unbounded and delay is None and not \
                self.checker.all_done(s.v, s.c, s.loc):
            found.append(Violation("all_reach", s.time, (), "a run ends with a robot not DONE"))
        return found

    def check_until(self, bound: int | None = None, timeout: float | None = None,
                    max_states: int | None = None) -> CheckResult:
        """Explore every choice; with a bound, instants beyond it are not expanded."""
        max_depth = bound
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        self.deadline = deadline
        self.max_states = max_states
        open_props = list(self.props)
        verdicts: dict[str, PropertyVerdict] = {}
        seen: set[tuple[object, ...]] = set()
        # the state graph, kept only to look for cycles (no_livelock, unbounded mode)
        graph: dict[tuple[object, ...], list[tuple[object, ...]]] | None = (
            {} if self.unbounded and "no_livelock" in self.props else None)
        first_path: dict[tuple[object, ...], _Path | None] = {}
        stack: list[tuple[State, _Path | None, int]] = [(self.cn.initial(), None, 0)]
        keep = self.collect_states and self.unbounded
        if keep:
            self.states.add(self._flat(self.cn.initial()))
        depth = 0
        stopped = ""
        counted = 0  # states when the budget ran out, one instant's open branches included
        truncated = False
        cut = False
        last = t0
        try:
            while stack and open_props:
                s, path, k = stack.pop()
                depth = max(depth, k + 1)  # instants explored on the deepest path
                here = self.key(s) if graph is not None else ()
                for end, p in self.instant(s, path):
                    d = self.cn.max_delay(end)
                    if not self.unbounded and d is not None and end.time + d > self.horizon:
                        d_check: int | None = self.horizon - end.time
                    else:
                        d_check = d
                    crosses = d is None or end.time + d > self.horizon
                    for v in self.violations(end, d_check if d is not None else None, crosses,
                                             open_props):
                        if v.property in open_props:
                            choices = p.choices() if p else []
                            verdicts[v.property] = replay_counterexample(
                                self.model, v.property, k, choices,
                                self.horizon if not self.unbounded else max(
                                    self.horizon, end.time + (d or 0) + 1),
                                "explicit")
                            open_props.remove(v.property)
                    if d is None or (not self.unbounded and end.time + d > self.horizon):
                        cut = cut or d is not None  # a run still going at the horizon
                        if keep:  # a run's end: the symbolic relation stays in it
                            self.states.add(self._flat(end))
                        continue
                    nxt = self.cn.delay(end, d)
                    key = self.key(nxt)
                    if graph is not None:
                        graph.setdefault(here, []).append(key)
                        first_path.setdefault(key, p)
                    if key in seen:
                        continue
                    seen.add(key)
                    if max_states is not None and len(seen) > max_states:
                        raise _OutOfStates(len(seen))
                    if keep:
                        self.states.add(self._flat(nxt))
                    if max_depth is not None and k + 1 >= max_depth:
                        truncated = True
                        continue
                    stack.append((nxt, p, k + 1))
                now = time.monotonic()
                if now - last > 2.0:
                    last = now
                    self.progress(f"{len(seen)} states, depth {depth}, {len(stack)} open, "
                                  f"{now - t0:.1f} s")
                if deadline is not None and now > deadline:
                    stopped = "timeout"
                    break
        except _OutOfStates as full:
            # the count includes one instant's branches, which are states not yet stored
            stopped = f"state budget (--max-states {max_states}) reached"
            counted = max(len(seen), full.args[0])
        except KeyboardInterrupt:
            stopped = "interrupted"
        except OutOfTime:
            stopped = "timeout"
        covered = not stack and not stopped
        self.every_run_ends = covered and not truncated and not cut
        if graph is not None and covered and "no_livelock" in open_props:
            cycle = _cycle(graph)
            if cycle is not None:
                path = first_path.get(cycle)
                verdicts["no_livelock"] = replay_counterexample(
                    self.model, "no_livelock", depth, path.choices() if path else [],
                    10**9, "explicit")
                open_props.remove("no_livelock")
        for name in open_props:
            if covered and truncated and name == "all_reach":
                verdicts[name] = PropertyVerdict(name, "unknown", depth, "depth",
                                                 detail=f"the horizon lies beyond depth "
                                                 f"{max_depth}")
            elif covered and truncated:
                verdicts[name] = PropertyVerdict(name, "holds", depth, "depth",
                                                 detail=f"no counterexample up to depth "
                                                 f"{max_depth} ({len(seen)} states)")
            elif covered:
                scope = "forever" if self.unbounded else "horizon"
                what = ("proved: every reachable state explored" if self.unbounded else
                        f"proved for the horizon {self.horizon} ms (every run explored)")
                if self.unbounded and name == "all_reach":
                    what = ("proved without a time bound: every run ends with every robot "
                            "DONE (bmc checks the horizon)")
                verdicts[name] = PropertyVerdict(name, "proved" if self.unbounded else "holds",
                                                 depth, scope,
                                                 detail=f"{what}, {len(seen)} states")
            else:
                verdicts[name] = PropertyVerdict(name, "unknown", depth, "depth",
                                                 detail=f"{stopped or 'stopped'} after "
                                                 f"{max(counted, len(seen))} states, "
                                                 f"depth {depth}")
        return CheckResult({p: verdicts[p] for p in self.props}, depth, self.horizon,
                         covered and not truncated,
                         "explicit", 0, 0.0, time.monotonic() - t0, stopped,
                         {"states": max(counted, len(seen))})


def _cycle(graph: dict[tuple[object, ...], list[tuple[object, ...]]]) -> tuple[object, ...] | None:
    """A state on a cycle of the state graph, or None if it is acyclic (every run ends)."""
    import networkx as nx

    g = nx.DiGraph()
    for a, succ in graph.items():
        for b in succ:
            g.add_edge(a, b)
    try:
        edges = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        return None
    node: tuple[object, ...] = edges[0][0]
    return node
