"""Execute the notebooks and write each executed copy to docs/notebooks/, to read without running.

    python docs/render_notebooks.py                     # every notebook in notebooks/
    python docs/render_notebooks.py notebooks/00_quickstart.ipynb --out /tmp/copies

Needs nbclient, nbformat, ipykernel and matplotlib (the ``test`` extra has them). Each notebook runs
with notebooks/ as working directory, as in the test suite, with one OpenBLAS thread, and is
written as ``.ipynb`` (GitHub and JupyterLab show it as it ran): figures as PNG; an HTML or
JavaScript output larger than :data:`HTML_LIMIT_BYTES` (a meshcat playback is 15-30 MB) is
replaced by a line saying what it was; the cells' run-time metadata is dropped, so a copy changes
only when its code or its results do. ``tests/test_docs_notebooks.py`` checks that every copy's
cells are the notebook's and that it stays under :data:`COPY_LIMIT_BYTES`. Each copy is written
atomically: an interrupted run leaves the previous copy of every notebook not yet rendered.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # the work is on 6 x 6 and 7 x 7 blocks

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
OUT = ROOT / "docs" / "notebooks"
TIMEOUT_S = 600             # per cell
HTML_LIMIT_BYTES = 100_000  # larger HTML / JavaScript outputs are not kept in a copy
COPY_LIMIT_BYTES = 1_500_000
BULKY = ("text/html", "application/javascript")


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


def slim(nb):
    """``nb`` without run-time cell metadata and with every bulky HTML output replaced by a note (in place)."""
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            size = sum(len(str(data[k])) for k in BULKY if k in data)
            if size > HTML_LIMIT_BYTES:
                for key in BULKY:
                    data.pop(key, None)
                data["text/plain"] = f"[an HTML output of {size / 1e6:.1f} MB, not kept in this copy: run the notebook]"
    return nb


@dataclass
class Rendered:
    """One rendered notebook: ``copy`` written, ``figures`` PNG outputs in it, ``seconds`` to execute."""

    notebook: Path
    copy: Path
    figures: int
    seconds: float


def machine() -> str:
    """The CPU model, core count and Python version, e.g. ``AMD EPYC, 2 cores, python 3.11.7``."""
    cpuinfo = Path("/proc/cpuinfo")
    names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
             if line.startswith("model name")] if cpuinfo.exists() else []
    cpu = names[0] if names else platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, python {platform.python_version()}"


def write_copy(nb, name: str, out_dir: Path) -> Path:
    """Write executed notebook ``nb``, slimmed, as ``<name>.ipynb`` in ``out_dir`` (atomically)."""
    import nbformat

    from coop_pin.model.files import atomic_write

    nb = slim(nb)
    nb.metadata["coop_pin"] = {"executed_by": "python docs/render_notebooks.py", "machine": machine()}
    text = nbformat.writes(nb) + "\n"
    out_dir.mkdir(parents=True, exist_ok=True)
    return atomic_write(out_dir / f"{name}.ipynb", lambda f: f.write(text), binary=False, shared=True)


def render(path: Path, out_dir: Path = OUT) -> Rendered:
    """Execute ``path`` and write its executed copy into ``out_dir``."""
    start = time.perf_counter()
    nb = execute(path)
    seconds = time.perf_counter() - start
    return Rendered(path, write_copy(nb, path.stem, out_dir), figures(nb), seconds)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Execute notebooks and write small executed copies.")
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
        print(f"{path.name}: {r.figures} figures, executed in {r.seconds:.0f} s -> {r.copy} "
              f"({r.copy.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
