"""docs/robots.md's worked examples run as written: the arm's bash lines (coop-pin commands) and
python snippet, from a folder holding a copy of docs/examples/ (the paths are the repository
root's, where the page tells the reader to run them), and the part's python snippet in an empty
folder; whatever they write lands in tmp_path."""

import re
import shlex
import shutil
from pathlib import Path

from coop_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "robots.md").read_text(encoding="utf-8")


def block(language: str, holding: str = "") -> str:
    """The one fenced block of ``language`` in the page whose text holds ``holding``."""
    blocks = [b for b in re.findall(rf"^```{language}\n(.*?)^```", PAGE, re.S | re.M) if holding in b]
    assert len(blocks) == 1, f"docs/robots.md has {len(blocks)} {language} blocks holding {holding!r}, one expected"
    return blocks[0]


def test_the_worked_example_runs_as_written(tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "docs" / "examples", tmp_path / "docs" / "examples")
    monkeypatch.chdir(tmp_path)
    lines = [line for line in block("bash").splitlines() if line.strip()]
    assert len(lines) == 5 and all(line.startswith("coop-pin ") for line in lines), lines
    for line in lines:
        assert main(shlex.split(line)[1:]) == 0, f"{line}: {capsys.readouterr().err}"
    out = capsys.readouterr().out
    assert "0 problem(s) found" in out and "grasp matrix G: shape (6, 12), rank 6" in out
    assert all((tmp_path / name).is_file() for name in ("cell.npz", "cell.html", "cell.xml"))


def test_the_python_snippet_runs_as_written(tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "docs" / "examples", tmp_path / "docs" / "examples")
    monkeypatch.chdir(tmp_path)
    exec(compile(block("python", "Arm.from_urdf"), "docs/robots.md", "exec"), {})
    nv, sha = capsys.readouterr().out.split()
    assert nv == "7" and len(sha) == 64


def test_the_part_example_runs_and_prints_what_the_page_says(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(block("python", "trimesh"), "docs/robots.md", "exec"), {})
    out = capsys.readouterr().out
    assert "mass 2.318 kg, principal moments [0.19402 0.00176 0.19402]" in out, out
    assert "grasp matrix G: shape (6, 12), rank 6" in out, out
