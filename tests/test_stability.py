"""Stability of equilibria (rodnet.stability): known answers first, then the bigon.

* Euler's columns: the index of the straight strip changes at P l^2/EI = pi^2/4
  (clamped--free) and 4 pi^2 (clamped--clamped, one clamp sliding axially); the
  zero of the lowest eigenvalue is located by a secant and compared with the
  formula; the strong axis adds a second direction at 4x the weak load.
* Convergence: the lowest eigenvalues converge like h^2 (successive differences
  shrink by ~4) and the Lagrange multipliers match the discrete gradient to O(h^2)
  under gravity (a wrong sign of the gravity work would leave an O(1) residual).
* Continuation: ``rodnet trace column --stability`` stores the index; it changes
  exactly at the located branch point, which sits at pi^2/4.
* The planar w/t = 2 bigon: its branch points are located here by bisection on
  the sign of det F_u (the shooting Jacobian, independent of the stability
  code) inside brackets around 45.49, 91.11, 91.72, 136.92, 136.97 deg; the index
  is 0 below the first and grows by exactly one across each, 0.01 deg on either
  side. The unstable mode above B1 has the symmetry class the continuation
  reports for the kernel at B1.
* Slow: the buckled branch born at B1 is stable everywhere, the S branch born at
  B2 is unstable (index >= 1) away from 180 deg.
"""

import json
import math

import numpy as np
import pytest

import continuation as C
from rodnet.cli import main
from rodnet.modes import planar_mode_class
from rodnet.network import Attach, Clamped, FreeRigid, Network, Node, NetworkError, SlidingClamp, Strip
from rodnet.material import Rigidities
from rodnet.scenes import build_scene
from rodnet.stability import StabilityError, mode_shape, stability

DEG = math.pi / 180


def lowest_zero(scene, p_name, x0, x1, elements=(32, 64)):
    """Zero of the lowest (extrapolated) eigenvalue between ``x0`` and ``x1`` by the secant
    method on the exact straight states of the column scene."""

    def f(x):
        r = stability(scene, scene.start(x), {p_name: x}, elements=elements, n_modes=1)
        return float(r.extrapolated[0])

    f0, f1 = f(x0), f(x1)
    assert f0 > 0 > f1
    for _ in range(8):
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        x0, f0, x1, f1 = x1, f1, x2, f(x2)
        if abs(x1 - x0) < 1e-10 * abs(x1):
            break
    return x1


@pytest.mark.parametrize("ends,critical", [("clamped-free", math.pi**2 / 4), ("clamped-sliding", 4 * math.pi**2)])
def test_euler_column_index_changes_at_the_euler_load(ends, critical):
    scene = build_scene("column", ends=ends)
    below = stability(scene, scene.start(0.97 * critical), {"P": 0.97 * critical})
    above = stability(scene, scene.start(1.03 * critical), {"P": 1.03 * critical})
    assert below.index == 0 and below.converged
    assert above.index == 1 and above.converged
    P0 = lowest_zero(scene, "P", 0.97 * critical, 1.03 * critical)
    assert abs(P0 / critical - 1) < 1e-5, (P0, critical)
    # the mode of the weak axis (d1 = z): the deflection is along y
    dX = above.displacements[0]
    assert np.linalg.norm(dX[..., 1]) > 0.999 * np.linalg.norm(dX)


def test_strong_axis_adds_a_second_unstable_direction():
    scene = build_scene("column", ends="clamped-free", w_over_t=2.0)
    a, b = scene.shooting.network.strips[0].material({})
    strong = math.pi**2 / 4 * b / a  # the strong axis, in units of the weak rigidity
    assert stability(scene, scene.start(0.98 * strong), {"P": 0.98 * strong}).index == 1
    r = stability(scene, scene.start(1.02 * strong), {"P": 1.02 * strong})
    assert r.index == 2
    dX = r.displacements[1]  # the second negative direction deflects along z
    assert np.linalg.norm(dX[..., 2]) > 0.999 * np.linalg.norm(dX)


def test_eigenvalues_converge_like_h2_and_multipliers_under_gravity():
    scene = build_scene("column", ends="clamped-free", gravity=2.0)
    p = scene.params(P=0.3)
    res = C.newton(scene.problem, scene.start(0.3), p)
    assert bool(res.converged)
    r = stability(scene, res.u, p, elements=(8, 16, 32, 64), n_modes=3)
    e = np.array([ev for _, ev in r.refinement])  # (4, 3)
    d = np.abs(np.diff(e, axis=0))  # successive differences
    ratio = d[:-1] / d[1:]
    assert np.all((ratio > 3.5) & (ratio < 4.5)), ratio
    # multipliers: |grad V - J^T lambda| / |grad V| = O(h^2)
    resid = [stability(scene, res.u, p, elements=n, n_modes=1).multiplier_residual for n in (16, 32)]
    assert resid[1] < 1e-3 and 3.5 < resid[0] / resid[1] < 4.5, resid


def test_trace_with_stability_changes_index_at_the_located_branch_point(tmp_path):
    out = tmp_path / "column.h5"
    rc = main(["trace", "column", "--ends", "clamped-free", "--param", "P", "--from", "1", "--to", "4",
               "--stability", "--stability-every", "2", "--out", str(out)])
    assert rc == 0
    br = C.load(str(out), "main")
    (bp,) = br.specials("bp")
    assert abs(bp.params["P"] - math.pi**2 / 4) < 1e-6
    stab = br.stability
    known = np.flatnonzero(stab >= 0)
    assert known.size >= len(br) // 2
    assert bp.index - 1 in known and bp.index + 1 in known  # both sides of the special point
    before = stab[known[known < bp.index]]
    after = stab[known[known > bp.index]]
    assert np.all(before == 0) and np.all(after == 1)
    # the unstable mode above the Euler load, rendered from the file
    png = tmp_path / "mode.png"
    assert main(["render", str(out), "--branch", "main", "--at", "P=3", "--mode", "1", "--out", str(png)]) == 0
    assert png.stat().st_size > 1000
    # the diagram: solid where stable, dashed where unstable
    import matplotlib

    matplotlib.use("Agg")
    from rodnet.plot import diagram

    ax = diagram([br], "P", "epsilon")
    styles = {line.get_linestyle() for line in ax.get_lines() if len(line.get_xdata()) > 1}
    assert styles == {"-", "--"}


def test_info_json_lists_the_stability_runs(tmp_path, capsys):
    out = tmp_path / "column.h5"
    assert main(["trace", "column", "--param", "P", "--from", "2", "--to", "3", "--stability", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    runs = info["branches"][0]["stability"]
    assert [r["index"] for r in runs] == [0, 1]
    assert runs[0]["max"] <= math.pi**2 / 4 + 1e-6 <= runs[1]["min"] + 2e-6


# ----------------------------------------------------------------------------- the bigon
@pytest.fixture(scope="module")
def bigon():
    return build_scene("bigon", w_over_t=2.0)


def _det_sign(bigon, g):
    p = bigon.params(gamma=g)
    jac = bigon.jitted("jacobian")
    return np.linalg.slogdet(np.asarray(jac(bigon.start(g), p)))[0]


def _bisect_bp(bigon, lo_deg, hi_deg):
    lo, hi = lo_deg * DEG, hi_deg * DEG
    slo = _det_sign(bigon, lo)
    assert slo * _det_sign(bigon, hi) < 0, (lo_deg, hi_deg)
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        if _det_sign(bigon, mid) == slo:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


BRACKETS = [(45.0, 46.0), (90.8, 91.4), (91.5, 92.0), (136.90, 136.94), (136.95, 136.99)]


def test_planar_bigon_index_grows_by_one_at_every_branch_point(bigon):
    bps = [_bisect_bp(bigon, lo, hi) for lo, hi in BRACKETS]
    assert all(b - a > 0.03 * DEG for a, b in zip(bps, bps[1:]))
    r0 = stability(bigon, bigon.start(20 * DEG), {"gamma": 20 * DEG})
    assert r0.index == 0 and r0.lowest > 0.5
    delta = 0.01 * DEG
    for k, g in enumerate(bps):
        left = stability(bigon, bigon.start(g - delta), {"gamma": g - delta}, n_modes=8)
        right = stability(bigon, bigon.start(g + delta), {"gamma": g + delta}, n_modes=8)
        assert (left.index, right.index) == (k, k + 1), (k, g / DEG, left.extrapolated, right.extrapolated)
    end = stability(bigon, bigon.start(179 * DEG), {"gamma": 179 * DEG})
    assert end.index == 5 and end.converged


def test_unstable_mode_above_b1_has_the_kernel_class_at_b1(bigon):
    g1 = _bisect_bp(bigon, *BRACKETS[0])
    u = bigon.start(g1)
    p = bigon.params(gamma=g1)
    # kernel of F_u at B1 (smallest right singular vector), classified by the scene
    J = np.asarray(bigon.jitted("jacobian")(u, p))
    kernel = np.linalg.svd(J)[2][-1]
    z = np.concatenate([kernel, [0.0]])[:, None]
    described = bigon.problem.describe_kernel(np.asarray(u), {"gamma": g1, "w_over_t": 2.0}, z)
    g = g1 + 1.0 * DEG
    r = stability(bigon, bigon.start(g), {"gamma": g})
    assert r.index == 1
    mine = planar_mode_class(r.displacements[0], (0.0, 1.0, 0.0), np.diag([1.0, 1.0, -1.0]), [(0, 1)])
    assert mine["mode"] == described["mode"], (mine, described)
    X, d1 = mode_shape(bigon, (bigon.start(g), {"gamma": g}), r, 0, amplitude=0.05)
    assert X.shape == (2, r.elements + 1, 3) and np.all(np.isfinite(X))
    assert abs(np.max(np.linalg.norm(X - mode_shape(bigon, (bigon.start(g), {"gamma": g}), r, 0, 0.0)[0],
                                      axis=-1)) - 0.05) < 1e-12


# ----------------------------------------------------------------------------- errors, node kind
def test_applied_moment_is_refused_and_sliding_clamp_counts():
    strip = Strip("1", Rigidities(0.1, 0.4))
    net = Network((Node("A", Clamped(), (Attach("1", 0),)),
                   Node("B", FreeRigid(moment=(0.0, 0.0, "m")), (Attach("1", 1),))), (strip,))
    from rodnet.stability import _check

    with pytest.raises(StabilityError, match="moment"):
        _check(net, {"m": 0.5})
    _check(net, {"m": 0.0})  # a vanishing moment is fine
    sc = SlidingClamp(axis=(0.0, 2.0, 0.0), force="P")
    assert sc.axis == (0.0, 1.0, 0.0)
    assert np.allclose(sc.across @ np.asarray(sc.axis), 0.0)
    assert sc.n_unknowns(2) == sc.n_conditions(2) == 14
    back = Network.from_json(Network((Node("A", Clamped(), (Attach("1", 0),)), Node("B", sc, (Attach("1", 1),))),
                                     (strip,)).to_json())
    assert back.nodes[1].kind == sc
    with pytest.raises(NetworkError, match="axis"):
        SlidingClamp(axis=(0.0, 0.0, 0.0))


@pytest.mark.slow
def test_bigon_b1_branch_stable_and_s_branch_unstable(bigon):
    from rodnet.stability import stability_index
    from rodnet.study import DEFAULT_OPTIONS

    hook = stability_index(bigon)
    g0 = 30 * DEG
    planar = C.trace(bigon.problem, np.asarray(bigon.start(g0)), "gamma", params=bigon.params(gamma=g0),
                     bounds=(g0, 100 * DEG), **DEFAULT_OPTIONS)
    for label, expect in (("B1", "stable"), ("B2", "unstable")):
        start = C.switch(planar, label)[0]
        child = C.trace_both(bigon.problem, start, bounds=(1 * DEG, 180 * DEG), stability=hook, stability_every=3,
                             name=label, **DEFAULT_OPTIONS)
        g = child.params["gamma"]
        st = child.stability
        alpha = np.abs(child.measures["alpha"])
        known = (st >= 0) & (alpha > 1 * DEG) & (g < 179 * DEG)  # off the junction and the 180-deg end
        assert known.sum() >= 5
        if expect == "stable":
            assert np.all(st[known] == 0), st
        else:
            assert np.all(st[known] >= 1), st


def test_index_between_close_branch_points_is_read_off_each_side(tmp_path, capsys):
    """w/t = 3, 1 -> 60 deg: B2 (43.137) and B3 (44.075) have no traced point between them. The index is
    evaluated just off each side of every special point, and the runs are bounded by the located points;
    the index between B2 and B3 is checked by a separate stability computation at their midpoint."""
    out = tmp_path / "s3.h5"
    assert main(["trace", "bigon", "--w-over-t", "3", "--from", "1", "--to", "60", "--stability",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["branches"][0]
    bps = [s["params"]["gamma"] for s in info["special"] if s["kind"] == "bp"]
    assert len(bps) == 3 and bps[1] - bps[0] > 20 and bps[2] - bps[1] == pytest.approx(0.938, abs=0.01)
    runs = [(r["index"], r["min"], r["max"]) for r in info["stability"]]
    assert [r[0] for r in runs] == [0, 1, 2, 3]
    np.testing.assert_allclose([r[1] for r in runs], [1.0] + bps, rtol=0, atol=1e-9)
    np.testing.assert_allclose([r[2] for r in runs], bps + [60.0], rtol=0, atol=1e-9)
    br = C.load(out, "main")
    for sp in br.specials("bp"):
        before, after = sp.info["stability_sides"]
        assert after == before + 1 and 0 < sp.info["side_offset"] <= 1e-3
    scene = build_scene("bigon", w_over_t=3.0)
    g = 0.5 * (bps[1] + bps[2]) * DEG
    i = int(np.argmin(np.abs(br.params["gamma"] - g)))
    res = C.newton(scene.problem, br.point(i).u, {**br.point(i).params, "gamma": g})
    assert bool(res.converged)
    assert stability(scene, np.asarray(res.u), {"gamma": g}).index == 2
