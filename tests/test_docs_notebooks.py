"""The executed copies in docs/notebooks/ are current and small (read as JSON; nothing is executed).

``python docs/render_notebooks.py`` writes them. A copy is current when its cells, markdown and
code, are the source notebook's, every code cell ran (an execution count, no error output) and it
shows the figures the notebook draws (``FIGURES`` of tests/test_notebooks.py). Small: at most
``COPY_LIMIT_BYTES`` (1.5 MB) per copy and no HTML output above ``HTML_LIMIT_BYTES`` (100 kB).
A notebook edited without rendering it again fails here, naming the notebook and the first cell
that differs.
"""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "notebooks").glob("*.ipynb"))
COPIES = ROOT / "docs" / "notebooks"


def render_module():
    """docs/render_notebooks.py as a module, for its limits and ``slim`` (registered while its dataclass is made)."""
    spec = importlib.util.spec_from_file_location("render_notebooks_limits", ROOT / "docs" / "render_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(spec.name, None)
    return module


RENDER = render_module()


def cells(path: Path):
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def text(source) -> str:
    return "".join(source) if isinstance(source, list) else source


def outputs(cell):
    return cell.get("outputs", []) if cell["cell_type"] == "code" else []


def test_every_notebook_has_a_copy_and_every_copy_a_notebook():
    assert sorted(p.name for p in COPIES.glob("*.ipynb")) == [p.name for p in SOURCES], \
        "run python docs/render_notebooks.py"


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.stem)
def test_copy_holds_the_notebooks_cells_executed(source):
    from test_notebooks import FIGURES

    copy = COPIES / source.name
    mine, shipped = cells(source), cells(copy)
    assert len(shipped) == len(mine), f"{copy.name}: {len(shipped)} cells, the notebook has {len(mine)}"
    rerun = f"run python docs/render_notebooks.py {source.relative_to(ROOT)}"
    for number, (a, b) in enumerate(zip(mine, shipped), 1):
        assert (a["cell_type"], text(a["source"])) == (b["cell_type"], text(b["source"])), \
            f"{copy.name}: cell {number} differs from notebooks/{source.name}: {rerun}"
    code = [c for c in shipped if c["cell_type"] == "code"]
    assert all(c["execution_count"] is not None for c in code), f"{copy.name}: a code cell did not run"
    errors = [o.get("ename") for c in code for o in outputs(c) if o["output_type"] == "error"]
    assert not errors, f"{copy.name}: error outputs {errors}"
    shown = sum("image/png" in o.get("data", {}) for c in code for o in outputs(c))
    assert shown == FIGURES[source.stem], f"{copy.name} shows {shown} figures, its notebook {FIGURES[source.stem]}"


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.stem)
def test_copy_is_small(source):
    copy = COPIES / source.name
    assert copy.stat().st_size <= RENDER.COPY_LIMIT_BYTES, f"{copy.name}: {copy.stat().st_size / 1e6:.2f} MB"
    bulky = [len(str(o["data"][k])) for c in cells(copy) for o in outputs(c) for k in RENDER.BULKY
             if k in o.get("data", {})]
    assert max(bulky, default=0) <= RENDER.HTML_LIMIT_BYTES, f"{copy.name}: an HTML output of {max(bulky)} bytes"


def test_slim_replaces_a_large_html_output_and_keeps_small_ones():
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x", outputs=[
        nbformat.v4.new_output("display_data", data={"text/html": "<p>" + "x" * RENDER.HTML_LIMIT_BYTES + "</p>"}),
        nbformat.v4.new_output("display_data", data={"text/html": "<p>small</p>"})])])
    nb.cells[0].metadata["execution"] = {"iopub.execute_input": "2026-01-01T00:00:00Z"}
    big, small = RENDER.slim(nb).cells[0].outputs
    assert "text/html" not in big.data and "not kept" in big.data["text/plain"]
    assert small.data["text/html"] == "<p>small</p>" and "execution" not in nb.cells[0].metadata
