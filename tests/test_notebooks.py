"""Every notebook in notebooks/ runs top to bottom, headless, without error.

Notebooks assert their own checks in code cells, so an executed notebook is a passed check.
They run with notebooks/ as working directory; display is static HTML only (no server).
"""

import importlib.util
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

TIMEOUT_S = 300
NEEDS = {"07_mujoco_side_by_side.ipynb": "mujoco"}     # notebook -> optional extra it imports


def _param(path: Path):
    extra = NEEDS.get(path.name)
    missing = extra is not None and importlib.util.find_spec(extra) is None
    reason = f"needs the optional extra [{extra}]: pip install 'coop_pin[{extra}]'"
    return pytest.param(path, id=path.name, marks=pytest.mark.skipif(missing, reason=reason))


NOTEBOOKS = [_param(p) for p in sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))]


@pytest.mark.parametrize("path", NOTEBOOKS)
def test_notebook_runs(path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
