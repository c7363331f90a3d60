"""continuation.tree on a textbook problem: a streamed tree equals the in-memory one, and a
tree whose primary cannot begin leaves nothing behind to resume."""

import os

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation import tree
from continuation.store import list_branches, load
from engine_problems import S_CURVE_OPTIONS, s_curve


def _plan(**kw):
    opts = {k: v for k, v in S_CURVE_OPTIONS.items() if k not in ("params", "bounds")}
    return tree.TreePlan(name="s", param="lam", bounds=S_CURVE_OPTIONS["bounds"], direction=1,
                         params=S_CURVE_OPTIONS["params"], options=opts, **kw)


def test_streamed_tree_equals_the_in_memory_one_and_is_marked_finished(tmp_path):
    prob = s_curve()
    mem = tree.trace_tree(prob, np.array([-1.5]), _plan())
    path = tmp_path / "t.h5"
    got = tree.trace_tree(prob, np.array([-1.5]), _plan(), path=path)
    assert [b.name for b in mem] == [b.name for b in got] == ["s"]
    np.testing.assert_array_equal(mem[0].u, got[0].u)
    assert tree.tree_plans(path)["s"].finished
    again = tree.resume_tree(prob, path, "s")
    assert [b.name for b in again] == ["s"] and len(again[0]) == len(mem[0])


def test_a_primary_that_cannot_begin_leaves_no_file_and_no_plan(tmp_path):
    prob = s_curve()
    path = tmp_path / "none.h5"

    def no_start():
        raise RuntimeError("no start guess")

    with pytest.raises(RuntimeError):
        tree.trace_tree(prob, no_start, _plan(), path=path)
    assert not os.path.exists(path)
    # into an existing file: the file and its branches stay, the plan goes
    C.trace(prob, np.array([-1.5]), "lam", path=path, name="other", **S_CURVE_OPTIONS)
    with pytest.raises(RuntimeError):
        tree.trace_tree(prob, no_start, _plan(), path=path)
    assert list_branches(path) == ["other"] and "s" not in tree.tree_plans(path)


def test_a_primary_whose_start_does_not_converge_is_stored_failed_and_the_tree_finished(tmp_path):
    prob = C.Problem(lambda u, p: jnp.array([u[0] ** 2 + 1.0 + 0.0 * p["lam"]]), 1, {"lam": -2.0},
                     description={"problem": "no real root"})
    path = tmp_path / "f.h5"
    with pytest.raises(C.ContinuationError):
        tree.trace_tree(prob, np.array([0.0]), _plan(), path=path)
    assert load(path, "s").status.startswith("failed: Newton did not converge at the start")
    assert tree.tree_plans(path)["s"].finished


def test_a_child_that_cannot_start_is_stored_failed_and_the_others_are_traced(tmp_path):
    """Two pitchforks of a decoupled pair, x (lam - x^2) = 0 at lam = 0 and y (lam - 1 - y^2) = 0 at
    lam = 1; the residual is undefined (NaN) off y = 0, so the second child cannot leave its branch
    point: every correction a switching step away from y = 0 fails. It is stored as a failed branch
    with its reason (and only the branch point), the first child and the primary are complete, and
    the tree is finished."""
    def residual(u, p):
        x, y = u[0], u[1]
        off_domain = jnp.where(y != 0.0, jnp.nan, 0.0)
        return jnp.array([x * (p["lam"] - x ** 2), y * (p["lam"] - 1.0 - y ** 2) + off_domain])

    prob = C.Problem(residual, 2, {"lam": -0.5}, description={"problem": "two pitchforks, one leaves the domain"})
    plan = tree.TreePlan(name="p", param="lam", bounds=(-0.5, 1.5), direction=1, params={"lam": -0.5},
                         switch="all", options=dict(ds=0.05, ds_max=0.1, ds_min=1e-6, tol=1e-12, max_points=200))
    path = tmp_path / "two.h5"
    branches = tree.trace_tree(prob, np.array([0.0, 0.0]), plan, path=path)
    by_name = {b.name: b for b in branches}
    primary = by_name["p"]
    assert primary.status == "complete" and [round(s.params["lam"], 6) for s in primary.specials("bp")] == [0.0, 1.0]
    b1, b2 = (f"p-{s.label}" for s in primary.specials("bp"))
    assert by_name[b1].status == "complete" and np.max(np.abs(by_name[b1].u[:, 0])) > 0.1  # the x pitchfork's branch
    assert by_name[b2].status.startswith("failed: corrector did not converge") and len(by_name[b2]) <= 1
    stored = {n: load(path, n).status for n in list_branches(path)}
    assert stored[b1] == "complete" and stored[b2].startswith("failed")
    assert tree.tree_plans(path)["p"].finished
