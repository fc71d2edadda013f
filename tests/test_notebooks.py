"""The example notebooks run from top to bottom (nbclient), so that they never rot."""

from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "examples" / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="pip install \".[test]\" (nbformat)")
    nbclient = pytest.importorskip("nbclient", reason="pip install \".[test]\" (nbclient)")
    pytest.importorskip("ipykernel", reason="pip install \".[test]\" (ipykernel)")
    nb = nbformat.read(path, as_version=4)
    # the notebook's runs/ directory goes into tmp_path; the kernel is this interpreter
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    if path.stem == "small_run":
        assert "completed -> runs/notebook" in text and "tau_plate = " in text and "last frame: contact number" in text
        images = [o for o in outputs if o.output_type in ("display_data", "execute_result") and "image/png" in o.data]
        assert len(images) == 3  # the split, the class fractions, the snapshot
        assert (tmp_path / "runs" / "notebook" / "summary.json").exists()
