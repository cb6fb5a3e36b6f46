"""The notebooks run top to bottom (fast mode: ``DRAKE_TELEOP_FAST=1``).

Adding a notebook is one line in ``NOTEBOOKS``.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

#: Each notebook runs whole simulations and fits in a kernel of its own.
pytestmark = pytest.mark.slow

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"

NOTEBOOKS = [
    "toy_2d.ipynb",
    "valve_teleop.ipynb",
]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, monkeypatch):
    path = NOTEBOOK_DIR / name
    assert path.is_file(), f"missing notebook {path}"
    nb = nbformat.read(path, as_version=4)
    # The kernel inherits this environment: fast mode, and one thread per library.
    monkeypatch.setenv("DRAKE_TELEOP_FAST", "1")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK_DIR)}}
    )
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend draws PNGs
    client.execute()  # raises CellExecutionError, with the cell and traceback, on failure
    # The notebooks are read for their pictures: each shows at least one.
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{name} shows no figure"
