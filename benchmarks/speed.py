"""Speed to the first answer: compile time, warm time and the cost of a point, job by job.

Every row runs in fresh processes with a private, empty persistent compilation
cache (``RODNET_JAX_CACHE`` set to a new directory), as on a fresh machine:

* ``empty s``: wall time of the job's first run in a new process with the empty cache
  (for command-line rows: the whole command, imports included);
* ``compile s``: that first run minus the warm median (in-process rows);
* ``warm s``: median of ``--repeat`` further runs in the same process;
* ``cache s``: the same command in another new process once the cache is filled
  (command-line rows);
* ``points``, ``calls``, ``newton``: accepted points of all branches, calls of the
  continuation step kernel (one corrector each) and Newton iterations in them;
* ``result``: what the job computes (branch points in degrees) and, with ``--refine``,
  its change against a run at twice the shooting resolution (8 segments, 16 steps).

The goal of each row (issue 20) is printed beside it. AUTO-07P is timed beside the
bigon and 6-ring rows when ``auto`` is on the PATH (``../shared/anchors/auto07p/``
says how to build it); otherwise the table says it is not installed.

``--long`` adds the rows that take minutes each: the 15-ring all-I folding cascade
(``rodnet.studies.fifteen.fold_cascade``, 1+ ... 7-, switching included; empty cache, then once
more in the same process: warm) and notebook 04 (design) executed as the tests execute it, from
an empty cache; ``--suite`` the default test suite (``python -m pytest -q``) from an empty cache.

Run:  python benchmarks/speed.py [--quick] [--long] [--suite] [--repeat 3] [--refine] [--json FILE]
      (--quick: the bigon and demo rows, about 2 minutes on 2 cores; all rows about 10;
      --long about 10 more, --suite about 10 more)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))

# In-process jobs: one Python snippet per row, run in a new process with an empty cache. It
# defines job() -> dict (points, and what it found) and is timed once cold, then `repeat` times.
_PRELUDE = """
import json, math, statistics, sys, time
import numpy as np
from continuation.kernels import kernels_for
from rodnet.scenes import build_scene
from rodnet.study import DEFAULT_OPTIONS, trace_tree

STATS = {"calls": 0, "newton": 0}

def counted(problem, param):
    k = kernels_for(problem, param)
    if getattr(k.step, "_counted", False):
        return
    step = k.step
    def wrapper(*args, **kwargs):
        c, a = step(*args, **kwargs)
        STATS["calls"] += 1
        STATS["newton"] += int(c.iterations)
        return c, a
    wrapper._counted = True
    k.step = wrapper

def bps_deg(branches):
    return [round(math.degrees(sp.params[b.param]), 7) for b in branches for sp in b.specials("bp")]
"""

_JOBS = {
    "bigon": """
SEGMENTS, STEPS = {segments}, {steps}
scene = build_scene("bigon", w_over_t=2.0, **({{}} if SEGMENTS is None else dict(segments=SEGMENTS, steps=STEPS)))
counted(scene.problem, "gamma")
def job():
    br = trace_tree(scene, "gamma", math.radians(1), math.radians(180), progress=False)
    return {{"points": sum(len(b) for b in br), "bps": bps_deg(br)}}
""",
}
_RING = """
scene = build_scene("ring", n=6, w_over_t=8.0, cells={cells!r})
counted(scene.problem, "gamma")
def job():
    br = trace_tree(scene, "gamma", math.radians({lo}), math.radians({hi}), progress=False)
    return {{"points": sum(len(b) for b in br), "bps": bps_deg(br)}}
"""
_JOBS["ring_IIIIII"] = _RING.format(cells="IIIIII", lo=1, hi=180)
_JOBS["ring_three_loop"] = _RING.format(cells="three-loop", lo=30, hi=70)

_TIMER = """
t0 = time.perf_counter(); first = job(); cold = time.perf_counter() - t0
calls, newton = STATS["calls"], STATS["newton"]
warm = []
for _ in range({repeat}):
    t0 = time.perf_counter(); job(); warm.append(time.perf_counter() - t0)
print("RESULT " + json.dumps({{"cold": cold, "warm": statistics.median(warm), "calls": calls, "newton": newton, **first}}))
"""

GOALS = {
    "bigon": "warm <= 0.2 s; rodnet trace <= 3 s (cache), <= 10 s (empty)",
    "demo": "empty cache <= 20 s",
    "ring_IIIIII": "warm <= 0.6 s",
    "ring_three_loop": "warm <= 0.5 s",
    "locus": "empty cache <= 15 s in all",
    "design": "empty cache <= 20 s, cache <= 5 s",
    "cascade": "warm <= 90 s",
    "notebook04": "<= 5 min",
    "suite": "<= 8 min from an empty cache",
}

_CASCADE = """
import json, math, time
from rodnet.studies.fifteen import fold_cascade
walls, points = [], None
for _ in range(2):
    t0 = time.perf_counter(); c = fold_cascade(); walls.append(time.perf_counter() - t0)
    points = {k: round(v, 7) for k, v in c.points_deg().items()}
print("RESULT " + json.dumps({"cold": walls[0], "warm": walls[1], "points": points}))
"""

_NOTEBOOK = """
import sys, tempfile, time
import nbclient, nbformat
nb = nbformat.read(sys.argv[1], as_version=4)
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    nbclient.NotebookClient(nb, kernel_name="python3", timeout=1800, allow_errors=False,
                            resources={"metadata": {"path": tmp}}).execute()
    print(f"RESULT {time.perf_counter() - t0}")
"""


def _env(cache: str) -> dict:
    return {**os.environ, "RODNET_JAX_CACHE": cache, "JAX_PLATFORMS": "cpu"}


def _result(code: str, cache: str, what: str, *args: str):
    """Run the Python snippet ``code`` (with ``args``) in a new process with the cache ``cache``;
    the JSON after its ``RESULT `` line, and the process's wall time."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *args], env=_env(cache), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed:\n{proc.stderr[-3000:]}")
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    return json.loads(line[len("RESULT "):]), wall


def _python_row(name: str, repeat: int, cache: str, **fmt) -> dict:
    code = _PRELUDE + (_JOBS[name].format(**fmt) if fmt else _JOBS[name]) + _TIMER.format(repeat=repeat)
    out, wall = _result(code, cache, f"row {name}")
    out["process_s"] = wall
    return out


def _cli(args: list[str], cache: str, cwd: str) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "rodnet.cli", *args], env=_env(cache), cwd=cwd,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"rodnet {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return wall


def _auto_note() -> str:
    return "AUTO-07P: " + ("on the PATH (not yet driven by this script)" if shutil.which("auto")
                           else "not installed (auto not on the PATH)")


def _long_rows(tmp: str, suite: bool) -> list[dict]:
    """The cascade and notebook 04 (and with ``suite`` the test suite), each from its own empty cache."""
    rows = []
    r, _ = _result(_CASCADE, os.path.join(tmp, "c-cascade"), "the cascade")
    rows.append({"job": "15-ring all-I cascade 1+ ... 7- (fold_cascade)", "key": "cascade", "empty_s": r["cold"],
                 "compile_s": r["cold"] - r["warm"], "warm_s": r["warm"],
                 "result": ", ".join(f"{k} {v:.7f}" for k, v in r["points"].items())})
    notebook = os.path.join(os.path.dirname(HERE), "notebooks", "04_design.ipynb")
    wall, _ = _result(_NOTEBOOK, os.path.join(tmp, "c-nb04"), "notebook 04", notebook)
    rows.append({"job": "notebook 04 (design), executed", "key": "notebook04", "empty_s": wall})
    if not suite:
        return rows
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q"], env=_env(os.path.join(tmp, "c-suite")),
                          cwd=os.path.dirname(HERE), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    summary = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-300:]
    rows.append({"job": "default test suite (python -m pytest -q)", "key": "suite", "empty_s": wall,
                 "result": summary})
    return rows


def measure(quick: bool, repeat: int, refine: bool, long: bool = False, suite: bool = False) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        # the bigon branch, in Python and from the command line
        cache = os.path.join(tmp, "c-bigon")
        r = _python_row("bigon", repeat, cache, segments=None, steps=None)
        row = {"job": "bigon w/t=2, 1->180 deg", "key": "bigon", "empty_s": r["cold"], "compile_s": r["cold"] - r["warm"],
               "warm_s": r["warm"], "points": r["points"], "calls": r["calls"], "newton": r["newton"],
               "result": "bps " + ", ".join(f"{b:.7f}" for b in r["bps"])}
        if refine:
            fine = _python_row("bigon", 1, os.path.join(tmp, "c-fine"), segments=8, steps=16)
            n = min(len(fine["bps"]), len(r["bps"]))
            row["result"] += f"; max change vs (8, 16): {max(abs(a - b) for a, b in zip(r['bps'][:n], fine['bps'][:n])):.1e} deg"
        cache = os.path.join(tmp, "c-cli")
        args = ["trace", "bigon", "--w-over-t", "2", "--from", "1", "--to", "180"]
        empty = _cli(args + ["--out", os.path.join(tmp, "a.h5")], cache, tmp)
        warm_cache = _cli(args + ["--out", os.path.join(tmp, "b.h5")], cache, tmp)
        rows.append(row)
        rows.append({"job": "rodnet trace (same branch)", "key": "bigon", "empty_s": empty, "cache_s": warm_cache})
        empty = _cli(["demo", "--out", os.path.join(tmp, "demo")], os.path.join(tmp, "c-demo"), tmp)
        rows.append({"job": "rodnet demo", "key": "demo", "empty_s": empty})
        if quick:
            return rows
        for key, job in (("ring_IIIIII", "6-ring IIIIII w/t=8, 1->180 deg"),
                         ("ring_three_loop", "6-ring three-loop w/t=8, 30->70 deg")):
            r = _python_row(key, repeat, os.path.join(tmp, "c-" + key))
            rows.append({"job": job, "key": key, "empty_s": r["cold"], "compile_s": r["cold"] - r["warm"],
                         "warm_s": r["warm"], "points": r["points"], "calls": r["calls"], "newton": r["newton"],
                         "result": "bps " + ", ".join(f"{b:.7f}" for b in r["bps"])})
        cache = os.path.join(tmp, "c-locus")
        f = os.path.join(tmp, "locus.h5")
        t_trace = _cli(["trace", "bigon", "--w-over-t", "2", "--from", "40", "--to", "50", "--out", f], cache, tmp)
        t_locus = _cli(["locus", f, "--branch", "main", "--point", "B1", "--param2", "w_over_t",
                        "--from", "1", "--to", "10"], cache, tmp)
        rows.append({"job": "rodnet locus B1, w/t 1->10 (after a 40->50 trace)", "key": "locus",
                     "empty_s": t_trace + t_locus, "result": f"trace {t_trace:.1f} s + locus {t_locus:.1f} s"})
        cache = os.path.join(tmp, "c-design")
        code = ("from rodnet.studies.design import b1_at; r = b1_at(30.0); "
                "print(f\"w/t {r['w_over_t']:.6f} B1 {r['gamma_deg']:.6f} deg\")")
        walls = []
        for _ in range(2):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", code], env=_env(cache), capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                raise RuntimeError(f"design failed:\n{proc.stderr[-3000:]}")
        rows.append({"job": "design: B1 at 30 deg (b1_at)", "key": "design", "empty_s": walls[0], "cache_s": walls[1],
                     "result": proc.stdout.strip().splitlines()[-1]})
        if long or suite:
            rows.extend(_long_rows(tmp, suite))
    return rows


def table(rows: list[dict]) -> str:
    def f(v):
        return "-" if v is None else (f"{v:.2f}" if isinstance(v, float) else str(v))

    head = ["job", "empty s", "compile s", "warm s", "cache s", "points", "calls", "newton", "goal", "result"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["job"], f(r.get("empty_s")), f(r.get("compile_s")), f(r.get("warm_s")), f(r.get("cache_s")),
                 f(r.get("points")), f(r.get("calls")), f(r.get("newton")), GOALS.get(r["key"], ""), r.get("result", "")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the bigon and demo rows only")
    ap.add_argument("--long", action="store_true", help="also the cascade and notebook 04 rows")
    ap.add_argument("--suite", action="store_true", help="also the cascade, notebook 04 and test-suite rows")
    ap.add_argument("--repeat", type=int, default=3, help="warm runs per in-process row (median)")
    ap.add_argument("--refine", action="store_true", help="the bigon's branch points against (8 segments, 16 steps)")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    rows = measure(args.quick, args.repeat, args.refine, long=args.long, suite=args.suite)
    print(f"speed.py, {started}, {os.cpu_count()} cores, load average {load:.2f} at the start")
    print(table(rows))
    print(_auto_note())
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"started": started, "cores": os.cpu_count(), "load": load, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
