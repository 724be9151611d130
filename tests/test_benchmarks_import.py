"""Every benchmark (timing) and study script still imports against the package (they are run by hand,
not by the suite)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted([*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "studies").glob("*.py")])


@pytest.mark.parametrize("path", BENCHMARKS, ids=[f"{p.parent.name}/{p.name}" for p in BENCHMARKS])
def test_benchmark_imports(path, monkeypatch):
    monkeypatch.syspath_prepend(str(path.parent))   # as running the script does: its siblings import
    spec = importlib.util.spec_from_file_location(f"benchmark_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)              # top level only: each runs its work under __main__
    assert callable(getattr(module, "main", None)), f"{path.name} has no main()"
