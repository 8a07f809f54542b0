"""The closest approach of the two moves in a collision report (issue 10), against sampling."""

from __future__ import annotations

import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from tamodel.properties import Motion, motions_closest_approach
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, RandomChooser
from tamodel.system import build_system

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
F = Fraction


def at(m: Motion, t: Fraction) -> tuple[Fraction, Fraction]:
    """Position of a motion t ms from now: moving for its time, then standing."""
    (px, py), (vx, vy), left = m
    s = min(t, left)
    return px + vx * s, py + vy * s


def dist2(a: Motion, b: Motion, t: Fraction) -> Fraction:
    (ax, ay), (bx, by) = at(a, t), at(b, t)
    return (ax - bx) ** 2 + (ay - by) ** 2


def _float_dist2(a: Motion, b: Motion, ts: np.ndarray) -> np.ndarray:
    """dist2 at many times at once, in floats (the sampling side of the comparison)."""
    def where(m: Motion) -> tuple[np.ndarray, np.ndarray]:
        (px, py), (vx, vy), dur = m
        t = np.minimum(ts, float(dur))
        return float(px) + float(vx) * t, float(py) + float(vy) * t

    (ax, ay), (bx, by) = where(a), where(b)
    out: np.ndarray = (ax - bx) ** 2 + (ay - by) ** 2
    return out


def test_two_crossings_meet_in_one_cell() -> None:
    # a moves east into (1,0) over 100 ms, b north into (1,0) over 200 ms, from 0.5 ms apart
    a: Motion = ((F(0), F(0)), (F(1, 100), F(0)), F(100))
    b: Motion = ((F(1), F(-1)), (F(0), F(1, 200)), F(200))
    t, d2 = motions_closest_approach(a, b)
    samples = [F(k, 4) for k in range(0, 4 * 300)]
    best = min(dist2(a, b, s) for s in samples)
    assert d2 <= best
    assert d2 == dist2(a, b, t)
    # a stands in (1,0) from 100 ms on and b drives into it at 200 ms: distance 0 then
    assert d2 == 0 and t == 200


def test_standing_robots_keep_their_distance() -> None:
    a: Motion = ((F(0), F(0)), (F(0), F(0)), F(0))
    b: Motion = ((F(3), F(4)), (F(0), F(0)), F(0))
    assert motions_closest_approach(a, b) == (0, 25)


def test_against_dense_sampling() -> None:
    rng = random.Random(11)
    for _ in range(300):
        def motion() -> Motion:
            p = (F(rng.randint(-3, 3)), F(rng.randint(-3, 3)))
            d = (rng.randint(-1, 1), rng.randint(-1, 1))
            dur = rng.randint(1, 400)
            return p, (F(d[0], dur), F(d[1], dur)), F(rng.randint(0, dur))

        a, b = motion(), motion()
        t, d2 = motions_closest_approach(a, b)
        assert d2 == dist2(a, b, t)  # the reported time is where that distance is
        horizon = float(max(a[2], b[2]) + 5)
        samples = np.linspace(0.0, horizon, 2001)  # in floats: 600,000 samples in all
        near = _float_dist2(a, b, samples)
        assert near.min() >= float(d2) - 1e-9
        # and sampling comes close to it from above: the minimum is attained, not a bound
        assert near.min() - float(d2) < 0.01


def test_negative_time_is_rejected() -> None:
    with pytest.raises(ValueError):
        motions_closest_approach(((F(0), F(0)), (F(0), F(0)), F(-1)),
                                 ((F(0), F(0)), (F(0), F(0)), F(0)))


@pytest.mark.xdist_group("thesis-working-noisy")  # the worker that builds it
def test_collision_report_names_contact_and_closest_approach() -> None:
    """A noisy thesis collision (seed 1): the contact is at the limit, the moves go closer."""
    sc = load_scenario(SCENARIOS / "thesis-working-noisy.yaml")
    run = Interpreter(build_system(sc).model).run(RandomChooser(1))
    hits = [v for v in run.violations if v.property == "no_collision"]
    assert hits
    v = hits[0]
    assert v.closest_m is not None and v.closest_time_ms is not None
    assert v.exact_time_ms is not None and v.distance_m is not None
    assert v.closest_m <= v.distance_m < 0.2 + 1e-9
    assert v.closest_time_ms >= v.exact_time_ms
    assert "first contact at" in v.detail and "closest approach of the two moves" in v.detail
    data = v.to_json()
    assert data["closest_m"] == round(v.closest_m, 4)
