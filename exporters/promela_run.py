"""Running SPIN on an exported model: spin -a, gcc, pan per property, pan's report read.

`tamodel spin` and the tests share this. One `pan` is compiled per model and checks
any property through `-N NAME` (exporters/promela.py prints one `ltl` per property);
no_livelock needs the model without absolute time (`-DUNBOUNDED`), a second `pan`,
searched for acceptance cycles (`-a`). pan exits 0 even when it finds an error, so
the verdict is read from its line `errors: N`, never from the exit code; a search cut
short (depth limit, memory, time) is `unknown`, never `holds`.

Compile choices (reported with the result): `-DSAFETY` for the bounded model (its
claims are all safety claims); `-DVECTORSZ` when the state vector estimate exceeds
pan's default 1024 bytes; `-DCOLLAPSE` (state compression) when it exceeds 256 bytes;
`-DMEMLIM` always, so a search ends with "out of memory" instead of swapping;
`-DBITSTATE` only on request (a partial search: "no violation found" is then
`unknown`, a violation is still real, since it is replayed).

Compiling pan is most of a small check's time (0.5-1 s of gcc against milliseconds of
search). With TAMODEL_PAN_CACHE set to a directory, a compiled pan is kept there under
the SHA-256 of everything gcc reads (the files spin -a wrote, the command line, the
compiler's path and version) and reused when all of it is the same: the same input to
the same compiler, so the same verifier. The test suite sets it (tests/conftest.py);
unset, every check compiles.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exporters.promela import PromelaModel, export_promela
from exporters.spin_trail import trail_verdict
from tamodel.engines.results import CheckResult, PropertyVerdict
from tamodel.model.model import Model

MEMLIM_MB = 2048
MAX_DEPTH = 300_000  # pan -m: steps on one path (an instant is a few dozen steps)
HASH_BITS = 20  # pan -w: 2^20 hash slots (8 MB); a fuller table is slower, never wrong
CC_OPT = "-O1"  # gcc -O1 compiles in a third of -O2's time; pan is nearly as fast
SAFETY = ("no_collision", "in_free_space", "no_stuck", "all_reach")
PAN_CACHE_ENV = "TAMODEL_PAN_CACHE"
PAN_CACHE_KEEP = 400  # compiled verifiers kept (about 250 KB each); the oldest go first


class ToolMissing(Exception):
    """spin or gcc is not on PATH (a setup problem the user fixes: exit 2)."""


@dataclass
class PanRun:
    """What one pan search reported."""

    claim: str
    errors: int
    states: int
    transitions: int
    depth: int
    memory_mb: float
    seconds: float
    complete: bool  # the search was not cut short (depth, memory, time)
    why: str = ""
    output: str = ""


@dataclass
class SpinResult:
    result: CheckResult
    runs: list[PanRun] = field(default_factory=list)
    flags: dict[str, list[str]] = field(default_factory=dict)  # pan binary -> gcc -D flags


def require_tools() -> tuple[str, str]:
    spin, gcc = shutil.which("spin"), shutil.which("gcc")
    if spin is None:
        raise ToolMissing("spin is not installed: install the Debian/Ubuntu package `spin` "
                          "(apt-get install spin), or put spin on PATH")
    if gcc is None:
        raise ToolMissing("gcc is not installed (SPIN compiles its verifier with it): "
                          "install the package `gcc` (apt-get install gcc)")
    return spin, gcc


def compile_flags(pm: PromelaModel, unbounded: bool, bitstate: bool) -> list[str]:
    flags = [f"-DMEMLIM={MEMLIM_MB}"]
    if not unbounded:
        flags.append("-DSAFETY")
    if pm.state_bytes > 1024 - 64:
        flags.append(f"-DVECTORSZ={1024 * (pm.state_bytes // 1024 + 2)}")
    if bitstate:
        flags.append("-DBITSTATE")
    elif pm.state_bytes > 256:
        flags.append("-DCOLLAPSE")
    return flags


def build_pan(pm: PromelaModel, workdir: Path, unbounded: bool, bitstate: bool,
              timeout: float, cc_opt: str = CC_OPT) -> tuple[Path, list[str]]:
    """Write model.pml in `workdir`, run spin -a and gcc; the pan binary and its flags."""
    spin, gcc = require_tools()
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "model.pml").write_text(pm.text)
    cmd = [spin] + (["-DUNBOUNDED"] if unbounded else []) + ["-a", "model.pml"]
    _run(cmd, workdir, timeout, "spin -a")
    flags = compile_flags(pm, unbounded, bitstate)
    _compile([gcc, cc_opt, "-w", *flags, "-o", "pan", "pan.c"], workdir, timeout)
    return workdir / "pan", [cc_opt, *flags]


@functools.cache
def _compiler_identity(gcc: str) -> str:
    """The compiler's resolved path and full version: part of a cached verifier's key."""
    done = subprocess.run([gcc, "-dumpfullversion", "-dumpmachine"], capture_output=True,
                          text=True, check=False)
    return f"{os.path.realpath(gcc)}\n{done.stdout}"


def _compile(cmd: list[str], workdir: Path, timeout: float) -> None:
    """gcc, or the verifier compiled before from the same input (TAMODEL_PAN_CACHE)."""
    where = os.environ.get(PAN_CACHE_ENV)
    if not where:
        _run(cmd, workdir, timeout, "gcc")
        return
    key = hashlib.sha256(_compiler_identity(cmd[0]).encode())
    key.update("\0".join(cmd[1:]).encode())
    for f in sorted(workdir.iterdir()):  # what spin -a wrote: pan.c and what it includes
        if f.is_file() and f.name not in ("pan", "model.pml", "model.pml.trail"):
            key.update(f"\0{f.name}\0".encode())
            key.update(f.read_bytes())
    cache = Path(where)
    hit = cache / key.hexdigest()
    try:
        shutil.copy2(hit, workdir / "pan")
        os.utime(hit)  # recently used: kept by the pruning below
        return
    except OSError:  # not there (or pruned by another process meanwhile): compile
        pass
    _run(cmd, workdir, timeout, "gcc")
    try:
        cache.mkdir(parents=True, exist_ok=True)
        part = cache / f".{hit.name}.{os.getpid()}"
        shutil.copy2(workdir / "pan", part)
        os.replace(part, hit)  # atomic: a concurrent reader sees all of it or nothing
        kept = sorted(cache.iterdir(), key=lambda f: f.stat().st_mtime)
        for old in kept[:-PAN_CACHE_KEEP]:
            old.unlink(missing_ok=True)
    except OSError:
        pass  # a cache that cannot be written costs a compile next time, nothing else


def _run(cmd: list[str], cwd: Path, timeout: float, what: str) -> str:
    try:
        done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                              check=False)
    except subprocess.TimeoutExpired:
        raise TimeoutError(f"{what} took longer than {timeout:.0f} s") from None
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"{what} failed (exit {done.returncode}): " + " | ".join(tail))
    return done.stdout


def _number(pattern: str, text: str, cast: type = int, default: Any = 0) -> Any:
    m = re.search(pattern, text)
    return cast(m.group(1)) if m else default


def parse_pan(claim: str, text: str) -> PanRun:
    """pan's report: errors, states, transitions, depth, memory, time, and whether the
    search was complete."""
    errors = _number(r"errors: (\d+)", text, int, -1)
    why = ""
    if errors < 0:
        why = "pan printed no result"
    elif "max search depth too small" in text:
        why = f"the search depth limit (-m{MAX_DEPTH}) was reached"
    elif "out of memory" in text or "reached -DMEMLIM bound" in text:
        why = f"pan ran out of memory (-DMEMLIM={MEMLIM_MB} MB)"
    elif "VECTORSZ" in text and "too small" in text:
        why = "pan's state vector limit (VECTORSZ) was too small"
    return PanRun(
        claim=claim,
        errors=errors,
        states=_number(r"(\d+) states, stored", text),
        transitions=_number(r"(\d+) transitions", text),
        depth=_number(r"depth reached (\d+)", text),
        memory_mb=_number(r"([\d.]+)\s+total actual memory usage", text, float, 0.0),
        seconds=_number(r"elapsed time ([\d.e+-]+) seconds", text, float, 0.0),
        complete=not why,
        why=why,
        output=text,
    )


def run_pan(pan: Path, claim: str, acceptance: bool, timeout: float) -> PanRun:
    trail = pan.parent / "model.pml.trail"
    trail.unlink(missing_ok=True)
    cmd = [str(pan), f"-m{MAX_DEPTH}", f"-w{HASH_BITS}", "-N", claim]
    cmd += ["-a"] if acceptance else []
    t0 = time.monotonic()
    try:
        done = subprocess.run(cmd, cwd=pan.parent, capture_output=True, text=True,
                              timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return PanRun(claim, -1, 0, 0, 0, 0.0, time.monotonic() - t0, False,
                      f"timeout after {timeout:.0f} s")
    run = parse_pan(claim, done.stdout + done.stderr)
    if not run.seconds:
        run.seconds = time.monotonic() - t0
    return run


def replay_text(pan: Path, claim: str, acceptance: bool, timeout: float) -> str:
    """`./pan -r`: the trail replayed by the verifier (it runs the c_code tables)."""
    cmd = [str(pan), "-r", f"-m{MAX_DEPTH}", "-N", claim] + (["-a"] if acceptance else [])
    done = subprocess.run(cmd, cwd=pan.parent, capture_output=True, text=True,
                          timeout=timeout, check=False)
    return done.stdout


def spin_check(model: Model, properties: list[str], workdir: Path, timeout: float = 600.0,
               bitstate: bool = False, pm: PromelaModel | None = None,
               cc_opt: str = CC_OPT) -> SpinResult:
    """Decide `properties` with SPIN: verdicts in the engines' CheckResult, with each
    counterexample replayed by the interpreter."""
    t0 = time.monotonic()
    deadline = t0 + timeout
    pm = pm or export_promela(model)
    out = SpinResult(CheckResult({}, 0, model.horizon, True, "spin"))
    verdicts: dict[str, PropertyVerdict] = {}

    def left() -> float:
        return max(1.0, deadline - time.monotonic())

    bounded = [p for p in properties if p != "no_livelock"]
    if bounded:
        pan, flags = build_pan(pm, workdir / "bounded", False, bitstate, left(), cc_opt)
        out.flags["bounded"] = flags
        safety = [p for p in bounded if p in SAFETY and p != "all_reach"]
        todo = list(bounded)
        model_safety = [n for n in pm.properties if n in SAFETY and n != "all_reach"]
        if len(safety) > 1 and sorted(safety) == sorted(model_safety):
            first = run_pan(pan, "safety", False, left())
            out.runs.append(first)
            if first.errors == 0 and first.complete and not bitstate:
                for p in safety:
                    verdicts[p] = _holds(p, first, False)
                todo = [p for p in todo if p not in safety]
        for p in todo:
            run = run_pan(pan, p, False, left())
            out.runs.append(run)
            verdicts[p] = _verdict(model, pm, p, run, pan, False, bitstate, left())
    if "no_livelock" in properties:
        pan, flags = build_pan(pm, workdir / "unbounded", True, bitstate, left(), cc_opt)
        out.flags["unbounded"] = flags
        run = run_pan(pan, "no_livelock", True, left())
        out.runs.append(run)
        verdicts["no_livelock"] = _verdict(model, pm, "no_livelock", run, pan, True, bitstate,
                                           left())
    res = out.result
    res.properties = {p: verdicts[p] for p in properties}
    res.covered = all(r.complete for r in out.runs) and not bitstate
    res.elapsed_s = time.monotonic() - t0
    res.depth = max((r.depth for r in out.runs), default=0)
    res.stopped = next((r.why for r in out.runs if r.why), "")
    res.stats = {
        "states": sum(r.states for r in out.runs),
        "transitions": sum(r.transitions for r in out.runs),
        "memory_mb": max((r.memory_mb for r in out.runs), default=0.0),
        "pan_s": round(sum(r.seconds for r in out.runs), 3),
        "runs": [{"claim": r.claim, "errors": r.errors, "states": r.states,
                  "transitions": r.transitions, "depth": r.depth, "memory_mb": r.memory_mb,
                  "seconds": r.seconds} for r in out.runs],
        "flags": out.flags,
        "table_entries": pm.table_entries,
        "state_vector_estimate": pm.state_bytes,
    }
    return out


def _holds(p: str, run: PanRun, unbounded: bool) -> PropertyVerdict:
    if unbounded:
        return PropertyVerdict(p, "proved", run.depth, "forever",
                               detail=f"SPIN: no cycle without progress, {run.states} states")
    return PropertyVerdict(p, "holds", run.depth, "horizon",
                           detail=f"SPIN: every run explored up to the horizon, "
                           f"{run.states} states")


def _verdict(model: Model, pm: PromelaModel, p: str, run: PanRun, pan: Path, unbounded: bool,
             bitstate: bool, timeout: float) -> PropertyVerdict:
    if run.errors > 0:
        horizon = 10**9 if unbounded else model.horizon
        return trail_verdict(model, pm, p, replay_text(pan, p, unbounded, timeout), run.depth,
                             horizon)
    if not run.complete:
        return PropertyVerdict(p, "unknown", run.depth, "depth", detail=f"SPIN: {run.why}")
    if bitstate:
        return PropertyVerdict(p, "unknown", run.depth, "depth",
                               detail=f"SPIN bitstate search (partial): no violation in "
                               f"{run.states} states")
    return _holds(p, run, unbounded)
