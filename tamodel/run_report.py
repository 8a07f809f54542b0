"""Printing a run (text and --json) — one place for how runs are reported.

What a report says about a trace's outcome it reads from the typed trace view
(tamodel.trace_view), the same object the pictures draw from, so the words under a
picture and in the terminal are one text.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tamodel.simulate import Run
from tamodel.system import RobotSystem
from tamodel.trace import Trace
from tamodel.trace_view import TraceView, TraceViolation


def fmt_ms(t: float) -> str:
    """A model time for people: whole ms as an integer, else one decimal (3175.7)."""
    return f"{t:.0f}" if abs(t - round(t)) < 0.05 else f"{t:.1f}"


def violation_text(v: TraceViolation) -> str:
    """"no_collision violated at 3175.7 ms: r3 & r4 crossing/merge (0.198 m apart)"."""
    at = fmt_ms(v.time_ms) if v.time_ms is not None else "?"
    text = f"{v.property} violated at {at} ms"
    if v.robots:
        text += ": " + " & ".join(v.robots)
    if v.kind:
        text += f" {v.kind}"
    if v.distance_m is not None:
        text += f" ({v.distance_m:.3f} m apart)"
    return text


def outcome_text(view: TraceView) -> str:
    """"no violation", or each violation as `violation_text` says it, joined by "; "."""
    return "; ".join(violation_text(v) for v in view.violations) or "no violation"


def collision_text(v: TraceViolation) -> str:
    """The collision line of a text report: who, how, from which cells, when they touch."""
    cells = " and ".join(f"({c[0]},{c[1]})" for c in v.cells)
    when = "?" if v.time_ms is None else f"{v.time_ms:.3f}".rstrip("0").rstrip(".")
    return f"collision ({v.kind or ''}): {' & '.join(v.robots)} moving from {cells}, " \
           f"contact at {when} ms"


def run_json(run: Run, trace_path: Path | None) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for name, p in run.trace.properties.items():
        entry = dict(p)
        if entry["verdict"] == "violated" and trace_path is not None:
            entry["trace"] = str(trace_path)
        props[name] = entry
    return {
        "properties": props,
        "robots": [r.to_json() for r in run.robots],
        "end": run.trace.end,
        "end_ms": run.final.time if run.final else None,
        "violations": run.trace.violations,
        "choices": len(run.trace.choices),
        "trace": str(trace_path) if trace_path else None,
    }


def run_text(system: RobotSystem, run: Run, trace_path: Path | None, elapsed: float,
             mismatch: str | None, replayed: Trace | None) -> str:
    end_ms = run.final.time if run.final else 0
    view = TraceView.of(run.trace, system.scenario.robots)
    lines = [f"run of {system.scenario.name}: ended '{view.end}' at {end_ms} ms "
             f"({len(view.times)} instants, {len(run.trace.choices)} choices, "
             f"{elapsed:.2f} s)"]
    lines.append("  robot  final    arrival ms  moves  waits  backoffs  replans")
    for r in run.robots:
        arrival = "-" if r.arrival_ms is None else str(r.arrival_ms)
        lines.append(f"  {r.id:<6} {r.final_mode:<8} {arrival:>10}  {r.moves:>5}  {r.waits:>5}  "
                     f"{r.backoffs:>8}  {r.replans:>7}")
    for name, p in run.trace.properties.items():
        line = f"  {name:<14} {p['verdict']}"
        if p["verdict"] == "violated":
            line += f" at {p['time_ms']} ms: {p['detail']}"
        lines.append(line)
    lines += [f"  {collision_text(v)}" for v in view.violations if v.property == "no_collision"]
    if trace_path:
        lines.append(f"  trace written to {trace_path}")
    if replayed is not None:
        lines.append("  replay: reproduced the trace exactly" if mismatch is None
                     else f"  replay: NOT reproduced: {mismatch}")
    return "\n".join(lines)
