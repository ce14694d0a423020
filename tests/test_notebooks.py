"""Every notebook in notebooks/ executes top to bottom (nbclient), stored without outputs."""

import glob
import os
import re
import time

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))


def test_there_are_notebooks():
    names = {os.path.basename(p) for p in NOTEBOOKS}
    assert {"01_quickstart.ipynb", "02_escape_rates.ipynb", "03_fixed_points.ipynb",
            "04_bowl_depths.ipynb", "05_poincare_sections.ipynb", "06_speed_accuracy.ipynb"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_stored_without_outputs_or_machine_paths(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None
            # no absolute paths: string literals starting with "/" or a drive letter
            assert not re.search(r"""["'](/|[A-Za-z]:\\\\)""", cell.source), cell.source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_runs(path, monkeypatch):
    # as Jupyter runs it: ipykernel's own backend (inline), which the package must not replace
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("import matplotlib; print('BACKEND', matplotlib.get_backend())"))
    t0 = time.perf_counter()
    client = nbclient.NotebookClient(nb, timeout=60, kernel_name="python3",
                                     resources={"metadata": {"path": os.path.dirname(path)}})
    client.execute()
    elapsed = time.perf_counter() - t0
    assert elapsed < 60, f"{os.path.basename(path)} took {elapsed:.0f} s"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.get("output_type") == "error"]
    assert not errors
    # a cell ending in a figure (``fig``) shows it as an image, not as "<Figure size ...>"
    for c in nb.cells:
        if c.cell_type == "code" and re.fullmatch(r"fig\w*", c.source.strip().splitlines()[-1].strip()):
            assert any("image/png" in o.get("data", {}) for o in c.outputs), c.source
    backend = "".join(o.get("text", "") for o in nb.cells[-1].outputs)
    assert "inline" in backend.lower(), backend
