"""The diagram as `rodnet plot` draws it, read back from the SVG it writes (a CLI subprocess):
labels of close points shown once each, one colour per branch past ten, the energy axis defined,
the stability dashes in the legend; and the fast notebooks stored with their figures."""

import json
import pathlib
import re
import subprocess
import sys

import numpy as np

from continuation.branch import Branch, Point, SpecialPoint
from continuation.store import save_branch

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _branch(name, xs, ys, stab, specials=()):
    b = Branch("gamma", ("gamma",), ("alpha", "epsilon"), 1, name=name, units={"gamma": "rad", "alpha": "rad"})
    for i, (x, y) in enumerate(zip(xs, ys)):
        b.append(Point(u=np.zeros(1), params={"gamma": x}, measures={"alpha": y, "epsilon": 1.0 + y},
                       tangent=np.zeros(2), stability=int(stab[i])))
    for label, i in specials:
        b.add_special(SpecialPoint("bp", label, i, {"gamma": xs[i]}, {"alpha": ys[i], "epsilon": 1.0 + ys[i]}))
    return b


def test_rodnet_plot_draws_labels_colours_energy_axis_and_stability_legend(tmp_path):
    xs = np.radians(np.linspace(1, 180, 200))
    close = [int(np.argmin(abs(np.degrees(xs) - g))) for g in (91.1, 91.7, 136.9, 137.0)]
    stab = (np.degrees(xs) > 91.4).astype(int)
    path = tmp_path / "twelve.h5"
    save_branch(_branch("main", xs, np.zeros_like(xs), stab, [(f"B{k + 1}", i) for k, i in enumerate(close)]), path, "main")
    for k in range(1, 12):
        save_branch(_branch(f"b{k}", xs, 0.01 * k * np.sin(xs), stab), path, f"b{k}")
    rc = tmp_path / "mpl"
    rc.mkdir()
    (rc / "matplotlibrc").write_text("svg.fonttype: none\n")  # keep the SVG's texts as text
    out = tmp_path / "fig.svg"
    proc = subprocess.run([sys.executable, "-m", "rodnet.cli", "plot", str(path), "--x", "gamma", "--y", "epsilon",
                           "--out", str(out)], capture_output=True, text=True, cwd=tmp_path,
                          env={"MPLCONFIGDIR": str(rc), "PATH": "/usr/bin:/bin", "JAX_PLATFORMS": "cpu",
                               "RODNET_JAX_CACHE": "off", "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    svg = out.read_text()
    texts = [re.sub(r"\s+", " ", t).strip() for t in re.findall(r"<text[^>]*>(.*?)</text>", svg, flags=re.S)]
    labels = sorted(x for t in texts if re.fullmatch(r"B\d(/B\d)*", t) for x in t.split("/"))
    assert labels == ["B1", "B2", "B3", "B4"], texts  # every point labelled once
    assert any("elastic energy" in t and "GJ" in t for t in texts), texts
    assert "stable" in texts and "unstable" in texts, texts
    strokes = set(re.findall(r"stroke: ?(#[0-9a-fA-F]{6})", svg))
    assert len(strokes) >= 12, strokes  # twelve branches, twelve colours (and the black of the axes)


def test_fast_notebooks_are_stored_with_their_figures():
    for name in ("01_bigon.ipynb", "03_fifteen_ring.ipynb"):  # notebooks/store_outputs.py
        nb = json.loads((ROOT / "notebooks" / name).read_text())
        outputs = [o for c in nb["cells"] if c["cell_type"] == "code" for o in c.get("outputs", [])]
        assert any("image/png" in o.get("data", {}) for o in outputs), name
        assert not any(o.get("output_type") == "error" for o in outputs), name
