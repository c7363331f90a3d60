"""Trees of branches killed with SIGKILL at several moments and resumed: the file ends as an
uninterrupted run's does (same branches, points to 1e-12, special points and labels).

The moments: in the primary branch at the row of its first branch point (before that
point's ``special`` row is written: the kill that used to lose B1 and relabel the rest),
inside a child's half, between two children, and at a moment chosen from outside (the
parent process kills the child once a child's backward half appears in the file).
"""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from continuation.store import StoreError, list_branches, load
from rodnet.scenes import build_scene
from rodnet.study import trace_tree

HERE = os.path.dirname(__file__)
sys.path.insert(0, HERE)
from tree_child import TREE  # noqa: E402

ENV = {**os.environ, "JAX_PLATFORMS": "cpu"}


def _child(path, mode, points=0, branches=0, wait=True):
    cmd = [sys.executable, os.path.join(HERE, "tree_child.py"), str(path), mode, str(points), str(branches)]
    if not wait:
        return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    scene = build_scene("bigon", w_over_t=TREE["w_over_t"])
    trace_tree(scene, "gamma", math.radians(TREE["start_deg"]), math.radians(TREE["end_deg"]), path=path,
               name="main", switch=TREE["switch"], progress=False)
    return load(path)


def _assert_same(got: dict, want: dict):
    assert list(got) == list(want)
    for name, w in want.items():
        g = got[name]
        assert g.status == w.status == "complete", name
        assert len(g) == len(w), name
        np.testing.assert_allclose(g.u, w.u, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(g.params["gamma"], w.params["gamma"], rtol=0, atol=1e-12, err_msg=name)
        assert [(s.kind, s.label, s.index, s.multiplicity) for s in g.special] == \
               [(s.kind, s.label, s.index, s.multiplicity) for s in w.special], name
        for sg, sw in zip(g.special, w.special):
            assert sg.params["gamma"] == pytest.approx(sw.params["gamma"], abs=1e-12)
        assert (g.parent, g.parent_point) == (w.parent, w.parent_point)
        np.testing.assert_array_equal(g.stability, w.stability)


def test_the_reference_tree_has_its_branch_points(reference):
    main = reference["main"]
    assert [s.label for s in main.specials("bp")] == ["B1", "B2", "B3"]
    assert math.degrees(main.find("B1").params["gamma"]) == pytest.approx(45.4902, abs=1e-4)
    assert list(reference) == ["main", "main-B1", "main-B2", "main-B3"]


def test_killed_in_the_primary_in_a_child_and_between_children_then_resumed(reference, tmp_path):
    path = tmp_path / "killed.h5"
    b1_row = reference["main"].find("B1").index
    # 1. killed right after B1's row is committed, before its special row
    r = _child(path, "trace", points=b1_row + 1)
    assert r.returncode == -signal.SIGKILL, r.stderr
    killed = load(path, "main")
    assert killed.status == "running" and len(killed) == b1_row + 1 and not killed.special
    # 2. resumed, and killed again inside the first child's forward half
    r = _child(path, "resume", points=len(reference["main"]) - b1_row + 5)
    assert r.returncode == -signal.SIGKILL, r.stderr
    names = list_branches(path)
    assert "main-B1~forward" in names and "main-B1" not in names
    assert load(path, "main").status == "complete"
    # 3. resumed, and killed between two children (after main-B1 is joined, before main-B2 begins)
    r = _child(path, "resume", branches=2)
    assert r.returncode == -signal.SIGKILL, r.stderr
    assert list_branches(path) == ["main", "main-B1"]
    info = _cli("info", path)
    assert "interrupted (tree main, not finished)" in info.stdout, info.stdout
    # 4. resumed to the end: main-B2 and main-B3 had not started
    r = _child(path, "resume")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:4] == ["main stored 23 complete", "main-B1 stored 43 complete",
                                         "main-B2 traced 29 complete", "main-B3 traced 27 complete"]
    _assert_same(load(path), reference)
    assert "interrupted" not in _cli("info", path).stdout


def test_killed_from_outside_during_a_backward_half_then_resumed(reference, tmp_path):
    path = tmp_path / "outside.h5"
    proc = _child(path, "trace", wait=False)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
            try:
                if any(n.endswith("~backward") for n in list_branches(path)):
                    break
            except (StoreError, OSError):
                continue
        assert proc.poll() is None, "the tree finished before a backward half appeared"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert any(n.endswith("~backward") for n in list_branches(path))
    r = _child(path, "resume")
    assert r.returncode == 0, r.stderr
    assert "resumed" in r.stdout
    _assert_same(load(path), reference)


def _cli(*args, wait=True):
    cmd = [sys.executable, "-m", "rodnet.cli", *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)


def test_rodnet_resume_continues_the_stability_hook(tmp_path):
    """`rodnet trace --stability` killed from outside, then `rodnet resume FILE`: the stored numbers of
    unstable directions (every point, both sides of each special point) are the uninterrupted run's."""
    args = ["trace", "bigon", "--w-over-t", "3", "--from", "1", "--to", "30", "--stability", "--switch", "first"]
    ref = tmp_path / "ref.h5"
    r = _cli(*args, "--out", ref)
    assert r.returncode == 0, r.stderr
    want = load(ref)
    assert list(want) == ["main", "main-B1"]
    assert np.all(want["main"].stability >= 0)
    path = tmp_path / "killed.h5"
    proc = _cli(*args, "--out", path, wait=False)
    try:
        deadline = time.time() + 300
        n = 0
        while time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
            try:
                n = len(load(path, "main")) if "main" in list_branches(path) else 0
            except (StoreError, OSError):
                continue
            if n >= 4:
                break
        assert proc.poll() is None and n >= 4, "the trace ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert load(path, "main").status == "running"
    r = _cli("resume", path)
    assert r.returncode == 0, r.stderr
    assert "main: resumed" in r.stdout and "main-B1: traced (had not started)" in r.stdout, r.stdout
    _assert_same(load(path), want)
