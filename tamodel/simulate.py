"""The interpreter: one concrete run of the model network (`tamodel simulate`).

It evaluates the network exactly as every other backend must read it (see
`tamodel.model.network`): fire the highest-priority enabled edge, else let time
pass to the nearest invariant bound, checking collisions over every delay. The
only freedom is in `select` bindings; a Chooser decides them (seeded random, or
the choices of a trace being replayed) and every decision is recorded, so any run
can be re-run exactly.
"""

from __future__ import annotations

import random
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from tamodel.model.compiled import CompiledEdge, ModelError, Options, State
from tamodel.model.model import Model, NoCycle
from tamodel.properties import Violation, checker_of
from tamodel.trace import Choice, Event, Step, Trace


class Chooser(Protocol):
    def choose(self, time: int, process: str, label: str, names: Sequence[str],
               options: Sequence[tuple[int, ...]]) -> int: ...


class RandomChooser:
    """Uniform random select bindings from a seed (the same seed gives the same run)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)

    def choose(self, time: int, process: str, label: str, names: Sequence[str],
               options: Sequence[tuple[int, ...]]) -> int:
        return self.rng.randrange(len(options))


class ReplayError(Exception):
    """A recorded choice does not fit the run (the trace belongs to another model)."""


class ListChooser:
    """The choices of a recorded trace, matched by (time, process, edge label).

    Matching by key rather than by position lets any engine record its choices in
    its own order within an instant (the BMC fires equal-priority processes in a
    different but equivalent order). With strict=False a choice the trace does not
    record takes the first option; with strict=True it is a ReplayError, and so is
    a recorded choice the run never asks for.
    """

    def __init__(self, choices: Sequence[Choice], strict: bool = True) -> None:
        self.pending: dict[tuple[int, str, str], list[Choice]] = {}
        for c in choices:
            self.pending.setdefault((c.time, c.process, c.label), []).append(c)
        self.strict = strict

    def choose(self, time: int, process: str, label: str, names: Sequence[str],
               options: Sequence[tuple[int, ...]]) -> int:
        queue = self.pending.get((time, process, label))
        if not queue:
            if self.strict:
                raise ReplayError(f"the model needs a choice for {process} {label} at {time} ms "
                                  "that the trace does not record")
            return 0
        c = queue.pop(0)
        try:
            wanted = tuple(c.values[n] for n in names)
        except KeyError:
            raise ReplayError(f"choice at {time} ms for {process} {label} names "
                              f"{sorted(c.values)}, the model selects {list(names)}") from None
        if wanted not in options:
            raise ReplayError(f"choice {c.values} at {time} ms for {process} {label} "
                              "is not possible in this model")
        return list(options).index(wanted)

    def unused(self) -> list[Choice]:
        return [c for queue in self.pending.values() for c in queue]


@dataclass
class RobotSummary:
    id: str
    final_mode: str
    arrival_ms: int | None
    moves: int = 0
    waits: int = 0
    replans: int = 0
    backoffs: int = 0

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "final_mode": self.final_mode, "arrival_ms": self.arrival_ms,
                "moves": self.moves, "waits": self.waits, "replans": self.replans,
                "backoffs": self.backoffs}


@dataclass
class Run:
    trace: Trace
    robots: list[RobotSummary]
    violations: list[Violation] = field(default_factory=list)
    final: State | None = None


class Interpreter:
    """Runs a model's network; one instance can run many times."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.cn = model.compiled
        self.props = checker_of(model)
        self.ids = list(model.robot_ids)
        self.robot_of = {p.name: self.ids[dict(p.args)["i"]] for p in model.network.processes}
        self.ctl = [self.cn.proc_index[r.controller] for r in model.robots]
        self.mov = [self.cn.proc_index[r.mover] for r in model.robots]
        cycle = next(p for p in model.properties if isinstance(p, NoCycle))
        self.timeless = [self.cn.clock_slot[name][0] for name in cycle.ignore_clocks]
        # each robot's observables compiled once: `snapshot` runs at every recorded step,
        # and looking an expression up by value hashes its whole tree (a 16-robot replay
        # spent 3 s there)
        self.observe = [[(ob, [self.cn.evaluator(e) for e in ob.exprs])
                         for ob in view.observables] for view in model.robots]

    def mode(self, s: State, k: int) -> tuple[str, str]:
        """(mode, controller location) of robot k in s."""
        loc = self.cn.loc_names[self.ctl[k]][s.loc[self.ctl[k]]]
        return self.model.robots[k].modes[loc], loc

    def snapshot(self, s: State) -> tuple[dict[str, Any], ...]:
        """Every robot's state as the trace shows it (the model's observables)."""
        out = []
        cn = self.cn
        for k, view in enumerate(self.model.robots):
            mode, loc = self.mode(s, k)
            row: dict[str, Any] = {
                "id": view.id,
                "mode": mode,
                "location": loc,
                "mover": cn.loc_names[self.mov[k]][s.loc[self.mov[k]]],
            }
            for ob, fns in self.observe[k]:
                values = [fn(s.v, s.c, s.loc) for fn in fns]
                if ob.shape == "scalar":
                    row[ob.name] = values[0]
                elif ob.shape == "list":
                    row[ob.name] = values
                elif ob.shape == "pairs":
                    row[ob.name] = [values[j:j + 2] for j in range(0, len(values), 2)]
                elif ob.shape == "lane":  # (x, y, heading): the cells the next move checks
                    x, y, d = values
                    row[ob.name] = [[x + dx, y + dy] for dx, dy in view.lanes[d]] \
                        if mode in view.lane_modes else []
                else:  # ratio: (X, Y, D) shown as X/D, Y/D
                    x, y, d = values
                    row[ob.name] = [round(x / d, 4), round(y / d, 4)]
            out.append(row)
        return tuple(out)

    def run(self, chooser: Chooser, horizon: int | None = None, engine: str = "simulate",
            stop_at_violation: bool = True, record_steps: bool = True,
            stop_on: Collection[str] | None = None, deadline: float | None = None) -> Run:
        """Run until every robot is finished, the horizon, a livelock, or a violation.

        With a `deadline` (time.monotonic()) the run also ends, with end "timeout",
        at the first instant after it (the report's run must fit --timeout).

        With stop_at_violation the run ends at the first violation of a property in
        `stop_on` (default: every property); others are recorded and the run goes on.
        """
        horizon = self.model.horizon if horizon is None else horizon
        stopping = set(p.name for p in self.model.properties) if stop_on is None else \
            set(stop_on)
        cn, props = self.cn, self.props
        s = cn.initial()
        choices: list[Choice] = []
        steps: list[Step] = []
        violations: list[Violation] = []
        summaries = [RobotSummary(rid, "READY", None) for rid in self.ids]
        seen_states: dict[tuple[object, ...], int] = {}
        end = "quiescent"
        reported: set[tuple[str, str]] = set()

        def note(vs: list[Violation]) -> None:
            for vio in vs:
                key = (vio.property, ",".join(vio.robots))
                if key not in reported:
                    reported.add(key)
                    violations.append(vio)

        first = props.collision(s, 0)
        if first:
            note([first])
        while True:
            if deadline is not None and time.monotonic() > deadline:
                end = "timeout"
                break
            (s, log), = cn.instant(s, lambda st, k, options: [
                self._pick(chooser, st, k, options, choices)])
            events: list[Event] = []
            for fired in log.history() if log is not None else ():
                name = cn.net.processes[fired.process].name
                rid = self.robot_of[name]
                events.append(Event(name, rid, fired.edge.edge.label, fired.select_values()))
                self._count(summaries[self.ids.index(rid)], fired.edge, s)
            if events and record_steps:
                steps.append(Step(s.time, tuple(events), self.snapshot(s)))
            note(props.state_violations(s))
            if stop_at_violation and any(x.property in stopping for x in violations):
                end = "violation"
                break
            if props.all_done(s.v, s.c, s.loc) and cn.max_delay(s) is None:
                end = "finished"
                break
            clocks = list(s.c)
            for j in self.timeless:
                clocks[j] = 0
            key = (tuple(s.v), tuple(clocks), tuple(s.loc))
            if key in seen_states:
                note([Violation("no_livelock", s.time, tuple(
                    rid for k, rid in enumerate(self.ids) if not props.done[k](s.v, s.c, s.loc)),
                    f"the run repeats the state of {seen_states[key]} ms forever")])
                end = "livelock"
                break
            seen_states[key] = s.time
            d = cn.max_delay(s)
            if d is None:
                break
            if d <= 0:
                raise ModelError(f"time cannot advance at {s.time} ms and no edge is enabled")
            if s.time + d > horizon:
                hit = props.collision(s, horizon - s.time)
                if hit:
                    note([hit])
                s = cn.delay(s, horizon - s.time)
                end = "violation" if hit and stop_at_violation and "no_collision" in stopping \
                    else "horizon"
                break
            hit = props.collision(s, d)
            if hit:
                note([hit])
                if stop_at_violation and "no_collision" in stopping:
                    s = cn.delay(s, hit.time_ms - s.time)
                    end = "violation"
                    break
            s = cn.delay(s, d)
        for k, summary in enumerate(summaries):
            summary.final_mode = self.mode(s, k)[0]
        stuck = tuple(x.id for x in summaries if x.final_mode == "STUCK")
        missing = tuple(x.id for x in summaries if x.final_mode != "DONE")
        if end != "violation" and missing:
            note([Violation("all_reach", min(s.time, horizon), missing,
                            f"not DONE by {horizon} ms: {', '.join(missing)}")])
        elif stuck:
            # a STUCK robot never becomes DONE: all_reach is decided even if the run stopped
            note([Violation("all_reach", s.time, stuck,
                            f"{', '.join(stuck)} STUCK, so never DONE by {horizon} ms")])
        trace = Trace(
            scenario=self.model.source,
            digest=self.model.digest,
            engine=engine,
            horizon=horizon,
            choices=choices,
            steps=steps,
            violations=[x.to_json() for x in violations],
            end=end,
            stop_on=sorted(stopping) if stop_at_violation else [],
        )
        return Run(trace, summaries, violations, s)

    def _pick(self, chooser: Chooser, s: State, k: int, options: Options,
              choices: list[Choice]) -> int:
        """The option the chooser takes at a choice point, recorded as a trace choice."""
        ce = options[0][0]
        name = self.cn.net.processes[k].name
        values = [vals for _, vals in options]
        j = chooser.choose(s.time, name, ce.edge.label, ce.select_names, values)
        choices.append(Choice(s.time, name, ce.edge.label,
                              dict(zip(ce.select_names, options[j][1], strict=True))))
        return j

    def _count(self, summary: RobotSummary, ce: CompiledEdge, s: State) -> None:
        label = ce.edge.label
        if label == "decide-move":
            summary.moves += 1
        elif label in ("decide-wait", "wait"):
            summary.waits += 1
        elif label == "recover":
            summary.backoffs += 1
        elif label == "replan":
            summary.replans += 1
        elif label == "decide-done":
            summary.arrival_ms = s.time


def verdicts(run: Run, properties: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per property: holds (for this run) or violated, with the time of the first violation."""
    out: dict[str, dict[str, Any]] = {}
    for name in properties:
        vs = [x for x in run.violations if x.property == name]
        if vs:
            out[name] = {"verdict": "violated", "time_ms": vs[0].time_ms,
                         "detail": vs[0].detail, "robots": list(vs[0].robots)}
        elif run.trace.end == "violation" and name != "no_collision" and any(
                x.property == "no_collision" for x in run.violations):
            out[name] = {"verdict": "unknown", "detail": "run stopped at an earlier violation"}
        elif name == "no_livelock" and run.trace.end == "horizon":
            # a run cut at the horizon neither ended nor repeated a state: one bounded run
            # says nothing about a cycle (the program side answers the same)
            out[name] = {"verdict": "unknown", "detail": "the run reached the horizon still "
                         "going: neither ended nor repeated a state"}
        else:
            out[name] = {"verdict": "holds"}
    return out
