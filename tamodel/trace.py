"""One trace format for every engine (documented in docs/trace-format.md).

A trace is what happened in one run of the model: the scenario it belongs to (path
and digest), the nondeterministic choices made (scan phases, jitter, back-off
lengths — enough to re-run it), and per instant the events that fired and every
robot's state afterwards. The interpreter writes it, the BMC engine writes it from
a counterexample, and `tamodel simulate --replay` re-runs the choices and checks
that the same steps come out.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from tamodel.errors import InputError
from tamodel.files import read_text, write_atomic
from tamodel.limits import MAX_HORIZON_MS, MAX_NESTING, MAX_TRACE_BYTES

FORMAT = "tamodel-trace"
VERSION = 2  # 2: robot records carry turn_ms, cross_ms and lane (what pictures need)
# what every robot record holds: the typed view (tamodel.trace_view) reads all of these
ROBOT_KEYS = ("id", "mode", "location", "mover", "cell", "to", "perceived", "pos", "heading",
              "turn_ms", "cross_ms", "lane", "route", "index", "waits", "replans", "record")


@dataclass(frozen=True)
class Choice:
    """A select binding: at `time`, `process` fired edge `label` with these values."""

    time: int
    process: str
    label: str
    values: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        return {"time": self.time, "process": self.process, "label": self.label,
                "values": dict(self.values)}


@dataclass(frozen=True)
class Event:
    process: str
    robot: str
    label: str
    values: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"process": self.process, "robot": self.robot, "label": self.label}
        if self.values:
            out["values"] = dict(self.values)
        return out


@dataclass(frozen=True)
class Step:
    """One instant: the events that fired at `time` and each robot's state after them."""

    time: int
    events: tuple[Event, ...]
    robots: tuple[dict[str, Any], ...]

    def to_json(self) -> dict[str, Any]:
        return {"time": self.time, "events": [e.to_json() for e in self.events],
                "robots": [dict(r) for r in self.robots]}


@dataclass
class Trace:
    scenario: str
    digest: str
    engine: str
    horizon: int
    choices: list[Choice]
    steps: list[Step]
    violations: list[dict[str, Any]]
    end: str  # finished | horizon | violation | livelock | quiescent
    properties: dict[str, dict[str, Any]] = field(default_factory=dict)
    stop_on: list[str] | None = None  # properties whose violation ends the run; None = all

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "scenario": self.scenario,
            "digest": self.digest,
            "engine": self.engine,
            "horizon": self.horizon,
            "end": self.end,
            "stop_on": self.stop_on,
            "properties": self.properties,
            "violations": self.violations,
            "choices": [c.to_json() for c in self.choices],
            "steps": [s.to_json() for s in self.steps],
        }

    def write(self, path: Path) -> None:
        """Write atomically (a reader never sees half a trace), streamed: a 50-robot trace
        is 170 MB of JSON, and building it as one string first took 1.2 GB. One key, one
        choice or one step per line, each by json's C encoder (`json.dump` with an indent
        runs the pure-Python one: 0.9 s of a 16-robot counterexample's 10 s command)."""
        def dump(out: BinaryIO) -> None:
            text = io.TextIOWrapper(out, encoding="utf-8", newline="\n")
            fields = list(self.to_json().items())
            text.write("{")
            for k, (key, value) in enumerate(fields):
                text.write("\n" + json.dumps(key) + ": ")
                if isinstance(value, list) and value:
                    for j, item in enumerate(value):
                        text.write(("[\n" if j == 0 else ",\n") + json.dumps(item))
                    text.write("\n]")
                else:
                    text.write(json.dumps(value))
                text.write("," if k + 1 < len(fields) else "\n}\n")
            text.flush()
            text.detach()  # the caller closes `out`

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, dump, "trace")


def load_trace(path: Path) -> Trace:
    """Read a trace file; any problem is an InputError naming the file and key.

    A trace comes from outside (a colleague's run, a CI artefact), so it is checked
    as strictly as a scenario: size and nesting within the limits, UTF-8, and every
    field of the type docs/trace-format.md gives, before a replay reads any of it.
    """
    path = Path(path)
    text = read_text(path, "trace file", MAX_TRACE_BYTES)
    try:
        raw = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as e:
        raise InputError(path, None, f"not JSON: {e.msg} at line {e.lineno}") from None
    except RecursionError:
        raise InputError(path, None, f"JSON nested more than {MAX_NESTING} levels deep") from None
    except ValueError as e:  # an integer of more than 4300 digits, NaN, Infinity
        raise InputError(path, None, f"not JSON: {e}") from None
    if _depth(raw) > MAX_NESTING:
        raise InputError(path, None, f"JSON nested more than {MAX_NESTING} levels deep")
    return _Reader(path).trace(raw)


def _no_constant(name: str) -> object:
    raise ValueError(f"{name} is not a number in a trace")


def _depth(value: object) -> int:
    """Nesting depth of lists and dicts, without recursion (json already bounded it)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, d = stack.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, d)
            if d <= MAX_NESTING:
                stack.extend((v, d + 1) for v in (item.values() if isinstance(item, dict)
                                                  else item))
    return deepest


@dataclass(frozen=True)
class _Reader:
    """Typed access to the JSON of one trace file, each failure naming the key path."""

    path: Path

    def fail(self, key: str, expected: str, found: object) -> InputError:
        return InputError(self.path, key, "wrong type", expected=expected, found=found)

    def get(self, obj: dict[str, Any], key: str, where: str) -> object:
        if key not in obj:
            raise InputError(self.path, f"{where}{key}", "missing key")
        return obj[key]

    def mapping(self, value: object, key: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, "an object", value)
        return value

    def items(self, value: object, key: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(key, "a list", value)
        return value

    def integer(self, value: object, key: str, low: int = -(2**63), high: int = 2**63 - 1) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
            raise self.fail(key, f"an integer {low}..{high}", value)
        return value

    def text(self, value: object, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, "a string", value)
        return value

    def values(self, value: object, key: str) -> dict[str, int]:
        m = self.mapping(value, key)
        return {self.text(k, key): self.integer(v, f"{key}.{k}") for k, v in m.items()}

    def trace(self, raw: object) -> Trace:
        top = self.mapping(raw, "(top level)")
        if top.get("format") != FORMAT:
            raise InputError(self.path, "format", "not a tamodel trace", expected=FORMAT,
                             found=top.get("format"))
        if top.get("version") != VERSION or isinstance(top.get("version"), bool):
            raise InputError(self.path, "version", "unsupported trace version",
                             expected=str(VERSION), found=top.get("version"),
                             hint="re-run the command that wrote it")
        choices = [self.choice(c, f"choices[{i}]")
                   for i, c in enumerate(self.items(self.get(top, "choices", ""), "choices"))]
        steps = [self.step(st, f"steps[{i}]")
                 for i, st in enumerate(self.items(self.get(top, "steps", ""), "steps"))]
        violations = [self.mapping(v, f"violations[{i}]") for i, v in
                      enumerate(self.items(self.get(top, "violations", ""), "violations"))]
        stop_on = top.get("stop_on")
        if stop_on is not None:
            stop_on = [self.text(p, f"stop_on[{i}]")
                       for i, p in enumerate(self.items(stop_on, "stop_on"))]
        properties = self.mapping(top.get("properties", {}), "properties")
        return Trace(
            self.text(self.get(top, "scenario", ""), "scenario"),
            self.text(self.get(top, "digest", ""), "digest"),
            self.text(self.get(top, "engine", ""), "engine"),
            self.integer(self.get(top, "horizon", ""), "horizon", 1, MAX_HORIZON_MS),
            choices, steps, violations,
            self.text(self.get(top, "end", ""), "end"),
            dict(properties), stop_on,
        )

    def choice(self, raw: object, key: str) -> Choice:
        c = self.mapping(raw, key)
        w = f"{key}."
        return Choice(self.integer(self.get(c, "time", w), f"{w}time", 0, MAX_HORIZON_MS),
                      self.text(self.get(c, "process", w), f"{w}process"),
                      self.text(self.get(c, "label", w), f"{w}label"),
                      self.values(self.get(c, "values", w), f"{w}values"))

    def step(self, raw: object, key: str) -> Step:
        st = self.mapping(raw, key)
        w = f"{key}."
        events = []
        for j, e in enumerate(self.items(self.get(st, "events", w), f"{w}events")):
            ek = f"{w}events[{j}]"
            ev = self.mapping(e, ek)
            events.append(Event(self.text(self.get(ev, "process", ek + "."), f"{ek}.process"),
                                self.text(self.get(ev, "robot", ek + "."), f"{ek}.robot"),
                                self.text(self.get(ev, "label", ek + "."), f"{ek}.label"),
                                self.values(ev.get("values", {}), f"{ek}.values")))
        robots = tuple(self.mapping(r, f"{w}robots[{j}]")
                       for j, r in enumerate(self.items(self.get(st, "robots", w), f"{w}robots")))
        for j, robot in enumerate(robots):  # what the typed trace view reads
            missing = [k for k in ROBOT_KEYS if k not in robot]
            if missing:
                raise InputError(self.path, f"{w}robots[{j}]", "robot record incomplete",
                                 expected=", ".join(ROBOT_KEYS), found=missing)
        return Step(self.integer(self.get(st, "time", w), f"{w}time", 0, MAX_HORIZON_MS),
                    tuple(events), robots)
