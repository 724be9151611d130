"""Every file a reader is sent to exists: links and path references in README, docs/ and the code.

Read: README.md and docs/*.md (markdown links, which resolve from their file's folder as on
GitHub, and inline paths), the markdown cells of notebooks/*.ipynb, the comments and docstrings
of every Python file of src/, tests/, benchmarks/, docs/ and setup.py, and the comments of
src/cpp/ (string literals in code are data, not references). A reference is a relative path with
a file suffix (``docs/compiled.md``, ``tests/test_dynamics.py``, ``benchmarks/tables.py``,
``dynamics/gauss.py``, ``robots/*.toml``); it resolves against the citing file's folder, the
repository root, ``src/``, ``src/coop_pin/`` or ``src/cpp/``; a bare ``*.md`` or ``test_*.py`` name
also against docs/ and tests/. A folder in capitals (``STORE/``) is a placeholder for the reader's
own. ``tests/test_readme.py::test_readme_snippets_run_as_written`` also needs that function (or
class) in the file, and a link ``compiled.md#build`` a heading of that page with that anchor.
Wildcards (``*``, ``<...>``) check the folder before them. Paths inside other projects
(Pinocchio's headers, an installed wheel's tree) and URLs are not references into this
repository. A failure names file, line (or notebook cell) and the missing path.
"""

import io
import json
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASES = (ROOT, ROOT / "src", ROOT / "src" / "coop_pin", ROOT / "src" / "cpp")
SUFFIXES = "md|py|ipynb|toml|json|cpp|hpp|txt|png|zarr|npz|html|cfg|yml|yaml"
# A relative path with at least one folder, or a bare markdown or test file name, optionally ::test_name.
PATH = re.compile(rf"(?<![\w./:<$-])((?:[\w.*<>-]+/)+[\w.*<>-]*\.(?:{SUFFIXES})|[\w-]+\.md|test_\w+\.py)"
                  r"(?![\w/])(::\w+)?")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FOREIGN = ("pinocchio/", "cmeel.prefix/", "site-packages/", "include/", "bindings/", "lib/", "share/",
           "example-robot-data/", "examples/", "servers/", "./")   # Pinocchio's, meshcat's, the reader's
RETIRED = {"README errata": "docs/errata.md"}   # citations of what has moved, and where it lives now


def documents():
    """(path, kind) of every file whose references are checked."""
    yield ROOT / "README.md", "markdown"
    yield from ((p, "markdown") for p in sorted((ROOT / "docs").glob("*.md")))
    yield from ((p, "notebook") for p in sorted((ROOT / "notebooks").glob("*.ipynb")))
    for folder in ("src", "tests", "benchmarks", "docs"):
        yield from ((p, "python") for p in sorted((ROOT / folder).rglob("*.py")) if "notebooks" not in p.parts[-2:])
    yield ROOT / "setup.py", "python"
    yield from ((p, "cpp") for p in sorted((ROOT / "src" / "cpp").rglob("*.[ch]pp")))


def python_prose(text: str):
    """(line, text) of every comment and docstring (a string that is a statement of its own)."""
    previous = tokenize.NEWLINE
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            yield tok.start[0], tok.string
        elif tok.type == tokenize.STRING and previous in (tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT):
            for i, line in enumerate(tok.string.splitlines()):
                yield tok.start[0] + i, line
        if tok.type not in (tokenize.NL, tokenize.COMMENT):
            previous = tok.type


def cpp_comments(text: str):
    """(line, text) of every line holding a ``//`` or ``/* */`` comment (the comment part)."""
    block = False
    for number, line in enumerate(text.splitlines(), 1):
        if block or "/*" in line:
            block = "*/" not in line.split("/*")[-1] if "/*" in line else "*/" not in line
            yield number, line
        elif "//" in line:
            yield number, line[line.index("//"):]


def notebook_prose(path: Path):
    """(cell number, text) of the lines of every markdown cell."""
    for number, cell in enumerate(json.loads(path.read_text(encoding="utf-8"))["cells"], 1):
        if cell["cell_type"] == "markdown":
            for line in "".join(cell["source"]).splitlines():
                yield number, line


def prose(path: Path, kind: str):
    text = path.read_text(encoding="utf-8") if kind != "notebook" else ""
    if kind == "markdown":
        return enumerate(text.splitlines(), 1)
    if kind == "notebook":
        return notebook_prose(path)
    return python_prose(text) if kind == "python" else cpp_comments(text)


def resolves(ref: str, folder: Path) -> bool:
    """Whether ``ref`` (no URL, no anchor) names an existing file or folder from ``folder``."""
    wild = re.search(r"[*<]", ref)
    if wild:   # check the folder before the first wildcard
        ref = ref[: wild.start()].rsplit("/", 1)[0] if "/" in ref[: wild.start()] else "."
    bases = (folder, *BASES, ROOT / "docs", ROOT / "tests") if "/" not in ref else (folder, *BASES)
    return any((base / ref).exists() for base in bases)


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of the headings of markdown file ``path``: lower case, punctuation dropped, spaces as -."""
    headings = re.findall(r"^#+\s+(.*?)\s*$", path.read_text(encoding="utf-8"), re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


def defines(path: Path, name: str) -> bool:
    return re.search(rf"^\s*(?:def|class) {re.escape(name)}\b", path.read_text(encoding="utf-8"), re.M) is not None


def missing_in_line(line: str, folder: Path):
    """The references in one line of prose that do not resolve, as strings."""
    for target in LINK.findall(line):   # a link resolves from its own file's folder, as on GitHub
        ref, _, anchor = target.partition("#")
        if not ref or re.match(r"[a-z]+:", target):
            continue
        if not (folder / ref).exists():
            yield ref
        elif anchor and ref.endswith(".md") and anchor not in anchors(folder / ref):
            yield target
    line = LINK.sub(lambda m: " ", line)   # a link's target is checked above, its text below
    for m in PATH.finditer(line):
        ref, test = m.group(1), m.group(2)
        word = line[: m.start()].split(" ")[-1]   # what the path is glued to: a URL's scheme and host
        if "://" in word or "@" in word:
            continue
        if ref.startswith(FOREIGN) or line[: m.start()].endswith(("<", "/")) or re.match(r"[A-Z_]+/", ref):
            continue
        if not resolves(ref, folder):
            yield ref
        elif test and ref.endswith(".py") and not any(
                (b / ref).is_file() and defines(b / ref, test[2:]) for b in (folder, *BASES)):
            yield ref + test
    for phrase, home in RETIRED.items():
        if phrase in line:
            yield f"{phrase!r} (now {home})"


def missing_references():
    for path, kind in documents():
        for number, line in prose(path, kind):
            for ref in missing_in_line(line, path.parent):
                where = f"cell {number}" if kind == "notebook" else f"line {number}"
                yield f"{path.relative_to(ROOT)}:{where}: {ref}"


def test_every_cited_path_exists():
    missing = list(missing_references())
    assert not missing, "cited paths that do not exist:\n" + "\n".join(missing)


def test_the_checker_finds_missing_paths_and_tests(tmp_path):
    """It flags a missing doc, module and test function and accepts what exists, wildcards included."""
    folder = ROOT / "docs"
    line = ("see [a](nothing_here.md), [c](compiled.md#no-such-heading), NOTES.md, `dynamics/no_such_module.py`, "
            "tests/test_readme.py::test_nope, README errata; fine: [b](compiled.md#build), "
            "`tests/test_readme.py::test_a_table_cell_is_the_json_value`, "
            "`robots/*.toml`, dynamics/gauss.py, https://example.org/x/y.py, `<pinocchio/algorithm/aba.hpp>`")
    assert list(missing_in_line(line, folder)) == [
        "nothing_here.md", "compiled.md#no-such-heading", "NOTES.md", "dynamics/no_such_module.py",
        "tests/test_readme.py::test_nope", "'README errata' (now docs/errata.md)"]
    source = tmp_path / "m.py"
    source.write_text('"""Doc: docs/gone.md."""\nx = "docs/data_not_prose.md"  # see benchmarks/gone.py\n')
    assert [(n, t.strip()) for n, t in python_prose(source.read_text())] == [
        (1, '"""Doc: docs/gone.md."""'), (2, "# see benchmarks/gone.py")]
