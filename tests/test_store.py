"""Tests of continuation.store: exact round trips, file errors, and SIGKILL durability."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the package is used from the source tree
    sys.path.insert(0, str(ROOT))

from continuation.branch import Branch, Point, SpecialPoint  # noqa: E402
from continuation.store import (  # noqa: E402
    BranchWriter,
    StoreError,
    list_branches,
    load,
    open_for_resume,
    save_branch,
)

PARAMS = ("gamma", "w_over_t", "mu")
MEASURES = ("alpha", "energy")
TESTS = ("fold", "bp")
N_UNKNOWNS = 7


def bits(a) -> np.ndarray:
    """float64 data as uint64 bit patterns (so NaN == NaN and -0.0 != 0.0)."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64)


def assert_bits_equal(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(bits(a), bits(b))


def make_branch(seed: int, n_points: int, name: str | None = "planar") -> Branch:
    """A synthetic branch with random data, special float values and four kinds of special points."""
    rng = np.random.default_rng(seed)
    b = Branch(
        "gamma",
        PARAMS,
        MEASURES,
        N_UNKNOWNS,
        name=name,
        description={"scene": "bigon", "w_over_t": 2.0, "segments": [4, 4], "nested": {"steps": 12, "ok": True}},
        units={"gamma": "rad", "alpha": "rad"},
        options={"ds": 0.01, "max_points": 500, "bounds": [-1.5, 1.5], "label": "é"},
        parent="root",
        parent_point=4,
        status="failed: Newton did not converge at step 17",
    )
    for i in range(n_points):
        u = rng.standard_normal(N_UNKNOWNS)
        tangent = rng.standard_normal(N_UNKNOWNS + 1)
        if i == 1:
            u[0], u[1], tangent[2] = -0.0, np.inf, 5e-324  # signed zero, infinity, subnormal
        b.append(
            Point(
                u=u,
                params={"gamma": 0.1 * i + rng.random() * 1e-3, "w_over_t": 2.0, "mu": rng.standard_normal()},
                measures={"alpha": rng.standard_normal(), "energy": math.nan if i == 2 else rng.random()},
                tangent=tangent,
                step=0.0 if i == 0 else rng.random(),
                tests={"fold": rng.standard_normal(), "bp": rng.standard_normal()},
                stability=int(rng.integers(-1, 4)),
            )
        )

    def sp(kind, label, index, **kw):
        p = b.point(index)
        return SpecialPoint(kind, label, index, dict(p.params), dict(p.measures) | {"energy": 1.5}, **kw)

    if n_points >= 6:
        b.add_special(sp("fold", "F1", 2, info={"a": 0.25}))
        b.add_special(sp("bp", "B1", 3, multiplicity=2, info={"symmetry": "odd", "kernel": [1.0, -2.5], "tol": 1e-10}))
        b.add_special(sp("event", "E1", 4, info={"measure": "alpha", "value": 0.0}))
        b.add_special(sp("end", "END", n_points - 1, info={"reason": "bound gamma=" + "x" * 300}))
    return b


def assert_branch_equal(got: Branch, ref: Branch, name: str):
    assert got.name == name
    assert got.problem is None
    for attr in ("param", "param_names", "measure_names", "test_names", "n_unknowns", "description", "units",
                 "options", "parent", "parent_point", "status"):
        assert getattr(got, attr) == getattr(ref, attr), attr
    assert len(got) == len(ref)
    assert_bits_equal(got.u, ref.u)
    assert_bits_equal(got.tangent, ref.tangent)
    assert_bits_equal(got.step, ref.step)
    for k in ref.param_names:
        assert_bits_equal(got.params[k], ref.params[k])
    for k in ref.measure_names:
        assert_bits_equal(got.measures[k], ref.measures[k])
    assert tuple(got.tests) == tuple(ref.tests)
    for k in ref.test_names:
        assert_bits_equal(got.tests[k], ref.tests[k])
    assert got.stability.dtype == np.int8
    np.testing.assert_array_equal(got.stability, ref.stability)
    assert got.special == ref.special


# -- round trips --------------------------------------------------------------------------


def test_round_trip_every_field(tmp_path):
    ref = make_branch(0, 12)
    path = tmp_path / "bigon.h5"
    assert save_branch(ref, path, "planar") == "planar"
    got = load(path, "planar")
    assert_branch_equal(got, ref, "planar")
    assert [s.kind for s in got.special] == ["fold", "bp", "event", "end"]
    assert got.find("B1").multiplicity == 2 and got.find("B1").info["kernel"] == [1.0, -2.5]
    # Point objects too (u, tangent, params, measures, tests, stability, step).
    for i in range(len(ref)):
        g, r = got.point(i), ref.point(i)
        assert_bits_equal(g.u, r.u)
        assert dict(g.params) == dict(r.params) and g.stability == r.stability
    # The raw layout is the documented one.
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "rodnet-branches" and int(f.attrs["format_version"]) == 1
        assert f.attrs["creator"].startswith("rodnet")
        g = f["branches/planar"]
        assert json.loads(g.attrs["problem"]) == ref.description
        assert json.loads(g.attrs["options"]) == ref.options
        assert json.loads(g.attrs["units"]) == ref.units
        assert json.loads(g.attrs["param_names"]) == list(PARAMS)
        assert json.loads(g.attrs["measure_names"]) == list(MEASURES)
        assert json.loads(g.attrs["test_names"]) == list(TESTS)
        assert g.attrs["param"] == "gamma" and g.attrs["parent"] == "root"
        assert int(g.attrs["parent_point"]) == 4 and int(g.attrs["n_unknowns"]) == N_UNKNOWNS
        assert int(g.attrs["n_points"]) == 12
        assert g.attrs["status"] == ref.status
        assert "T" in g.attrs["created"]
        assert g["u"].shape == (12, N_UNKNOWNS) and g["u"].dtype == np.float64
        assert g["tangent"].shape == (12, N_UNKNOWNS + 1) and g["tangent"].dtype == np.float64
        assert g["u"].maxshape == (None, N_UNKNOWNS) and g["u"].chunks is not None
        assert g["stability"].dtype == np.int8 and g["step"].shape == (12,)
        assert sorted(g["param"]) == sorted(PARAMS) and sorted(g["measure"]) == sorted(MEASURES)
        assert sorted(g["test"]) == sorted(TESTS)
        assert g["param/gamma"].attrs["units"] == "rad" and g["param/mu"].attrs["units"] == ""
        assert g["measure/alpha"].attrs["units"] == "rad"
        sp = g["special"]
        assert sp.shape == (4,)
        assert set(sp.dtype.names) == {"index", "kind", "label", "multiplicity", "info", "param:gamma",
                                       "param:w_over_t", "param:mu", "measure:alpha", "measure:energy"}
        assert sp.dtype["index"] == np.int64 and sp.dtype["multiplicity"] == np.int32
        assert sp.dtype["kind"].kind == "S"
        assert sp["kind"][1] == b"bp" and sp["label"][1] == b"B1" and json.loads(sp["info"][1])["symmetry"] == "odd"


def test_round_trip_via_branch_save_and_empty_branch(tmp_path):
    path = tmp_path / "b.h5"
    ref = make_branch(1, 8, name="B1")
    assert save_branch(ref, path) == "B1"
    assert_branch_equal(load(path, "B1"), ref, "B1")
    empty = Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, status="running")
    save_branch(empty, path, "empty")
    got = load(path, "empty")
    assert len(got) == 0 and got.u.shape == (0, N_UNKNOWNS) and got.special == []
    assert got.parent is None and got.parent_point == -1 and got.status == "running"


def test_writer_appends_equal_save_branch(tmp_path):
    ref = make_branch(2, 10)
    path = tmp_path / "w.h5"
    with BranchWriter(path, "planar", Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, name="planar",
                                             description=ref.description, units=ref.units, options=ref.options,
                                             parent="root", parent_point=4)) as w:
        for i, p in enumerate(ref.points):
            assert w.append(p) == i
            assert list_branches(path) == ["planar"] and len(load(path, "planar")) == i + 1
        for s in ref.special:
            w.add_special(s)
        with pytest.raises(StoreError, match="already has a special point 'F1'"):
            w.add_special(ref.special[0])
        w.set_stability(3, 5)
        with pytest.raises(StoreError, match="has no point 10"):
            w.set_stability(10, 1)
        with pytest.raises(StoreError, match="status must be"):
            w.set_status("done")
        w.set_status(ref.status)
    with pytest.raises(StoreError, match="closed"):
        w.append(ref.point(0))
    ref.set_stability(3, 5)
    assert_branch_equal(load(path, "planar"), ref, "planar")


def test_tests_named_by_first_point_with_tests(tmp_path):
    path = tmp_path / "t.h5"
    b = Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, name="late")
    w = BranchWriter(path, "late", b)
    src = make_branch(3, 4)
    for i, p in enumerate(src.points):
        p = Point(p.u, p.params, p.measures, p.tangent, p.step, p.tests if i >= 2 else {}, p.stability)
        b.append(p)
        w.append(p)
    got = load(path, "late")
    assert got.test_names == TESTS == b.test_names
    for k in TESTS:
        assert_bits_equal(got.tests[k], b.tests[k])
    assert np.isnan(got.tests["fold"][:2]).all()


# -- several branches, overwriting ------------------------------------------------------------


def test_several_branches_order_and_list(tmp_path):
    path = tmp_path / "many.h5"
    refs = {name: make_branch(seed, 6 + seed, name=name) for seed, name in enumerate(["planar", "B1", "alpha", "0x"])}
    for name, b in refs.items():
        save_branch(b, path, name)
    assert list_branches(path) == ["planar", "B1", "alpha", "0x"]  # creation order, not alphabetical
    everything = load(path)
    assert list(everything) == ["planar", "B1", "alpha", "0x"]
    for name, b in refs.items():
        assert_branch_equal(everything[name], b, name)
        assert_branch_equal(load(path, name), b, name)


def test_refuse_overwrite_and_force_replaces_only_that_branch(tmp_path):
    path = tmp_path / "bigon.h5"
    a, b = make_branch(10, 7, "planar"), make_branch(11, 9, "B1")
    save_branch(a, path, "planar")
    save_branch(b, path, "B1")
    other = make_branch(12, 6, "planar")
    with pytest.raises(StoreError, match=r"branch 'planar' already exists in .*bigon\.h5; choose another name or pass force=True"):
        save_branch(other, path, "planar")
    with pytest.raises(StoreError, match="already exists"):
        BranchWriter(path, "B1", other)
    assert_branch_equal(load(path, "planar"), a, "planar")  # untouched by the refusals
    save_branch(other, path, "planar", force=True)
    assert_branch_equal(load(path, "planar"), other, "planar")
    assert_branch_equal(load(path, "B1"), b, "B1")
    assert sorted(list_branches(path)) == ["B1", "planar"]


def test_invalid_names_and_resume_mismatch(tmp_path):
    path = tmp_path / "n.h5"
    b = make_branch(4, 6)
    for bad in ("", "a/b", ".hidden"):
        with pytest.raises(StoreError, match="name"):
            save_branch(b, path, bad)
    save_branch(b, path, "planar")
    wrong = Branch("mu", PARAMS, MEASURES, N_UNKNOWNS, description=b.description)
    with pytest.raises(StoreError, match="cannot resume branch 'planar'.*param"):
        BranchWriter(path, "planar", wrong, resume=True)
    other_problem = Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, description={"scene": "ring"})
    with pytest.raises(StoreError, match="different problem"):
        BranchWriter(path, "planar", other_problem, resume=True)
    with pytest.raises(StoreError, match="has no branch 'nope'; it has: planar"):
        BranchWriter(path, "nope", b, resume=True)


# -- bad files --------------------------------------------------------------------------------


def _store_error(fn, *args) -> StoreError:
    with pytest.raises(StoreError) as info:
        fn(*args)
    err = info.value
    # no h5py/OSError chained into the report
    assert err.__cause__ is None and (err.__context__ is None or err.__suppress_context__)
    assert "\n" not in str(err)
    return err


def test_foreign_truncated_text_missing_files(tmp_path):
    foreign = tmp_path / "other.h5"
    with h5py.File(foreign, "w") as f:
        f.create_dataset("x", data=np.arange(10.0))
    before = foreign.read_bytes()
    for fn in (load, list_branches):
        msg = str(_store_error(fn, foreign))
        assert str(foreign) in msg and "is not a rodnet branch file" in msg and "another program" in msg
    msg = str(_store_error(save_branch, make_branch(0, 6), foreign, "planar"))
    assert "is not a rodnet branch file" in msg
    assert foreign.read_bytes() == before  # a foreign file is never modified

    good = tmp_path / "bigon.h5"
    save_branch(make_branch(0, 40), good, "planar")
    truncated = tmp_path / "truncated.h5"
    data = good.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    msg = str(_store_error(load, truncated))
    assert str(truncated) in msg and "truncated or corrupt" in msg
    msg = str(_store_error(BranchWriter, truncated, "x", make_branch(0, 0)))
    assert "truncated or corrupt" in msg

    text = tmp_path / "notes.h5"
    text.write_text("gamma,alpha\n0.1,0.2\n")
    msg = str(_store_error(load, text, "planar"))
    assert str(text) in msg and "not an HDF5 file" in msg

    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    assert "empty" in str(_store_error(load, empty))

    newer = tmp_path / "newer.h5"
    with h5py.File(newer, "w") as f:
        f.attrs["format"] = "rodnet-branches"
        f.attrs["format_version"] = 2
        f.create_group("branches")
    msg = str(_store_error(list_branches, newer))
    assert "format_version 2" in msg and "reads format_version 1" in msg

    missing = tmp_path / "missing.h5"
    msg = str(_store_error(load, missing))
    assert msg == f"{missing} does not exist"
    _store_error(open_for_resume, missing, "planar")
    assert not missing.exists()

    msg = str(_store_error(save_branch, make_branch(0, 6), tmp_path / "no" / "dir.h5", "planar"))
    assert "does not exist" in msg


def test_missing_branch_lists_names(tmp_path):
    path = tmp_path / "bigon.h5"
    save_branch(make_branch(0, 6), path, "planar")
    save_branch(make_branch(1, 6), path, "B1")
    msg = str(_store_error(load, path, "foo"))
    assert msg == f"{path} has no branch 'foo'; it has: planar, B1"
    _store_error(open_for_resume, path, "foo")


def test_reader_truncates_to_commit_marker_and_resume_trims(tmp_path):
    """A kill between growing the datasets and the commit leaves longer datasets; they are ignored and trimmed."""
    path = tmp_path / "c.h5"
    ref = make_branch(5, 9)
    short = Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, name="planar", description=ref.description,
                   units=ref.units, options=ref.options, parent="root", parent_point=4)
    w = BranchWriter(path, "planar", short)
    for p in ref.points[:6]:
        w.append(p)
    with h5py.File(path, "r+") as f:  # as if killed after growing some datasets for point 6
        g = f["branches/planar"]
        for key in ("u", "tangent", "param/gamma"):
            g[key].resize(7, axis=0)
            g[key][6] = 99.0
    got = load(path, "planar")
    assert len(got) == 6
    assert_bits_equal(got.u, ref.u[:6])
    b, w = open_for_resume(path, "planar")
    assert len(b) == 6 and w.n_points == 6
    with h5py.File(path, "r") as f:
        assert f["branches/planar/u"].shape == (6, N_UNKNOWNS)
    for p in ref.points[6:]:
        w.append(p)
    for s in ref.special:
        w.add_special(s)
    w.set_status(ref.status)
    assert_branch_equal(load(path, "planar"), ref, "planar")


# -- SIGKILL durability ---------------------------------------------------------------------

# Deterministic data, shared by the child process and the test.
DATA_SRC = """
import numpy as np
from continuation.branch import Branch, Point, SpecialPoint
N_UNKNOWNS = 40
PARAMS = ("gamma", "w_over_t")
MEASURES = ("alpha", "energy", "theta")
TOTAL = 80

def meta():
    return Branch("gamma", PARAMS, MEASURES, N_UNKNOWNS, name="run", description={"scene": "bigon", "w_over_t": 2.0},
                  units={"gamma": "rad"}, options={"ds": 0.01})

def point(i):
    r = np.random.default_rng(1000 + i)
    return Point(u=r.standard_normal(N_UNKNOWNS), params={"gamma": 0.01 * i, "w_over_t": 2.0},
                 measures={k: r.standard_normal() for k in MEASURES}, tangent=r.standard_normal(N_UNKNOWNS + 1),
                 step=0.0 if i == 0 else 0.01, tests={"fold": r.standard_normal()}, stability=-1)

def after_append(w, i):
    # what the tracer does once point i is committed
    if i >= 1:
        w.set_stability(i - 1, (i - 1) % 3)
    if i % 4 == 3:
        w.add_special(SpecialPoint("event", f"E{i}", i, point(i).params, point(i).measures, info={"i": i}))
"""

CHILD_SRC = """
import sys, time
exec(DATA_SRC)
from continuation.store import BranchWriter
w = BranchWriter(sys.argv[1], "run", meta())
print("ready", flush=True)
for i in range(TOTAL):
    w.append(point(i))
    after_append(w, i)
    print(i, flush=True)
    time.sleep(SLEEP)
print("done", flush=True)
"""


def _data():
    ns: dict = {}
    exec(DATA_SRC, ns)
    return ns


def _reference(ns) -> Branch:
    b = ns["meta"]()

    class Mirror:  # apply after_append to the in-memory branch
        def set_stability(self, i, v):
            b.set_stability(i, v)

        def add_special(self, sp):
            b.add_special(sp)

    for i in range(ns["TOTAL"]):
        b.append(ns["point"](i))
        ns["after_append"](Mirror(), i)
    b.status = "complete"
    return b


def _run_and_kill(path: Path, sleep: float, *, after_lines: int | None, after_seconds: float | None) -> int:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    src = f"DATA_SRC = {DATA_SRC!r}\nSLEEP = {sleep!r}\n" + CHILD_SRC
    proc = subprocess.Popen([sys.executable, "-c", src, str(path)], stdout=subprocess.PIPE, env=env, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        seen = -1
        if after_lines is not None:
            deadline = time.monotonic() + 15
            while seen < after_lines - 1 and time.monotonic() < deadline:
                line = proc.stdout.readline().strip()
                assert line and line != "done", "child ended before it was killed"
                seen = int(line)
        else:  # a moment in the middle of the writing, once the first point is in
            assert proc.stdout.readline().strip() == "0"
            seen = 0
            time.sleep(after_seconds)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    return seen + 1  # points the child reported committed


@pytest.mark.parametrize(
    "sleep, after_lines, after_seconds",
    [(0.005, 8, None), (0.0, None, 0.03), (0.0, None, 0.11)],
    ids=["sleep-after-8-points", "tight-loop-30ms", "tight-loop-110ms"],
)
def test_sigkill_then_resume(tmp_path, sleep, after_lines, after_seconds):
    ns = _data()
    path = tmp_path / "killed.h5"
    reported = _run_and_kill(path, sleep, after_lines=after_lines, after_seconds=after_seconds)
    got = load(path, "run")  # the file opens and the branch reads after SIGKILL
    n = len(got)
    assert n >= max(1, reported) and n < ns["TOTAL"], (n, reported)
    assert got.status == "running"
    ref = _reference(ns)
    for i in range(n):
        p, q = got.point(i), ref.point(i)
        assert_bits_equal(p.u, q.u)
        assert_bits_equal(p.tangent, q.tangent)
        assert dict(p.params) == dict(q.params) and dict(p.measures) == dict(q.measures)
        assert dict(p.tests) == dict(q.tests) and p.step == q.step
        # row i's stability is set after row i + 1 is appended: the last two rows may still be unknown
        assert p.stability == q.stability if i < n - 2 else p.stability in (-1, q.stability)
    for sp in got.special:
        assert sp == ref.find(sp.label)
    assert {s.label for s in got.special} >= {f"E{i}" for i in range(n - 1) if i % 4 == 3}

    # Resume where it stopped and finish; redo the post-append work of the last row (idempotent).
    branch, w = open_for_resume(path, "run")
    assert len(branch) == n and w.n_points == n

    class Once:
        def set_stability(self, i, v):
            w.set_stability(i, v)

        def add_special(self, sp):
            if sp.label not in {s.label for s in branch.special}:
                w.add_special(sp)

    ns["after_append"](Once(), n - 1)
    with w:
        for i in range(n, ns["TOTAL"]):
            w.append(ns["point"](i))
            ns["after_append"](w, i)
        w.set_status("complete")
    final = load(path, "run")
    assert_branch_equal(final, ref, "run")
    assert list_branches(path) == ["run"]
