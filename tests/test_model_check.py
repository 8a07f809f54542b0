"""The static check of the model network (tamodel.model.check) and the model's own data.

Every bundled scenario's network must pass; a network broken by hand, one rule at a
time, must fail with a message that names the process, the edge and the rule.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from pathlib import Path

import pytest

from tamodel.model.check import NetworkError, check_network, clock_ceiling
from tamodel.model.expr import Clock, Const, Param, Sel, Table, Var
from tamodel.model.model import BadState, NoCollision
from tamodel.model.network import Assign, Edge, Network, Template
from tamodel.scenario import PROPERTIES
from tamodel.scenario_loader import load_scenario
from tamodel.system import RobotSystem, build_system

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted(p.stem for p in (ROOT / "scenarios").glob("*.yaml"))


@cache
def system(name: str) -> RobotSystem:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_network_passes_the_static_check(name: str) -> None:
    net = system(name).network
    check_network(net)
    ids = [e.id for t in net.templates for e in t.edges]
    assert len(ids) == len(set(ids)), "edge ids are unique across the network"
    timed = [e for t in net.templates for e in t.edges if not e.urgent]
    assert timed and all(e.label in ("turned", "half", "arrive", "scan") for e in timed)


def _with_edge(net: Network, template: str, label: str, **change: object) -> Network:
    """The network with the first `label` edge of `template` changed."""
    def fix(t: Template) -> Template:
        if t.name != template:
            return t
        j = next(k for k, e in enumerate(t.edges) if e.label == label)
        edges = list(t.edges)
        edges[j] = replace(edges[j], **change)  # type: ignore[arg-type]
        return replace(t, edges=tuple(edges))

    templates = tuple(fix(t) for t in net.templates)
    by_name = {t.name: t for t in templates}
    processes = tuple(replace(p, template=by_name[p.template.name]) for p in net.processes)
    return replace(net, templates=templates, processes=processes)


i = Param("i")
MC = Clock("mc", i)


@pytest.mark.parametrize("change, words", [
    ({"guard": (MC + 1).eq(Var("tturn", i))}, "clock mc outside a constraint"),
    ({"updates": (Assign(MC, Const(5)),)}, "set to a value other than 0"),
    ({"updates": (Assign(Var("head", i), MC),)}, "an assigned value reads a clock"),
    ({"guard": MC.eq(Var("tcross", i))}, "a timed edge needs a guard x == e and the invariant"),
    ({"guard": Var("go", i).eq(Sel("j"))}, "the guard reads a select variable"),
    ({"guard": Table("CROSS", Const(10**6)).eq(1)}, "CROSS[1000000] out of range"),
    ({"guard": Var("nosuch", i).eq(1)}, "nosuch is not declared"),
    ({"dst": "Nowhere"}, "location Nowhere does not exist"),
    ({"urgent": True}, "an urgent edge's guard reads a clock"),
])
def test_a_hand_broken_network_fails_with_a_clear_message(change: dict[str, object],
                                                          words: str) -> None:
    base = system("small-merge").network
    label = "start" if change.keys() & {"dst"} or "go" in str(change) else "turned"
    broken = _with_edge(base, "Mover", label, **change)
    with pytest.raises(NetworkError) as err:
        check_network(broken)
    message = str(err.value)
    assert words in message
    assert "Mover_east edge Mover.e" in message, message  # names the process and the edge


def test_duplicate_edge_ids_are_reported() -> None:
    net = system("small-merge").network
    mover = next(t for t in net.templates if t.name == "Mover")
    edges = tuple(replace(e, id="Mover.e0") for e in mover.edges)
    broken = _with_edge(net, "Mover", "start")
    broken = replace(broken, templates=tuple(
        replace(t, edges=edges) if t.name == "Mover" else t for t in broken.templates))
    with pytest.raises(NetworkError, match="edge ids not unique"):
        check_network(broken)


def test_edges_without_ids_get_unique_ones_and_urgency_from_their_guard() -> None:
    t = Template("T", (), "A", (Edge("A", "B", Var("x").eq(1)), Edge("B", "A", Clock("c").eq(3))),
                 priority=1)
    assert [e.id for e in t.edges] == ["T.e0", "T.e1"]
    assert [e.urgent for e in t.edges] == [True, False]


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_clock_ceiling_is_the_largest_constant_a_clock_is_compared_with() -> None:
    sys_ = system("thesis-working")
    net, sc = sys_.network, sys_.scenario
    crossing = max(net.table("CROSS").values) + sc.timing.jitter
    turning = max(net.table("TURN").values)
    assert clock_ceiling(net) == max(crossing, turning, sc.laser.rate)


def test_every_property_is_model_data_once() -> None:
    model = system("small-merge").model
    assert [p.name for p in model.properties] == list(PROPERTIES)
    stuck = model.prop("no_stuck")
    assert isinstance(stuck, BadState)
    assert [c.robot for c in stuck.cases] == list(model.robot_ids)
    collisions = model.prop("no_collision")
    assert isinstance(collisions, NoCollision)
    # every crossing of every route, both ways, one range of durations per crossing
    body = collisions.bodies[0]
    assert all(m.ms_lo == m.ms_hi for m in body.moves)  # no jitter in small-merge
    assert {(m.end, m.start) for m in body.moves} == {(m.start, m.end) for m in body.moves}


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_jitter_is_a_duration_range_not_a_move_per_millisecond() -> None:
    model = system("thesis-nonworking-noisy").model
    collisions = model.prop("no_collision")
    assert isinstance(collisions, NoCollision)
    moves = sum(len(b.moves) for b in collisions.bodies)
    assert all(m.ms_hi - m.ms_lo == 100 for b in collisions.bodies for m in b.moves)
    assert moves < 10_000  # was 422k move objects, one per millisecond of jitter
