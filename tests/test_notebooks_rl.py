"""The residual-RL and demonstration notebooks run top to bottom at their small size."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


@pytest.mark.parametrize(
    ("name", "claim"),
    [
        ("03_residual_rl.ipynb", "zero residual == expert, bit for bit: True"),
        ("04_demonstrations.ipynb", "replay reproduces the observations: True"),
    ],
)
def test_notebook_runs_small(name: str, claim: str, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("BERT_GYM_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the notebooks' mkdtemp folders go here
    book = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(
        book, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for cell in book.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert claim in text
