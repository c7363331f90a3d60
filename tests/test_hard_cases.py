"""Hard cases the field knows: a flat strip's nearly singular modes at small angles.

The planar bigon at w/t = 8 keeps two small singular values of F_u along the whole
branch below 10 deg (about 3e-4 and 1e-7): a branch point's kernel read from the gap
in the singular values alone looked double at B1 (3.3001 deg) and its switch failed.
The multiplicity and the mode are checked here against an independent computation
(``tests/symmetry_blocks.py``): F_u from separate Newton solves, split by the plane's
mirror into its in-plane and out-of-plane blocks (found from the Jacobian's nonzero
pattern alone); per block, the sign of its determinant on both sides of each point and
the singular values that dip there.
"""

import math

import numpy as np
import pytest

import continuation as C
from rodnet.cli import main
from rodnet.scenes import build_scene
from rodnet.study import DEFAULT_OPTIONS, trace_tree

from symmetry_blocks import MirrorBlocks, block_evidence, jacobian_at, mirror_evidence, mirror_matrix, shooting_position_cols

DEG = math.pi / 180


def _check_against_blocks(scene, branch, sp, offset, *, mode=True):
    """The located point ``sp`` has the multiplicity and plane that the mirror-split F_u gives."""
    ev = block_evidence(scene, branch, sp.params["gamma"], offset, shooting_position_cols(scene, 1))
    assert ev.consistent(), (sp.label, ev)
    assert ev.multiplicity == sp.multiplicity, (sp.label, sp.multiplicity, ev)
    if mode:
        assert sp.info["plane"] == ev.plane, (sp.label, sp.info["plane"], ev)
    return ev


def _det_sign(scene, branch, gamma):
    i = int(np.argmin(np.abs(branch.params["gamma"] - gamma)))
    res = C.newton(scene.problem, branch.point(i).u, {**branch.point(i).params, "gamma": gamma})
    assert bool(res.converged)
    jac = np.asarray(scene.jitted("jacobian")(np.asarray(res.u), scene.params(gamma=gamma)))
    return np.linalg.slogdet(jac)[0]


def test_flat_bigon_small_angles_simple_points_and_the_switch_succeeds(tmp_path):
    out = tmp_path / "b8.h5"
    assert main(["trace", "bigon", "--w-over-t", "8", "--from", "1", "--to", "10", "--switch", "first",
                 "--out", str(out)]) == 0
    branches = C.load(out)
    assert list(branches) == ["main", "main-B1"]
    main_b = branches["main"]
    bps = main_b.specials("bp")
    assert [round(math.degrees(s.params["gamma"]), 3) for s in bps] == [3.3, 6.6, 6.641, 9.581, 9.901]
    scene = build_scene("bigon", w_over_t=8.0)
    for sp in bps:
        assert sp.multiplicity == 1 and sp.info["plane"] == "out-of-plane", (sp.label, sp.info)
        g = sp.params["gamma"]
        gap = min([abs(g - o.params["gamma"]) for o in bps if o is not sp] + [0.02 * DEG])
        # independent: det F_u changes sign across each simple point
        assert _det_sign(scene, main_b, g - 0.25 * gap) * _det_sign(scene, main_b, g + 0.25 * gap) < 0, sp.label
        ev = _check_against_blocks(scene, main_b, sp, 0.25 * gap)
        assert not ev.sign_change["in-plane"]  # the in-plane block never becomes singular here
    assert "sv_multiplicity" in bps[0].info  # the gap reading (2) was seen and overruled by the dip test
    child = branches["main-B1"]
    assert child.status == "complete" and len(child) > 10
    assert np.max(np.abs(child.measures["alpha"])) > 1e-3  # it leaves the plane


def test_very_flat_bigon_below_3_deg_finds_all_nine_points_whatever_the_step():
    """w/t = 20 from 0.1 to 3 deg: nine simple branch points (the count of an independent
    symmetry-split determinant computation), among them a pair 0.0012 deg apart and one at
    2.714 deg. A singular value ~1e-8 stays small along the whole range, and the test that a
    located point makes B singular rejected three to four of them, different ones for
    different steps; each is checked here by the sign change of det F_u across it."""
    scene = build_scene("bigon", w_over_t=20.0)
    found = []
    for opts in ({}, {"ds": 0.01, "ds_max": 0.01}):
        br = trace_tree(scene, "gamma", 0.1 * DEG, 3.0 * DEG, progress=False, options=opts)[0]
        found.append((br, [s.params["gamma"] for s in br.specials("bp")]))
    (main_b, g0), (_, g1) = found
    assert len(g0) == len(g1) == 9
    np.testing.assert_allclose(g0, g1, rtol=0, atol=1e-8)  # both located to locate_tol = 1e-8 rad
    pair = np.diff(np.degrees(g0)).min()
    assert 0.001 < pair < 0.0015
    bps = main_b.specials("bp")
    for k, sp in enumerate(bps):
        assert sp.multiplicity == 1, (sp.label, sp.info)
        # the mode is read from the kernel vector; where the kernel is not clearly apart from the
        # next singular direction (the close pair beside the flat strip's nearly singular one) the
        # point says so by its kernel_ratio
        if sp.info["kernel_ratio"] > 10:
            assert sp.info["plane"] == "out-of-plane", (sp.label, sp.info)
        else:
            assert "uncertain" in sp.info["mode"]
        g = sp.params["gamma"]
        gap = min(abs(g - o) for j, o in enumerate(g0) if j != k)
        assert _det_sign(scene, main_b, g - 0.25 * gap) * _det_sign(scene, main_b, g + 0.25 * gap) < 0, sp.label
        _check_against_blocks(scene, main_b, sp, 0.25 * gap, mode=sp.info["kernel_ratio"] > 10)


def test_flat_bigon_w_over_t_12_points_are_simple_and_out_of_plane():
    """w/t = 12 from 0.5 to 8 deg: nine simple out-of-plane points; at three of them the gap in the
    singular values alone reads a double point (``sv_multiplicity`` 2) that det F_u refutes."""
    scene = build_scene("bigon", w_over_t=12.0)
    br = trace_tree(scene, "gamma", 0.5 * DEG, 8.0 * DEG, progress=False)[0]
    bps = br.specials("bp")
    g = [s.params["gamma"] for s in bps]
    assert len(bps) == 9
    assert sum(1 for s in bps if s.info.get("sv_multiplicity") == 2) >= 1
    for k, sp in enumerate(bps):
        assert sp.multiplicity == 1 and sp.info["plane"] == "out-of-plane", (sp.label, sp.info)
        gap = min(abs(g[k] - o) for j, o in enumerate(g) if j != k)
        assert _det_sign(scene, br, g[k] - 0.25 * gap) * _det_sign(scene, br, g[k] + 0.25 * gap) < 0, sp.label
        _check_against_blocks(scene, br, sp, 0.25 * gap)


@pytest.mark.parametrize("w_over_t, b1_deg", [(1.01, 176.4213), (1.05, 162.6625)])
def test_nearly_square_section_bigon_one_late_pitchfork_and_its_branch(tmp_path, w_over_t, b1_deg):
    """w/t = 1.01 and 1.05 from 1 deg with switching: the one branch point sits close to 180 deg
    (paper: 176.4 for 1.01); simple (det F_u changes sign), symmetric out-of-plane, and its branch
    is traced on both sides to the bound."""
    out = tmp_path / "b.h5"
    assert main(["trace", "bigon", "--w-over-t", str(w_over_t), "--from", "1", "--to", "180", "--switch", "all",
                 "--out", str(out)]) == 0
    branches = C.load(out)
    assert list(branches) == ["main", "main-B1"]
    (b1,) = branches["main"].specials("bp")
    assert math.degrees(b1.params["gamma"]) == pytest.approx(b1_deg, abs=1e-4)
    assert b1.multiplicity == 1 and b1.info["mode"].startswith("out-of-plane, symmetric")
    scene = build_scene("bigon", w_over_t=w_over_t)
    g, d = b1.params["gamma"], 0.05 * DEG
    assert _det_sign(scene, branches["main"], g - d) * _det_sign(scene, branches["main"], g + d) < 0
    _check_against_blocks(scene, branches["main"], b1, d)
    child = branches["main-B1"]
    assert child.status == "complete" and [s.kind for s in child.special] == ["end", "end"]
    assert np.max(np.abs(child.measures["alpha"])) > 1e-3


def test_flat_six_ring_all_inward_state_is_built_and_traced():
    """w/t = 20: Newton from the circle guess does not converge; the all-I state is built at
    w/t = 8 and continued in w/t, then traced a little in gamma."""
    from rodnet.scenes.ring_states import build_state

    scene = build_scene("ring", n=6, w_over_t=20.0, cells="IIIIII")
    u = build_state(6, "IIIIII", 10 * DEG, w_over_t=20.0)
    p = scene.problem.param_values({"gamma": 10 * DEG, "w_over_t": 20.0})
    assert np.max(np.abs(np.asarray(scene.problem.residual(u, p)))) < 1e-9
    br = C.trace(scene.problem, u, "gamma", params={"gamma": 10 * DEG, "w_over_t": 20.0},
                 bounds=(10 * DEG, 12 * DEG), ds=0.05, ds_max=0.5, ds_min=1e-6, tol=1e-12)
    assert br.status == "complete" and br.special[-1].kind == "end"


def _ring_mirror(scene):
    """The matrix of the free ring's mirror z -> -z that swaps each cell's strips."""
    from rodnet.scenes.ring_symmetry import mirror_permutation, mirror_signs

    return mirror_matrix(mirror_signs(scene), mirror_permutation(scene))


def _mirror_block_signs(scene, branch, mirror):
    """Per stored point of a mirror-symmetric branch: the signs of det of F_u's even and odd blocks."""
    jac_of = scene.jitted("jacobian")
    jacs = [np.asarray(jac_of(np.asarray(branch.point(i).u), scene.params(**branch.point(i).params)))
            for i in range(len(branch))]
    blocks = MirrorBlocks.at(mirror, jacs[0])
    return np.array([[np.linalg.slogdet(blocks.block(j, s))[0] for s in (1, -1)] for j in jacs])


@pytest.mark.slow
@pytest.mark.parametrize("w_over_t, g_build, ranges", [(20.0, 10.0, [(10.0, 0.5), (10.0, 180.0)]),
                                                        (1.5, 1.0, [(1.0, 180.0)])])
def test_flat_and_nearly_square_six_ring_all_inward_has_no_branch_point(w_over_t, g_build, ranges):
    """The all-I 6-ring at w/t = 20 (very flat; built through w/t) and 1.5: no branch point is
    reported from 0.5 (or 1) to 180 deg, and none is missed: F_u split by the ring's mirror (z -> -z
    with each cell's strips swapped) into its symmetric and antisymmetric blocks, both keep the sign
    of their determinant at every stored point (numpy, independent of the tracer)."""
    from rodnet.scenes.ring_states import build_state

    scene = build_scene("ring", n=6, w_over_t=w_over_t, cells="IIIIII")
    mirror = _ring_mirror(scene)
    u = build_state(6, "IIIIII", g_build * DEG, w_over_t=w_over_t)
    assert np.max(np.abs(mirror @ u - u)) < 1e-9  # the state is its own mirror image
    for g0, g1 in ranges:
        br = C.trace(scene.problem, u, "gamma", params={"gamma": g0 * DEG, "w_over_t": w_over_t},
                     bounds=(min(g0, g1) * DEG, max(g0, g1) * DEG), direction=1 if g1 > g0 else -1,
                     **{**DEFAULT_OPTIONS, "max_points": 600})
        assert br.status == "complete" and abs(math.degrees(br.params["gamma"][-1]) - g1) < 1e-9
        assert br.specials("bp") == [] and br.specials("fold") == []
        signs = _mirror_block_signs(scene, br, mirror)
        assert np.all(signs == signs[0]), np.flatnonzero(np.any(signs != signs[0], axis=1))


@pytest.mark.slow
@pytest.mark.parametrize("w_over_t, window, printed", [(20.0, (38.0, 50.0), 43.96), (1.5, (70.0, 80.0), 75.32)])
def test_six_ring_three_loop_double_point_when_flat_and_nearly_square(w_over_t, window, printed):
    """The three-loop's pitchfork (Table 1) traced directly at w/t = 20 and 1.5, not by the locus
    from w/t = 8: one double point at the printed angle (to half its last digit), out of the plane.
    Independent: the three-loop is its own mirror image, and from separate solves two singular
    values of the antisymmetric block of F_u dip there (none of the symmetric block), whose
    determinant keeps its sign (an even crossing); the whole F_u agrees."""
    from rodnet.scenes.ring import ring

    scene = ring(6, w_over_t)
    mirror = _ring_mirror(scene)
    g0 = window[0] * DEG
    u0 = np.asarray(scene.start(g0, "three-loop"))
    assert np.max(np.abs(mirror @ u0 - u0)) < 1e-12
    br = C.trace(scene.problem, u0, "gamma", params={"gamma": g0, "w_over_t": w_over_t}, bounds=(g0, window[1] * DEG),
                 direction=1, **{**DEFAULT_OPTIONS, "max_points": 400})
    (bp,) = br.specials("bp")
    g = bp.params["gamma"]
    assert bp.multiplicity == 2 and abs(math.degrees(g) - printed) <= 0.005, (bp.multiplicity, math.degrees(g))
    ev = mirror_evidence(scene, br, g, 0.01 * DEG, mirror)
    assert ev.dips == {"in-plane": 0, "out-of-plane": 2} and ev.consistent(), ev
    assert ev.multiplicity == bp.multiplicity and ev.plane == bp.info["plane"] == "out-of-plane", (ev, bp.info)
    d = 0.01 * DEG
    svs, signs = [], []
    for x in (g - d, g, g + d):
        jac = jacobian_at(scene, br, x)[1]
        svs.append(np.linalg.svd(jac, compute_uv=False))
        signs.append(np.linalg.slogdet(jac)[0])
    side = min(svs[0][-2], svs[2][-2])
    assert svs[1][-2] < 1e-3 * side and svs[1][-3] > 0.1 * min(svs[0][-3], svs[2][-3]), [s[-3:] for s in svs]
    assert signs[0] == signs[2]
