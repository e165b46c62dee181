"""The tutorial notebook (docs/first-hour.ipynb) runs top to bottom and is kept without outputs."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="the tutorial's test needs nbformat and "
                               "nbclient (pip install 'vservo[test]'; `make test` installs them)")
nbclient = pytest.importorskip("nbclient", reason="the tutorial's test needs nbclient "
                               "(pip install 'vservo[test]'; `make test` installs it)")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "first-hour.ipynb"


def test_the_notebook_is_kept_without_outputs():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code, "the tutorial has code"
    assert all(not cell.outputs and cell.execution_count is None for cell in code)


@pytest.mark.slow
def test_the_tutorial_runs_top_to_bottom(monkeypatch, tmp_path):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT)}})
    client.execute()    # a cell that raises fails here, naming the cell
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert all(cell.outputs for cell in code[1:]), "every step shows what it computed"
    text = "".join(output.get("text", "") for cell in code for output in cell.outputs)
    assert "Traceback" not in text and "NO " not in text, text[-2000:]
