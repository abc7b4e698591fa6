"""The notebooks 01 and 02 run top to bottom at their small size (``BERT_GYM_NOTEBOOK_SMALL=1``)."""

from __future__ import annotations

import base64
import struct
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
KERNEL = "python3"
CELL_TIMEOUT = 300  # s per cell


@pytest.fixture(autouse=True)
def _small(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BERT_GYM_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("MUJOCO_GL", "egl")


@pytest.mark.parametrize("name", ["01_quickstart.ipynb", "02_terrain_suite.ipynb"])
def test_notebook_runs(name: str, tmp_path: Path) -> None:
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:
        pytest.skip(f"no Jupyter kernel {KERNEL!r} (pip install ipykernel)")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name=KERNEL, resources={"metadata": {"path": tmp_path}}
    )
    client.execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2
    for image in images:  # every figure is a readable, non-empty PNG
        png = base64.b64decode(image["data"]["image/png"])
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = struct.unpack(">II", png[16:24])
        assert width >= 100 and height >= 100
