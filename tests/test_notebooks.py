"""The notebooks run top to bottom (at smoke size)."""

import os

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "notebooks")


@pytest.mark.parametrize("name", ["quickstart.ipynb"])
def test_notebook_runs_at_smoke_size(name, tmp_path, monkeypatch):
    monkeypatch.setenv("MJX_DEX_SMOKE", "1")
    monkeypatch.setenv("MJX_DEX_OUTPUT_DIR", str(tmp_path))
    notebook = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
    NotebookClient(notebook, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = "".join(o.get("text", "") for cell in notebook.cells for o in cell.get("outputs", []))
    assert "evaluation return:" in outputs
    assert os.path.isdir(tmp_path / "quickstart")
