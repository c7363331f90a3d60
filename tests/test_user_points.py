"""Points at given parameter values (``--at``, AUTO's UZR): located exactly on every branch of a tree
that passes them, checked against a separate Newton solve at that value."""

import math

import numpy as np
import pytest

import continuation as C
from rodnet.cli import _point_at, main
from rodnet.scenes import build_scene
from rodnet.study import trace_tree

VALUES_DEG = (60.0, 90.0)


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    path = tmp_path_factory.mktemp("at") / "at.h5"
    assert main(["trace", "bigon", "--w-over-t", "2", "--from", "1", "--to", "100", "--switch", "first",
                 "--at", ",".join(f"{v:g}" for v in VALUES_DEG), "--out", str(path)]) == 0
    return C.load(path)


def test_every_branch_has_a_user_point_wherever_it_passes_a_value(tree):
    for name, br in tree.items():
        gamma = br.params["gamma"]
        regular = np.ones(len(br), bool)
        for sp in br.special:
            regular[sp.index] = False
        for v in map(math.radians, VALUES_DEG):
            g = gamma[regular]
            passes = int(np.sum((g[:-1] - v) * (g[1:] - v) < 0))
            got = [sp for sp in br.specials("user") if abs(sp.params["gamma"] - v) < 1e-12]
            assert len(got) == passes >= 1, (name, v)
    assert [sp.label for sp in tree["main"].specials("user")] == ["U1", "U2"]
    assert len(tree["main-B1"].specials("user")) == 4  # the buckled branch passes 60 and 90 on both halves


def test_user_points_agree_with_a_separate_newton_solve(tree):
    scene = build_scene("bigon", w_over_t=2.0)
    for name, br in tree.items():
        for sp in br.specials("user"):
            pt = br.point(sp.index)
            # Newton at fixed gamma from the stored point one row away (a different start)
            start = br.point(sp.index - 1 if sp.index > 0 else sp.index + 1)
            res = C.newton(scene.problem, start.u, dict(pt.params))
            assert bool(res.converged), (name, sp.label)
            np.testing.assert_allclose(np.asarray(res.u), pt.u, rtol=0, atol=1e-9, err_msg=f"{name}:{sp.label}")
            r = np.max(np.abs(np.asarray(scene.problem.residual(pt.u, scene.problem.param_values(dict(pt.params))))))
            assert r < 1e-10


def test_user_points_leave_the_branch_points_where_they_were(tree, tmp_path):
    plain = trace_tree(build_scene("bigon", w_over_t=2.0), "gamma", math.radians(1), math.radians(100),
                       progress=False)[0]
    got = [sp.params["gamma"] for sp in tree["main"].specials("bp")]
    want = [sp.params["gamma"] for sp in plain.specials("bp")]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_render_at_a_value_uses_the_located_point(tree, capsys):
    br = tree["main-B1"]
    index, _ = _point_at(br, "gamma=90")
    assert index == br.specials("user")[0].index
    index2, _ = _point_at(br, "gamma=90#2")
    assert index2 == [sp.index for sp in br.specials("user") if abs(math.degrees(sp.params["gamma"]) - 90) < 1e-9][1]
