"""Model against program: the same run seen by both, side by side (`tamodel sync`).

Inputs are a model run as a trace file gives it (tamodel.trace; read through the typed
view tamodel.trace_view) with its verdicts and robot summaries, and a program run
driven by that trace's choices (tamodel.program.choices.TraceChoices). Nothing here
runs the model; the command does (tamodel/cli/program.py).

What is compared
- per property: the model run's verdict and the program run's (holds and proved count
  as the same answer);
- per robot: arrival, waits, replans, back-offs, final mode; arrival times agree
  within `arrival_tolerance_ms`: the program moves for exactly distance / speed where
  the model's tables round every crossing to a whole ms (diagonals from the rounded
  straight time), so each move may differ by that rounding; and a wait ends at a scan,
  so an arrival a fraction of a ms later can make a wait one scan period longer — one
  period per wait spell is allowed on top;
- the decisions, robot by robot in order (move to a cell, wait, recover, back step,
  replan, done, stuck): the first place they differ is the divergence, explained from
  the two records at that moment (what the model's cell record held, what the laser
  returned and, when a ray missed a robot, why);
- for a model counterexample: whether the program shows the same event (the same
  property violated by the same robots; for a collision the same pair, at a time within
  `event_tolerance_ms`: the move rounding of both robots plus the time the pair needs to
  close the gap between the model's disc test and the footprint rectangles).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from tamodel import discretization as disc
from tamodel.gridmap import Cell
from tamodel.program.geometry import motion_at
from tamodel.program.sim import ProgramEvent, ProgramRun, ScanRecord
from tamodel.scenario import Scenario
from tamodel.trace import Trace
from tamodel.trace_view import TraceView

MODEL_KINDS = {"decide-move": "move", "decide-wait": "wait", "wait": "wait",
               "recover": "recover", "back-step": "back", "replan": "replan",
               "decide-done": "done", "stuck": "stuck"}
SAME = {"holds": "holds", "proved": "holds", "violated": "violated", "unknown": "unknown"}


@dataclass(frozen=True)
class Decision:
    time: float
    kind: str
    cell: Cell
    to: Cell | None
    lane: tuple[Cell, ...] = ()

    def text(self) -> str:
        where = f"({self.cell[0]},{self.cell[1]})"
        if self.kind in ("move", "back") and self.to is not None:
            return f"{self.kind} {where}->({self.to[0]},{self.to[1]}) at {self.time:.1f} ms"
        return f"{self.kind} at {where}, {self.time:.1f} ms"


def model_decisions(trace: Trace) -> dict[str, list[Decision]]:
    """Every robot's controller decisions in a model trace, in order."""
    out: dict[str, list[Decision]] = {}
    for step in trace.steps:
        records = {r["id"]: r for r in step.robots}
        for e in step.events:
            kind = MODEL_KINDS.get(e.label)
            if kind is None or not e.process.startswith("Controller_"):
                continue
            r = records.get(e.robot)
            if r is None:
                continue
            cell = (int(r["cell"][0]), int(r["cell"][1]))
            to = (int(r["to"][0]), int(r["to"][1])) if kind in ("move", "back") else None
            lane = tuple((int(c[0]), int(c[1])) for c in r["lane"]) if kind == "wait" else ()
            out.setdefault(e.robot, []).append(Decision(float(step.time), kind, cell, to, lane))
    return out


def program_decisions(events: Sequence[ProgramEvent]) -> dict[str, list[Decision]]:
    out: dict[str, list[Decision]] = {}
    for e in events:
        to = e.to if e.kind in ("move", "back") else None  # as model_decisions reads them
        out.setdefault(e.robot, []).append(Decision(e.time, e.kind, e.cell, to))
    return out


def move_rounding_ms(sc: Scenario, run: ProgramRun, k: int, until: float = math.inf) -> float:
    """Sum over robot k's crossings (started before `until`) of |model table time -
    exact time|: how far the two clocks can drift apart by rounding alone."""
    r = sc.robots[k]
    res = sc.map.resolution
    total = 0.0
    for m in run.robots[k].motions:
        if m.kind not in ("cross", "back") or m.t0 > until:
            continue
        length = math.hypot(m.x1 - m.x0, m.y1 - m.y0)
        diagonal = length > res * 1.2
        table = disc.diagonal_ms(res, r.speed) if diagonal else disc.edge_ms(res, r.speed)
        total += abs(table - 1000.0 * length / r.speed)
    return total


def _wait_spells(ds: Sequence[Decision]) -> int:
    spells, waiting = 0, False
    for d in ds:
        if d.kind == "wait" and not waiting:
            spells += 1
        waiting = d.kind == "wait"
    return spells


@dataclass
class SyncResult:
    scenario: str
    properties: dict[str, dict[str, Any]]
    robots: list[dict[str, Any]]
    divergence: dict[str, Any] | None
    event: dict[str, Any] | None  # the replayed counterexample's event, if any
    agree: bool
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"properties": self.properties, "robots": self.robots,
                "divergence": self.divergence, "event": self.event, "agree": self.agree,
                "notes": self.notes}


def compare(sc: Scenario, trace: Trace, model_props: dict[str, dict[str, Any]],
            model_robots: Sequence[dict[str, Any]], run: ProgramRun,
            counterexample: bool) -> SyncResult:
    """Compare a model run (trace, verdicts, robot summaries) with the program run made
    with its choices; `counterexample`: the trace is a model violation to reproduce."""
    props: dict[str, dict[str, Any]] = {}
    for name, mv in model_props.items():
        pv = run.properties.get(name, {"verdict": "unknown"})
        a, b = SAME.get(str(mv.get("verdict"))), SAME.get(str(pv.get("verdict")))
        # unknown (a run stopped at an earlier violation) is no answer to compare
        same = None if "unknown" in (a, b) or None in (a, b) else a == b
        props[name] = {"model": mv.get("verdict"), "program": pv.get("verdict"),
                       "model_ms": mv.get("time_ms"), "program_ms": pv.get("time_ms"),
                       "same": same}
    mdec = model_decisions(trace)
    pdec = program_decisions(run.events)
    robots = []
    for k, spec in enumerate(sc.robots):
        m = next((r for r in model_robots if r["id"] == spec.id), {})
        p = run.robots[k]
        spells = max(_wait_spells(mdec.get(spec.id, [])), _wait_spells(pdec.get(spec.id, [])))
        tol = move_rounding_ms(sc, run, k) + spells * sc.laser.rate
        ma, pa = m.get("arrival_ms"), p.arrival_ms
        delta = None if ma is None or pa is None else pa - float(ma)
        robots.append({
            "id": spec.id,
            "model": {key: m.get(key) for key in ("final_mode", "arrival_ms", "waits",
                                                  "replans", "backoffs")},
            "program": {"final_mode": p.final_mode,
                        "arrival_ms": None if pa is None else round(pa, 3),
                        "waits": p.waits, "replans": p.replans, "backoffs": p.backoffs},
            "arrival_delta_ms": None if delta is None else round(delta, 3),
            "arrival_tolerance_ms": round(tol, 3),
            "within_tolerance": None if delta is None else abs(delta) <= tol + 1e-6,
            "collision_model": _collision_of(trace, spec.id),
            "collision_program": _program_collision_of(run, spec.id),
        })
    view = TraceView.of(trace, sc.robots)
    end = min(view.end_ms, run.end_ms)
    divergence = _divergence(sc, view, mdec, pdec, run, end)
    if divergence is None:
        divergence = _outcome(sc, view, run)
    event = _same_event(sc, trace, run) if counterexample else None
    agree = all(p["same"] is not False for p in props.values())
    if event is not None:
        agree = agree and bool(event["same"])
    return SyncResult(sc.name, props, robots, divergence, event, agree, list(run.notes))


def _outcome(sc: Scenario, view: TraceView, run: ProgramRun) -> dict[str, Any] | None:
    """Same decisions, different collision verdict: the geometry of the two contact tests."""
    model_hit, prog_hit = view.collision, run.collision
    if (model_hit is None) == (prog_hit is None):
        return None
    if prog_hit is not None:
        a, b = (sc.robot(r) for r in prog_hit.robots)
        limit = disc.collision_distance(a.width, a.collision_margin, b.width, b.collision_margin)
        return {"robot": " & ".join(prog_hit.robots), "decision": None,
                "time_ms": round(prog_hit.time, 3), "model": "no collision",
                "program": f"collision at {prog_hit.time:.1f} ms",
                "why": (f"no decision differs before it: the footprints of "
                        f"{' and '.join(prog_hit.robots)} touch ({prog_hit.kind}) with their "
                        f"centres {prog_hit.distance_m:.3f} m apart, where the model's test "
                        f"needs them closer than {limit:.3f} m (its robots are discs of their "
                        "width; a rectangle's corner reaches "
                        f"{math.hypot(a.length, a.width) / 2:.3f} m from its centre)")}
    assert model_hit is not None
    t = model_hit.time_ms or 0.0
    ids = [r.id for r in sc.robots]
    pair = [ids.index(r) for r in model_hit.robots if r in ids]
    far = ""
    if len(pair) == 2:
        pa, pb = (motion_at(run.robots[k].motions, t).pose(t) for k in pair)
        far = (f"; at the model's contact the program's robots are "
               f"{math.hypot(pb[0] - pa[0], pb[1] - pa[1]):.3f} m apart")
    return {"robot": " & ".join(model_hit.robots), "decision": None, "time_ms": round(t, 3),
            "model": f"collision at {t:.1f} ms", "program": "no collision",
            "why": "no decision differs before it: the program's exact crossing times (not "
                   "rounded to ms) keep the footprints apart" + far}


def _collision_of(trace: Trace, rid: str) -> float | None:
    for v in trace.violations:
        if v.get("property") == "no_collision" and rid in (v.get("robots") or ()):
            t = v.get("exact_time_ms", v.get("time_ms"))
            return None if t is None else round(float(t), 3)
    return None


def _program_collision_of(run: ProgramRun, rid: str) -> float | None:
    c = run.collision
    return round(c.time, 3) if c is not None and rid in c.robots else None


def _same_event(sc: Scenario, trace: Trace, run: ProgramRun) -> dict[str, Any]:
    """Does the program show the model's violation: same property, same robots, and for a
    collision a contact time within the stated tolerance?"""
    first = trace.violations[0] if trace.violations else None
    if first is None:
        return {"same": False, "reason": "the trace shows no violation"}
    prop = str(first.get("property"))
    robots = sorted(str(r) for r in first.get("robots") or ())
    t_model = first.get("exact_time_ms", first.get("time_ms"))
    out: dict[str, Any] = {"property": prop, "robots": robots,
                           "model_ms": None if t_model is None else round(float(t_model), 3)}
    found = next((v for v in run.violations if v["property"] == prop
                  and sorted(v["robots"]) == robots), None)
    if found is None:
        other = [f"{v['property']} {'&'.join(v['robots'])} at {v['time_ms']} ms"
                 for v in run.violations]
        out.update(same=False, program_ms=None,
                   reason="the program does not show it" + (
                       f" (it shows {', '.join(other)})" if other else " (no violation)"))
        return out
    out["program_ms"] = found["time_ms"]
    if prop != "no_collision" or t_model is None or run.collision is None:
        out.update(same=True, reason="same property, same robots")
        return out
    c = run.collision
    a, b = c.pair
    rounding = max(move_rounding_ms(sc, run, k, c.time) for k in (a, b))
    slack = _disc_slack_ms(sc, run, a, b, c.time)
    tol = rounding + slack
    delta = c.time - float(t_model)
    out.update(delta_ms=round(delta, 3), tolerance_ms=round(tol, 3),
               rounding_ms=round(rounding, 3), geometry_ms=round(slack, 3),
               kind_program=c.kind, kind_model=first.get("kind"),
               distance_program_m=round(c.distance_m, 4))
    out["same"] = abs(delta) <= tol + 1e-6
    out["reason"] = ("same pair, contact time within tolerance" if out["same"] else
                     f"same pair, but the contact is {delta:+.1f} ms off (tolerance {tol:.1f} ms)")
    return out


def _disc_slack_ms(sc: Scenario, run: ProgramRun, a: int, b: int, t: float) -> float:
    """Time the pair takes, at its closing speed at the contact, to go from the footprints'
    farthest possible touching distance (their circumradii) to the model's disc distance."""
    ra, rb = sc.robots[a], sc.robots[b]
    disc_d = disc.collision_distance(ra.width, ra.collision_margin, rb.width, rb.collision_margin)
    far = math.hypot(ra.length, ra.width) / 2 + math.hypot(rb.length, rb.width) / 2
    ma, mb = motion_at(run.robots[a].motions, t), motion_at(run.robots[b].motions, t)
    va, vb = ma.velocity(), mb.velocity()
    pa, pb = ma.pose(t), mb.pose(t)
    rx, ry = pb[0] - pa[0], pb[1] - pa[1]
    dist = math.hypot(rx, ry)
    vx, vy = vb[0] - va[0], vb[1] - va[1]
    closing = -(rx * vx + ry * vy) / dist if dist > 1e-12 else math.hypot(vx, vy)
    if closing <= 1e-9:
        return 0.0
    return max(0.0, far - disc_d) / closing


def _divergence(sc: Scenario, view: TraceView,
                mdec: dict[str, list[Decision]], pdec: dict[str, list[Decision]],
                run: ProgramRun, end: float) -> dict[str, Any] | None:
    """The first decision (in time) where the two runs part, with the reason."""
    best: tuple[float, int, int, Decision | None, Decision | None] | None = None
    for k, spec in enumerate(sc.robots):
        # a decision the other run would make a few ms later, past its end, is not missing:
        # compare up to the end less the drift the move rounding allows
        cut = end - move_rounding_ms(sc, run, k) - 1.0
        ms = [d for d in mdec.get(spec.id, []) if d.time <= cut]
        ps = [d for d in pdec.get(spec.id, []) if d.time <= cut]
        for i in range(max(len(ms), len(ps))):
            m = ms[i] if i < len(ms) else None
            p = ps[i] if i < len(ps) else None
            if m is not None and p is not None and (m.kind, m.cell, m.to) == (p.kind, p.cell, p.to):
                continue
            t = min(d.time for d in (m, p) if d is not None)
            if best is None or t < best[0]:
                best = (t, k, i, m, p)
            break
    if best is None:
        return None
    t, k, i, m, p = best
    rid = sc.robots[k].id
    why = _why(sc, view, run, k, m, p)
    return {"robot": rid, "decision": i + 1, "time_ms": round(t, 3),
            "model": None if m is None else m.text(), "program": None if p is None else p.text(),
            "why": why}


def _why(sc: Scenario, view: TraceView, run: ProgramRun, k: int,
         m: Decision | None, p: Decision | None) -> str:
    rid = sc.robots[k].id
    if m is None or p is None:
        side = "model" if p is None else "program"
        return f"the {side} run has no such decision: its run ended or went another way first"
    kinds = {m.kind, p.kind}
    if kinds == {"move", "wait"}:
        ids = [r.id for r in sc.robots]
        # the lane of the move one side made and the other waited for
        lane = m.lane or _lane_for(sc, k, m if m.to is not None else p)
        record = view.tracks[k].record_at(m.time)
        in_lane_model = [(ids[j], c) for j, c in enumerate(record) if c is not None and c in lane]
        prec = run.robots[k].record_at(p.time)
        parts = []
        if m.kind == "wait":
            who = ", ".join(f"{j} at ({c[0]},{c[1]})" for j, c in in_lane_model) or "a robot"
            parts.append(f"the model's record of {rid} has {who} in the lane of its move")
            for name, _ in in_lane_model:
                parts.append(_program_view(sc, run, k, ids.index(name), prec))
        else:
            hits = sorted({c for c in (prec.cells if prec else ()) if c in lane})
            owners = [ids[j] for j, cells in (prec.seen.items() if prec else ())
                      if any(c in lane for c in cells)]
            parts.append(f"the program's laser ({rid}'s scan at "
                         f"{prec.time if prec else 0:.0f} ms) returned "
                         f"{', '.join(f'({c[0]},{c[1]})' for c in hits)} in the lane"
                         + (f", from {', '.join(owners)}" if owners else ""))
            for name in owners:
                j = ids.index(name)
                c = record[j] if j < len(record) else None
                parts.append(f"the model's record has {name} "
                             + ("unseen" if c is None else f"at ({c[0]},{c[1]}), outside the lane")
                             + " (the model records one cell per robot: the one it is nearer; "
                             "a ray hits the robot's body, which can reach into the next cell)")
        return "; ".join(parts)
    if m.kind == p.kind and m.cell == p.cell:
        return f"same decision, other target: model {m.text()}, program {p.text()} (another route)"
    return f"model: {m.text()}; program: {p.text()}"


def _lane_for(sc: Scenario, k: int, d: Decision) -> tuple[Cell, ...]:
    r = sc.robots[k]
    res = sc.map.resolution
    if d.to is None:
        return ()
    head = disc.heading_of(d.to[0] - d.cell[0], d.to[1] - d.cell[1])
    offsets = disc.lane_offsets(head, res, r.length, r.width, r.safe_margin, r.stop_zone)
    return tuple((d.cell[0] + dx, d.cell[1] + dy) for dx, dy in offsets)


def _program_view(sc: Scenario, run: ProgramRun, k: int, j: int,
                  rec: ScanRecord | None) -> str:
    """What the program's last scan made of robot j, and why a ray missed it if it did."""
    rid, jid = sc.robots[k].id, sc.robots[j].id
    if rec is None:
        return f"{rid} had not scanned yet in the program"
    cells = rec.seen.get(j, frozenset())
    if cells:
        where = ", ".join(f"({c[0]},{c[1]})" for c in sorted(cells))
        return (f"the program's scan at {rec.time:.0f} ms hit {jid} in {where}, none in the lane "
                "(the program moves a fraction of a ms apart from the model's tables, so the "
                "robots stood elsewhere at the scan)")
    ma, mb = motion_at(run.robots[k].motions, rec.time), motion_at(run.robots[j].motions, rec.time)
    pa, pb = ma.pose(rec.time), mb.pose(rec.time)
    dist = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
    bearing = math.degrees((math.atan2(pb[1] - pa[1], pb[0] - pa[0]) - pa[2] + math.pi)
                           % (2 * math.pi) - math.pi)
    if abs(bearing) > sc.laser.fov / 2:
        reason = f"outside the {sc.laser.fov:g} deg field of view (bearing {bearing:.0f} deg)"
    elif dist > sc.laser.max_range:
        reason = f"out of range ({dist:.2f} m)"
    else:
        reason = (f"{dist:.2f} m away at bearing {bearing:.0f} deg: hidden behind a wall or "
                  "another robot, or between two rays")
    return f"no ray of {rid}'s scan at {rec.time:.0f} ms hit {jid}: {reason}"
