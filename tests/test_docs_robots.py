"""docs/robots.md's worked example runs as written, in an empty folder (tmp_path), and prints the
part's mass and moments the page states, within the rounding it prints them with."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "robots.md"
SNIPPET = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
TIMEOUT_S = 120


def test_the_worked_example_runs_and_prints_what_the_page_says(tmp_path):
    snippets = SNIPPET.findall(PAGE.read_text(encoding="utf-8"))
    assert snippets, "docs/robots.md has a python example"
    script = tmp_path / "example.py"
    script.write_text("\n".join(snippets), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=TIMEOUT_S)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "mass 2.318 kg, principal moments [0.19402 0.00176 0.19402]" in run.stdout, run.stdout
    assert "max closure residual" in run.stdout, run.stdout
