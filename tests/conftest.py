"""Suite-wide set-up: one model build per scenario per worker, and the parallel schedule.

`python -m pytest -q` runs on pytest-xdist workers (pyproject.toml: `-n auto --dist
loadgroup --no-loadscope-reorder`), so the two costs that decide the wall time are
(a) how often a scenario's model is built and (b) whether a long test starts last;
two fixed costs are kept between runs, (c) bytecode and (d) compiled SPIN verifiers.

(a) `tamodel.system.build_system` keeps built models in a small LRU (16 entries, right
for a command). The suite walks the 32 bundled scenarios in several modules (the static
check, the UPPAAL export, the regression file, ...), so that LRU evicted every model
before its next use and each module rebuilt all of them. Here the LRU holds every
bundled scenario plus a worker's random draws (about 300 MB for all bundled models),
and every test parametrized by a bundled scenario joins that scenario's xdist group:
one worker builds it once and runs all of its tests.

(b) The work queue is handed out in collection order (no re-ordering by group size),
and the collection is sorted so that the long units come first (longest processing
time first): a long unit started at the end would leave the other workers idle.
`SLOW_FIRST` names them (CPU seconds per group measured on the 2-core machine,
docs/performance.md "Session 2026-12-17c"); everything else keeps pytest's order. The
order changes when the tests run, never what they check.

(c) and (d): below, at the imports and in pytest_configure.

(e) Garbage collection: the models kept by (a) are millions of long-lived objects, and
every full collection walked all of them again (measured: 20 s of collector time in the
two workers of one suite run, a tenth of it). After each test its garbage is collected
and what survives is frozen (`gc.freeze`: never walked again). A frozen object is still
freed when its last reference goes; only a cycle of frozen objects that a later test
drops stays until the session ends (the caches drop nothing).
"""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

# (c) Bytecode: with PYTHONDONTWRITEBYTECODE set (as in the development shells here),
# every worker recompiled every tamodel module and re-ran pytest's assertion rewriting
# of every test module on every run: 2.6 s of the 4.2 s collection per process. The
# suite writes bytecode as Python does by default, into the __pycache__ folders that
# .gitignore already ignores (before tamodel is imported below; test modules are
# imported after this file). Reading cached bytecode never changes what runs.
sys.dont_write_bytecode = False

import pytest  # noqa: E402

import tamodel.routes  # noqa: E402
import tamodel.system  # noqa: E402
from exporters.promela_run import PAN_CACHE_ENV  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = frozenset(p.stem for p in (ROOT / "scenarios").glob("*.yaml"))

tamodel.system.BUILD_CACHE_SIZE = 256
# The route trees' own cache (a case and its noisy variant share trees) must keep as
# many as the build cache, whose models hold their trees anyway (no memory added):
# with 8, a model kept here could hold trees that cache had forgotten, and its noisy
# variant, built later on the same worker, got new ones (test_frontend's sharing
# test failed so once the thesis-working group ran early on the same worker).
tamodel.routes.TREE_CACHE_SIZE = 256

# Groups (xdist_group names) and test node ids (file::function, without parameters)
# that take longest, longest first (durations measured on the 2-core machine, see
# docs/performance.md "Test-suite time"). A name not found is ignored.
SLOW_FIRST = (
    # gcc for 30 models when the SPIN verifier cache is cold (10 s warm)
    "tests/test_spin.py::test_spin_equals_explicit_on_30_random_scenarios",
    "z3-differential-1",
    "thesis-working",
    "thesis-nonworking-noisy",
    "warehouse-20",
    "z3-differential-0",
    "nav2-depot-10",
    "thesis-follow-noisy",
    "z3-differential-2",
    "warehouse-10-aisles",
    "tests/test_sweep.py::test_cluster_backends_give_the_local_results_point_by_point",
    "thesis-working-noisy",
    "thesis-nonworking",
    "small-follow-jitter",
    "random-32-32-10-n16",
    "movingai-8",
    "warehouse-10",
)
RANK = {name: k for k, name in enumerate(SLOW_FIRST)}


def pytest_configure(config: pytest.Config) -> None:
    """(d) Compiled SPIN verifiers are kept in pytest's cache folder between runs, by the
    SHA-256 of everything gcc reads (exporters/promela_run.py, TAMODEL_PAN_CACHE): gcc
    was two thirds of tests/test_spin.py. An empty TAMODEL_PAN_CACHE turns it off."""
    cache = getattr(config, "cache", None)  # absent with -p no:cacheprovider
    if cache is not None:
        os.environ.setdefault(PAN_CACHE_ENV, str(cache.mkdir("tamodel-pan")))


def scenario_group(item: pytest.Item) -> str | None:
    """The bundled scenario a parametrized test is about (its first such parameter)."""
    callspec = getattr(item, "callspec", None)
    if callspec is None:
        return None
    for value in callspec.params.values():
        if isinstance(value, str) and value in BUNDLED:
            return value
    return None


def group_of(item: pytest.Item) -> str | None:
    mark = item.get_closest_marker("xdist_group")
    if mark is not None:
        name = mark.args[0] if mark.args else mark.kwargs.get("name")
        return str(name)
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if group_of(item) is None:
            name = scenario_group(item)
            if name is not None:
                item.add_marker(pytest.mark.xdist_group(name))

    def rank(item: pytest.Item) -> int:
        group = group_of(item)
        if group is not None and group in RANK:
            return RANK[group]
        return RANK.get(item.nodeid.split("[")[0], len(RANK))

    items.sort(key=rank)  # stable: the order inside a group and among the rest is kept


def pytest_runtest_teardown(item: pytest.Item) -> None:
    """(e): the test's garbage collected, its survivors frozen (only the objects created
    since the last freeze are walked, so this costs what the test allocated)."""
    gc.collect()
    gc.freeze()
