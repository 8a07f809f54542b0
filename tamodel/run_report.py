"""Printing a run (text and --json) — one place for how runs are reported."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tamodel.simulate import Run
from tamodel.system import RobotSystem
from tamodel.trace import Trace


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
    lines = [f"run of {system.scenario.name}: ended '{run.trace.end}' at {end_ms} ms "
             f"({len(run.trace.steps)} instants, {len(run.trace.choices)} choices, "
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
    for v in run.trace.violations:
        if v["property"] == "no_collision":
            cells = " and ".join(f"({c[0]},{c[1]})" for c in v.get("cells", []))
            lines.append(f"  collision ({v.get('kind', '')}): {' & '.join(v['robots'])} "
                         f"moving from {cells}, contact at {v.get('exact_time_ms')} ms")
    if trace_path:
        lines.append(f"  trace written to {trace_path}")
    if replayed is not None:
        lines.append("  replay: reproduced the trace exactly" if mismatch is None
                     else f"  replay: NOT reproduced: {mismatch}")
    return "\n".join(lines)
