"""README.md's python snippets run as written, and the benchmark tables in README and docs/ are generated.

The snippets run in order, as one script (later ones use what earlier ones defined), in a fresh
interpreter whose working directory is tmp_path with a copy of robots/ in it: the snippets
name scenario files relative to the repository root, where README tells a newcomer to run
them, and whatever they write lands in tmp_path. The tables between ``<!-- table: NAME -->``
markers must equal what ``benchmarks/tables.py`` generates from ``benchmarks/results/*.json`` and
``studies/results/*.json``.
"""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SNIPPET = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
TIMEOUT_S = 240


def tables_module():
    spec = importlib.util.spec_from_file_location("tables", ROOT / "benchmarks" / "tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_snippets_run_as_written(tmp_path):
    snippets = SNIPPET.findall(README.read_text(encoding="utf-8"))
    assert len(snippets) >= 3, "README's five-minute tour has python snippets"
    shutil.copytree(ROOT / "robots", tmp_path / "robots")
    script = tmp_path / "tour.py"
    script.write_text("\n".join(snippets), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=TIMEOUT_S)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert (tmp_path / "fall.npz").is_file() and (tmp_path / "fall.html").is_file()


def test_readme_first_bash_block_holds_the_two_ci_commands():
    block = re.search(r"^```bash\n(.*?)^```", README.read_text(encoding="utf-8"), re.S | re.M).group(1)
    commands = [line for line in block.splitlines() if line.strip()]
    assert len(commands) == 2 and "coop-pin demo" in commands[0] and "pytest" in commands[1], commands


def test_documents_hold_the_generated_tables():
    tables = tables_module()
    generated = tables.generated()
    found = set()
    for doc in tables.DOCUMENTS:
        text = doc.read_text(encoding="utf-8")
        for m in tables.BLOCK.finditer(text):
            name = m.group("name")
            assert name in generated, f"{doc.name}: unknown table {name!r}"
            assert m.group("body") == generated[name], f"{doc.name}: table {name!r} is stale: run benchmarks/tables.py"
            found.add(name)
    assert found == set(generated), f"tables generated but placed nowhere: {set(generated) - found}"


def test_a_table_cell_is_the_json_value():
    """Independent of the formatter: the N = 2 gauss time in the docs is bench_dynamics.json's, to 0.1 us."""
    import json

    bench = json.loads((ROOT / "benchmarks" / "results" / "bench_dynamics.json").read_text())
    gauss = next(r for r in bench["arms"] if r["N"] == 2)["us"]["gauss"]
    row = re.search(r"^\| 2 \| ([0-9.]+) \|", (ROOT / "docs" / "performance.md").read_text(), re.M)
    assert row is not None and abs(float(row.group(1)) - gauss) <= 0.05 + 1e-9
