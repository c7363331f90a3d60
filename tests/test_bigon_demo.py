"""The bigon end to end: `rodnet demo` once, then the paper's section 5 checks on its file.

The demo traces the planar w/t = 2 branch from 1 to 180 degrees, locates and
switches at every branch point and stores everything in bigon.h5; the tests
below read that file (and the command line's JSON) and compare with the
paper's printed digits and with exact properties of the solutions.
"""

import json
import math

import numpy as np
import pytest

from continuation.store import load
from rodnet.cli import main


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def branches(demo):
    return load(demo / "bigon.h5")


def test_demo_writes_file_and_figure(demo):
    assert (demo / "bigon.h5").stat().st_size > 0
    assert (demo / "bigon.png").stat().st_size > 10_000


def test_planar_branch_points_match_paper(branches):
    planar = branches["main"]
    assert planar.status == "complete"
    gam = np.degrees(planar.params["gamma"])
    assert gam[0] == pytest.approx(1.0, abs=1e-12) and gam[-1] == pytest.approx(180.0, abs=1e-12)
    bps = planar.specials("bp")
    degs = [math.degrees(s.params["gamma"]) for s in bps]
    # the paper: B1 at 45.5 deg, B2 at 91.1 deg (digits printed)
    assert round(degs[0], 1) == 45.5
    assert round(degs[1], 1) == 91.1
    # further branch points below 180 deg, two of them within a fraction of a degree of another
    assert len(bps) >= 5
    gaps = np.diff(degs)
    assert np.min(gaps) < 1.0
    # the planar branch is planar: alpha = theta = 0, mu ~ 0
    assert np.max(np.abs(planar.measures["alpha"])) < 1e-10
    assert np.max(np.abs(planar.measures["mu_max"])) < 1e-12


def test_buckled_branch_halves_are_mirror_images(branches):
    planar = branches["main"]
    child = branches["main-B1"]
    assert child.parent == "main"
    assert child.parent_point == planar.find("B1").index
    g, alpha, eps = child.params["gamma"], child.measures["alpha"], child.measures["epsilon"]
    plus, minus = alpha > 1e-6, alpha < -1e-6
    assert plus.sum() > 3 and minus.sum() > 3
    # both halves reach 180 deg
    assert np.degrees(g[plus].max()) == pytest.approx(180.0, abs=1e-9)
    assert np.degrees(g[minus].max()) == pytest.approx(180.0, abs=1e-9)
    grid = np.linspace(max(g[plus].min(), g[minus].min()), math.pi, 25)
    a_plus = np.interp(grid, *_sorted(g[plus], alpha[plus]))
    a_minus = np.interp(grid, *_sorted(g[minus], alpha[minus]))
    np.testing.assert_allclose(a_plus, -a_minus, atol=2e-3)  # interpolation error of stored points
    e_plus = np.interp(grid, *_sorted(g[plus], eps[plus]))
    e_minus = np.interp(grid, *_sorted(g[minus], eps[minus]))
    np.testing.assert_allclose(e_plus, e_minus, rtol=1e-3)
    # past B1 the buckled bigon stores less energy than the planar one
    e_planar = np.interp(grid, planar.params["gamma"], planar.measures["epsilon"])
    assert np.all(e_plus[grid > planar.find("B1").params["gamma"] + 0.05] <
                  e_planar[grid > planar.find("B1").params["gamma"] + 0.05])
    assert np.max(np.abs(child.measures["mu_max"])) < 1e-12


def _sorted(x, y):
    order = np.argsort(x)
    return x[order], y[order]


def test_info_json(demo, capsys):
    capsys.readouterr()
    assert main(["info", str(demo / "bigon.h5"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [b["name"] for b in data["branches"]]
    assert names[0] == "main" and "main-B1" in names
    planar = data["branches"][0]
    assert set(planar) >= {"name", "param", "points", "status", "parent", "special"}
    b1 = [s for s in planar["special"] if s["label"] == "B1"][0]
    assert set(b1) >= {"kind", "label", "index", "params", "measures"}
    assert b1["kind"] == "bp"
    assert b1["params"]["gamma"] == pytest.approx(45.5, abs=0.05)  # degrees in info


def test_branch_points_classified_by_kernel_symmetry(branches):
    planar = branches["main"]
    bps = planar.specials("bp")
    for sp in bps:
        assert sp.info["plane"] == "out-of-plane"
        assert sp.info["parity_residual"] < 1e-6
    # the close pairs belong to different symmetry classes (their crossings cancel in det B)
    parities = [sp.info["mirror_parity"] for sp in bps[:5]]
    assert parities == ["symmetric", "symmetric", "antisymmetric", "symmetric", "antisymmetric"]
