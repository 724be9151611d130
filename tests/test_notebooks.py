"""Every notebook in notebooks/ runs top to bottom, headless, without error, and shows its figures.

Notebooks assert their own checks in code cells, so an executed notebook is a passed check.
They run with notebooks/ as working directory (through ``docs/render_notebooks.py``, the script
that writes their executed copies to docs/notebooks/), display static HTML only (no server), and must
draw their figures inline: each executed notebook holds the number of PNG outputs listed in FIGURES
(a notebook that selects a non-inline backend such as Agg shows none). One small notebook's executed
copy is also written, into tmp_path.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).parents[1]
FIGURES = {   # the figures each notebook is meant to draw, by reading its plotting cells
    "00_quickstart": 1,                        # beam height and EE forces
    "02_gauss_vs_dae": 4,                      # agreement, drift, timing, benchmark curves
    "03_cooperative_control": 3,               # Theorem 4, Theorem 8, Example 8
    "04_internal_wrenches_and_impedance": 2,   # identification push; Lemma 2 / Theorems 6-7
    "05_lemma3_bounds": 6,                     # alpha histograms, eta vs rho, task-space bound, Theorem 7,
                                               # the robust designs' tracking runs, the robust hold on the beam
    "06_grasp_estimation": 7,                  # Figs. 4.8-4.12 redrawn, PE over time (3), SE(3) cascade
    "07_mujoco_side_by_side": 2,               # soft-weld errors vs solref/solimp; the two closed loops
    "08_adaptive_cooperation": 2,              # one live adaptive run; the committed study
    "09_planning": 3,                          # the torque / internal-wrench trade-off, a live plan, its execution
}
SECONDS = {   # to execute, measured in a `pytest -n 2` run: the longest start first, one worker each (conftest.py)
    "05_lemma3_bounds": 49, "08_adaptive_cooperation": 24, "06_grasp_estimation": 23,
    "04_internal_wrenches_and_impedance": 17, "03_cooperative_control": 13, "07_mujoco_side_by_side": 11,
    "09_planning": 8, "00_quickstart": 7, "02_gauss_vs_dae": 6,
}
RENDERED = "00_quickstart"
NEEDS = {   # notebook -> (the module it needs, the optional extra that brings it)
    "07_mujoco_side_by_side": ("mujoco", "mujoco"), "09_planning": ("crocoddyl", "optimal"),
}
TIMEOUT_S = 300


def _param(path: Path):
    module, extra = NEEDS.get(path.stem, (None, None))
    missing = module is not None and importlib.util.find_spec(module) is None
    reason = f"needs {module}, of the optional extra [{extra}] (README's install command)"
    return pytest.param(path, id=path.name, marks=[pytest.mark.skipif(missing, reason=reason),
                                                   pytest.mark.xdist_group(path.stem)])   # a worker each (conftest)


PATHS = sorted((ROOT / "notebooks").glob("*.ipynb"), key=lambda p: (-SECONDS.get(p.stem, 0), p.name))
NOTEBOOKS = [_param(p) for p in PATHS]


@pytest.fixture(scope="module")
def render():
    """docs/render_notebooks.py as a module (registered, so its dataclass can resolve its annotations)."""
    spec = importlib.util.spec_from_file_location("render_notebooks", ROOT / "docs" / "render_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_every_notebook_has_a_figure_count_and_a_duration():
    assert sorted(FIGURES) == sorted(SECONDS) == sorted(p.stem for p in PATHS)


@pytest.mark.parametrize("path", NOTEBOOKS)
def test_notebook_runs_and_shows_its_figures(render, path, tmp_path):
    nb = render.execute(path, TIMEOUT_S)
    shown = sum("image/png" in out.get("data", {}) for cell in nb.cells if cell.cell_type == "code"
                for out in cell.get("outputs", []))
    assert shown == FIGURES[path.stem], f"{path.name} shows {shown} figures, expected {FIGURES[path.stem]}"
    if path.stem == RENDERED:
        copy = render.write_copy(nb, path.stem, tmp_path)
        assert render.figures(nbformat.read(copy, as_version=4)) == FIGURES[path.stem], "the copy keeps the figures"
        assert copy.stat().st_size <= render.COPY_LIMIT_BYTES, f"{copy.name}: {copy.stat().st_size} bytes"
