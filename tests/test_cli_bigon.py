"""The command line on a short bigon study: trace with switching, locus, render, plot, resume."""

import json
import math

import numpy as np
import pytest

from continuation.store import load
from rodnet.cli import main


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "b.h5"
    assert main(["trace", "bigon", "--w-over-t", "2", "--from", "40", "--to", "50", "--switch", "first",
                 "--out", str(path)]) == 0
    return path


def test_trace_with_switch_stores_child(study):
    branches = load(study)
    assert list(branches) == ["main", "main-B1"]
    main_b = branches["main"]
    b1 = main_b.find("B1")
    assert round(math.degrees(b1.params["gamma"]), 1) == 45.5
    child = branches["main-B1"]
    assert child.parent == "main" and child.parent_point == b1.index
    assert np.max(np.abs(child.measures["alpha"])) > 0.1


def test_existing_branch_not_replaced(study, capsys):
    before = load(study, "main").u.copy()
    code = main(["trace", "bigon", "--w-over-t", "2", "--from", "40", "--to", "45", "--out", str(study)])
    assert code == 2
    assert "already exists" in capsys.readouterr().err
    np.testing.assert_array_equal(load(study, "main").u, before)


def test_locus_cli(study, capsys):
    assert main(["locus", str(study), "--branch", "main", "--point", "B1", "--param2", "w_over_t",
                 "--from", "1.5", "--to", "3"]) == 0
    loc = load(study, "main-B1-locus")
    w, g = loc.params["w_over_t"], loc.params["gamma"]
    assert w.min() == pytest.approx(1.5, abs=1e-9) and w.max() == pytest.approx(3.0, abs=1e-9)
    # at w/t = 2 the locus passes through the B1 of the traced branch
    assert math.degrees(np.interp(2.0, w[np.argsort(w)], g[np.argsort(w)])) == pytest.approx(45.49, abs=0.02)
    assert np.all(np.diff(g[np.argsort(w)]) < 0)  # B1 moves to smaller gamma for flatter strips
    assert np.max(np.abs(loc.measures["delta"])) < 1e-10  # the symmetric system stays symmetric


def test_render_plot_resume(study, tmp_path, capsys):
    out = tmp_path / "r.png"
    assert main(["render", str(study), "--branch", "main-B1", "--at", "gamma=48", "--out", str(out)]) == 0
    assert out.stat().st_size > 5000
    fig = tmp_path / "p.png"
    assert main(["plot", str(study), "--x", "gamma", "--y", "alpha", "--branch", "main", "--branch", "main-B1",
                 "--out", str(fig)]) == 0
    assert fig.stat().st_size > 5000
    capsys.readouterr()
    assert main(["resume", str(study), "--branch", "main"]) == 0
    assert "nothing to resume" in capsys.readouterr().out
    assert main(["info", str(study), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [b["name"] for b in data["branches"]] == ["main", "main-B1", "main-B1-locus"]


def test_info_shows_units_and_the_mode_of_each_branch_point(study, capsys):
    capsys.readouterr()
    assert main(["info", str(study)]) == 0
    out = capsys.readouterr().out
    assert "gamma in [40, 50] deg" in out
    b1 = next(line for line in out.splitlines() if line.strip().startswith("B1"))
    assert "deg" in b1 and "out-of-plane, symmetric under the mirror between the strips" in b1
    assert "(+-" in b1  # the width of the bracket it was located in (degrees)
    assert main(["info", str(study), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    sp = next(s for s in data["branches"][0]["special"] if s["label"] == "B1")
    assert sp["mode"].startswith("out-of-plane")
    # located to the tolerance: 1e-8 rad (in arclength) at most, shown in degrees
    assert 0 <= sp["located_within"] <= math.degrees(1e-8)
