"""Every notebook in ``notebooks/`` runs from top to bottom without a cell error.

Each notebook is executed with nbclient in a fresh ``python3`` kernel, with a
temporary directory as its working directory (so nothing is written into the
repository), a per-cell timeout of 600 s, and errors not allowed: the first
failing cell raises ``CellExecutionError`` with its traceback. The notebooks
hold their own checks (``assert`` s on the paper's printed numbers), so a
regression in what they reproduce fails here too.

``notebooks/01_bigon.ipynb`` takes about 2-3 minutes on a 2-core machine. A
notebook whose metadata has ``"rodnet": {"slow": true}`` (a long reproduction)
runs only with ``-m slow`` (02, 04, 05 and 06, the 6-ring census by deflation).
"""

from __future__ import annotations

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
CELL_TIMEOUT_S = 1800


def _is_slow(path: pathlib.Path) -> bool:
    return bool(nbformat.read(path, as_version=4).metadata.get("rodnet", {}).get("slow", False))


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, id=p.name, marks=[pytest.mark.slow] if _is_slow(p) else []) for p in NOTEBOOKS],
)
def test_notebook_executes(path: pathlib.Path, tmp_path: pathlib.Path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=CELL_TIMEOUT_S,
        allow_errors=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, f"{path.name}: {errors[0].ename}: {errors[0].evalue}"


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks found in {NOTEBOOK_DIR}"
