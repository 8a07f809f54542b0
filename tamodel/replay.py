"""Comparing a re-run with the trace it replays (the model-trace link every engine keeps)."""

from __future__ import annotations

from tamodel.trace import Trace


def first_difference(expected: Trace, actual: Trace) -> str | None:
    """None if `actual` reproduces `expected` step for step, else where they first differ."""
    for k, (a, b) in enumerate(zip(expected.steps, actual.steps, strict=False)):
        if a.time != b.time:
            return f"step {k}: expected time {a.time} ms, got {b.time} ms"
        if [e.to_json() for e in a.events] != [e.to_json() for e in b.events]:
            return f"step {k} at {a.time} ms: events differ"
        if list(a.robots) != list(b.robots):
            for ra, rb in zip(a.robots, b.robots, strict=False):
                if ra != rb:
                    keys = sorted(key for key in ra if ra.get(key) != rb.get(key))
                    return f"step {k} at {a.time} ms: robot {ra.get('id')} differs in {keys}"
    if len(expected.steps) != len(actual.steps):
        return f"expected {len(expected.steps)} steps, got {len(actual.steps)}"
    if expected.violations != actual.violations:
        return "the violations differ"
    if expected.end != actual.end:
        return f"expected end '{expected.end}', got '{actual.end}'"
    return None
