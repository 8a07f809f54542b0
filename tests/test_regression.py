"""Every expected verdict of tests/regression.expect, through the real command line.

One line of the file is one (scenario, property, engine, verdict); the cases of a
scenario and engine run as one `tamodel bmc|prove` command, in-process. See
tools/regression.py (it runs the same check by hand, and prints the table afresh).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("regression", ROOT / "tools" / "regression.py")
assert _spec is not None and _spec.loader is not None
regression = importlib.util.module_from_spec(_spec)
sys.modules["regression"] = regression
_spec.loader.exec_module(regression)

CASES = regression.expected()
GROUPS = regression.groups(CASES)


def test_the_regression_file_is_well_formed() -> None:
    from tamodel.scenario import PROPERTIES

    assert len(CASES) >= 100
    for (scenario, prop, engine), verdict in CASES.items():
        assert (ROOT / "scenarios" / f"{scenario}.yaml").is_file(), scenario
        assert prop in PROPERTIES, prop
        assert engine in ("explicit", "z3", "search", "prove-invariant", "prove-explicit")
        assert verdict in ("holds", "proved", "violated", "unknown"), verdict
        assert verdict != "unknown", "an unknown is not a regression fact: drop the line"


@pytest.mark.parametrize("scenario, engine", sorted(GROUPS), ids=lambda x: str(x))
def test_verdicts_are_as_expected(scenario: str, engine: str, tmp_path: Path) -> None:
    props = GROUPS[(scenario, engine)]
    got = regression.run_group(scenario, engine, props, tmp_path)
    want = {p: CASES[(scenario, p, engine)] for p in props}
    assert got == want
