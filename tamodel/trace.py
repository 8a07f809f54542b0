"""One trace format for every engine (documented in docs/trace-format.md).

A trace is what happened in one run of the model: the scenario it belongs to (path
and digest), the nondeterministic choices made (scan phases, jitter, back-off
lengths — enough to re-run it), and per instant the events that fired and every
robot's state afterwards. The interpreter writes it, the BMC engine writes it from
a counterexample, and `tamodel simulate --replay` re-runs the choices and checks
that the same steps come out.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tamodel.errors import InputError
from tamodel.files import write_atomic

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
        """Write atomically: a reader never sees half a trace."""
        data = (json.dumps(self.to_json(), indent=1) + "\n").encode()
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, lambda out: out.write(data), "trace")


def load_trace(path: Path) -> Trace:
    """Read a trace file; any problem is an InputError naming the file and key."""
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(path, None, "trace file not found") from None
    except OSError as e:
        raise InputError(path, None, f"cannot read trace: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise InputError(path, None, f"not JSON: {e.msg} at line {e.lineno}") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise InputError(path, "format", "not a tamodel trace", expected=FORMAT,
                         found=raw.get("format") if isinstance(raw, dict) else type(raw).__name__)
    if raw.get("version") != VERSION:
        raise InputError(path, "version", "unsupported trace version", expected=str(VERSION),
                         found=raw.get("version"),
                         hint="re-run the command that wrote it")
    try:
        choices = [Choice(int(c["time"]), str(c["process"]), str(c["label"]),
                          {str(k): int(x) for k, x in c["values"].items()})
                   for c in raw["choices"]]
        steps = [
            Step(int(s["time"]),
                 tuple(Event(e["process"], e["robot"], e["label"], dict(e.get("values", {})))
                       for e in s["events"]),
                 tuple(s["robots"]))
            for s in raw["steps"]
        ]
        for n, step in enumerate(steps):
            for k, robot in enumerate(step.robots):
                missing = [key for key in ROBOT_KEYS if key not in robot]
                if missing:
                    raise InputError(path, f"steps[{n}].robots[{k}]", "robot record incomplete",
                                     expected=", ".join(ROBOT_KEYS), found=missing)
        return Trace(str(raw["scenario"]), str(raw["digest"]), str(raw["engine"]),
                     int(raw["horizon"]), choices, steps, list(raw["violations"]),
                     str(raw["end"]), dict(raw.get("properties", {})),
                     None if raw.get("stop_on") is None else [str(p) for p in raw["stop_on"]])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise InputError(path, None, f"malformed trace ({type(e).__name__}: {e})") from None
