"""Hard cases the field knows: a flat strip's nearly singular modes at small angles.

The planar bigon at w/t = 8 keeps two small singular values of F_u along the whole
branch below 10 deg (about 3e-4 and 1e-7): a branch point's kernel read from the gap
in the singular values alone looked double at B1 (3.3001 deg) and its switch failed.
The multiplicity is checked here against an independent computation: the sign of
det F_u (numpy, from separate Newton solves) on both sides of each point -- an odd
change is an odd number of crossing eigenvalues.
"""

import math

import numpy as np

import continuation as C
from rodnet.cli import main
from rodnet.registry import build_scene

DEG = math.pi / 180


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
    assert "sv_multiplicity" in bps[0].info  # the gap reading (2) was seen and overruled by the dip test
    child = branches["main-B1"]
    assert child.status == "complete" and len(child) > 10
    assert np.max(np.abs(child.measures["alpha"])) > 1e-3  # it leaves the plane
