"""Execute the fast notebooks and store their outputs, so that a reader sees the figures
on a repository browser without running anything.

Each notebook whose metadata does not mark it ``slow`` is run top to bottom in a fresh
``python3`` kernel (working directory: a temporary one, as in ``tests/test_notebooks.py``)
and written back with its outputs.

Run:  python notebooks/store_outputs.py [NOTEBOOK ...]
"""

from __future__ import annotations

import pathlib
import sys
import tempfile

import nbclient
import nbformat

HERE = pathlib.Path(__file__).resolve().parent


def store(path: pathlib.Path) -> None:
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as tmp:
        nbclient.NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": tmp}}).execute()
    nbformat.write(nb, path)


def main(argv: list[str]) -> int:
    paths = [pathlib.Path(p) for p in argv] or sorted(HERE.glob("*.ipynb"))
    for path in paths:
        meta = nbformat.read(path, as_version=4).metadata.get("rodnet", {})
        if meta.get("slow") and not argv:
            print(f"{path.name}: slow, skipped (name it to run it)")
            continue
        store(path)
        print(f"{path.name}: outputs stored")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
