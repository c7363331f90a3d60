"""A continuation killed with SIGKILL and resumed from its file gives the uninterrupted branch."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import continuation as C
from continuation.store import StoreError, list_branches, load, open_for_resume

HERE = os.path.dirname(__file__)

CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {here!r})
    import numpy as np
    import continuation as C
    from engine_problems import s_curve, S_CURVE_OPTIONS
    prob = s_curve()
    C.trace(prob, np.array([-1.5]), "lam", path={path!r}, name="s", callback=lambda b, i: time.sleep(0.03),
            **S_CURVE_OPTIONS)
    """
)


def test_sigkill_then_resume_matches_uninterrupted(tmp_path):
    sys.path.insert(0, HERE)
    from engine_problems import S_CURVE_OPTIONS, s_curve

    prob = s_curve()
    reference = C.trace(prob, np.array([-1.5]), "lam", **S_CURVE_OPTIONS)
    assert reference.status == "complete" and len(reference) > 60
    assert [s.kind for s in reference.special] == ["fold", "fold", "end"]

    path = str(tmp_path / "run.h5")
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(here=HERE, path=path)])
    try:
        deadline = time.time() + 120
        n = 0
        while time.time() < deadline:
            time.sleep(0.2)
            try:
                if "s" in list_branches(path):
                    n = len(load(path, "s"))
            except StoreError:
                continue
            if n >= 25:
                break
        assert n >= 25, "the child wrote too few points before the deadline"
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    killed = load(path, "s")
    assert killed.status == "running"
    assert 25 <= len(killed) < len(reference)
    np.testing.assert_array_equal(killed.u, reference.u[: len(killed)])

    branch, writer = open_for_resume(path, "s")
    with writer:
        C.continue_branch(prob, branch, writer=writer)
    resumed = load(path, "s")
    assert resumed.status == "complete"
    assert len(resumed) == len(reference)
    np.testing.assert_allclose(resumed.u, reference.u, rtol=0, atol=1e-13)
    np.testing.assert_allclose(resumed.params["lam"], reference.params["lam"], rtol=0, atol=1e-13)
    assert [(s.kind, s.label) for s in resumed.special] == [(s.kind, s.label) for s in reference.special]
    for got, want in zip(resumed.special, reference.special):
        assert got.index == want.index
        assert got.params["lam"] == pytest.approx(want.params["lam"], abs=1e-12)


def test_branch_save_load_round_trip_and_no_silent_overwrite(tmp_path):
    sys.path.insert(0, HERE)
    from engine_problems import S_CURVE_OPTIONS, s_curve

    prob = s_curve()
    b = C.trace(prob, np.array([-1.5]), "lam", **S_CURVE_OPTIONS)
    path = tmp_path / "b.h5"
    C.save(b, path, "s")
    with pytest.raises(StoreError, match="already exists"):
        C.save(b, path, "s")
    got = C.load(path, "s")
    np.testing.assert_array_equal(got.u, b.u)
    np.testing.assert_array_equal(got.tangent, b.tangent)
    assert [s.label for s in got.special] == [s.label for s in b.special]
    assert got.special[0].params == b.special[0].params
    assert got.description == {"problem": "s_curve"}


def test_a_callback_ends_the_branch_and_the_file_reads_complete(tmp_path):
    """A truthy callback return is a stopping rule: the branch so far is the uninterrupted one's
    beginning, ends with an ``end`` point carrying the reason, and is stored as complete."""
    sys.path.insert(0, HERE)
    from engine_problems import S_CURVE_OPTIONS, s_curve

    prob = s_curve()
    reference = C.trace(prob, np.array([-1.5]), "lam", **S_CURVE_OPTIONS)

    def past_first_fold(branch, index):
        return "past the first fold" if branch.specials("fold") else None

    path = str(tmp_path / "stop.h5")
    b = C.trace(prob, np.array([-1.5]), "lam", path=path, name="s", callback=past_first_fold, **S_CURVE_OPTIONS)
    assert b.status == "complete"
    assert [s.kind for s in b.special] == ["fold", "end"]
    assert b.special[-1].info["reason"] == "past the first fold"
    assert b.special[-1].index == len(b) - 1
    # after the fold's point only the points already accepted when the callback answered (the
    # tracer writes a point once its successor is known: at most two more)
    assert b.special[0].index + 1 < len(b) <= b.special[0].index + 3 < len(reference)
    np.testing.assert_allclose(b.params["lam"], reference.params["lam"][: len(b)], rtol=0, atol=1e-12)
    stored = load(path, "s")
    assert stored.status == "complete" and len(stored) == len(b)
    assert stored.special[-1].kind == "end" and stored.special[-1].info["reason"] == "past the first fold"
