"""The bifurcation diagram as a newcomer reads it: labels of close points apart, one colour per
branch, the energy axis defined, a legend for the stability dashes (synthetic branches, no JAX)."""

import matplotlib
import matplotlib.text

matplotlib.use("Agg")

import numpy as np

from continuation.branch import Branch, Point, SpecialPoint
from rodnet.plot import branch_colors, diagram


def _branch(name, xs, ys, stab=None, specials=()):
    b = Branch("gamma", ("gamma",), ("alpha", "epsilon"), 1, name=name, units={"gamma": "rad", "alpha": "rad"})
    for i, (x, y) in enumerate(zip(xs, ys)):
        b.append(Point(u=np.zeros(1), params={"gamma": x}, measures={"alpha": y, "epsilon": y * y},
                       tangent=np.zeros(2), stability=-1 if stab is None else int(stab[i])))
    for label, i in specials:
        b.add_special(SpecialPoint("bp", label, i, {"gamma": xs[i]}, {"alpha": ys[i], "epsilon": ys[i] ** 2}))
    return b


def test_labels_of_close_points_do_not_overlap():
    xs = np.radians(np.linspace(1, 180, 200))
    close = [int(np.argmin(abs(np.degrees(xs) - g))) for g in (91.1, 91.7, 136.9, 137.0)]
    b = _branch("main", xs, np.zeros_like(xs), specials=[(f"B{k + 1}", i) for k, i in enumerate(close)])
    ax = diagram([b], "gamma", "alpha")
    ax.figure.canvas.draw()
    boxes = [matplotlib.text.Text.get_window_extent(t) for t in ax.texts]  # the text, not its leader line
    # every label is shown (points on one spot share one, "B1/B2"), and no two overlap
    assert sorted(x for t in ax.texts for x in t.get_text().split("/")) == ["B1", "B2", "B3", "B4"]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (ax.texts[i].get_text(), ax.texts[j].get_text())


def test_twelve_branches_have_twelve_colours():
    xs = np.linspace(0.1, 1.0, 5)
    bs = [_branch(f"b{k}", xs, xs * k) for k in range(12)]
    ax = diagram(bs, "gamma", "alpha")
    colours = {tuple(np.round(matplotlib.colors.to_rgba(line.get_color()), 6)) for line in ax.get_lines()}
    assert len(colours) == 12
    assert len(set(map(str, branch_colors(30)))) == 30


def test_energy_axis_is_defined_and_stability_dashes_are_in_the_legend():
    xs = np.linspace(0.1, 1.0, 6)
    b = _branch("main", xs, xs, stab=[0, 0, 0, 1, 1, 1])
    ax = diagram([b], "gamma", "epsilon")
    assert "elastic energy" in ax.get_ylabel() and "GJ" in ax.get_ylabel()
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "stable" in names and "unstable" in names
