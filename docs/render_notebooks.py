"""Execute the notebooks and write each executed copy as HTML under docs/notebooks/, to read without running.

    python docs/render_notebooks.py                     # every notebook in notebooks/
    python docs/render_notebooks.py notebooks/00_quickstart.ipynb --out /tmp/html

Needs the ``docs`` extra (``pip install -e ".[test,docs]"``: nbconvert). Each notebook runs with
notebooks/ as working directory, as in the test suite, with one OpenBLAS thread; its figures are
embedded in the page as PNG. Each page is written atomically, so an interrupted run leaves the
previous page of every notebook not yet rendered; rerunning renders them all again.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # the work is on 6 x 6 and 7 x 7 blocks

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
OUT = ROOT / "docs" / "notebooks"
TIMEOUT_S = 600   # per cell


def execute(path: Path, timeout_s: int = TIMEOUT_S):
    """Run notebook ``path`` top to bottom in a fresh python3 kernel; the executed ``NotebookNode``."""
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=timeout_s, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    return nb


def figures(nb) -> int:
    """Number of PNG images among the outputs of an executed notebook."""
    return sum("image/png" in out.get("data", {}) for cell in nb.cells if cell.cell_type == "code"
               for out in cell.get("outputs", []))


@dataclass
class Rendered:
    """One rendered notebook: ``html`` written, ``figures`` PNG outputs in it, ``seconds`` to execute."""

    notebook: Path
    html: Path
    figures: int
    seconds: float


def write_html(nb, name: str, out_dir: Path) -> Path:
    """Write executed notebook ``nb`` as ``<name>.html`` in ``out_dir`` (atomically), figures embedded."""
    from nbconvert import HTMLExporter

    from coop_pin.model.files import atomic_write

    body, _ = HTMLExporter().from_notebook_node(nb)
    out_dir.mkdir(parents=True, exist_ok=True)
    return atomic_write(out_dir / f"{name}.html", lambda f: f.write(body), binary=False, shared=True)


def render(path: Path, out_dir: Path = OUT) -> Rendered:
    """Execute ``path`` and write its HTML page into ``out_dir``."""
    start = time.perf_counter()
    nb = execute(path)
    seconds = time.perf_counter() - start
    return Rendered(path, write_html(nb, path.stem, out_dir), figures(nb), seconds)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Render executed notebooks to HTML.")
    parser.add_argument("notebooks", nargs="*", type=Path, help="notebooks to render (default: notebooks/*.ipynb)")
    parser.add_argument("--out", type=Path, default=OUT, help=f"output folder (default: {OUT.relative_to(ROOT)})")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted(NOTEBOOKS.glob("*.ipynb"))
    missing = [p for p in paths if not p.is_file()]
    if missing:
        print(f"render_notebooks: error: notebook {missing[0]} does not exist", file=sys.stderr)
        return 2
    for path in paths:
        r = render(path.resolve(), args.out)
        print(f"{path.name}: {r.figures} figures, executed in {r.seconds:.0f} s -> {r.html}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
