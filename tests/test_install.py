"""The package runs anywhere: a wheel of the checkout carries every scenario and the compiled
extension, and its CLI works from an empty folder with nothing from the checkout on the path.

The wheel is built from a copy of the checkout without isolation. The copy's ``build/`` tree is
seeded with the extensions that the checkout has already built (the editable install compiles
them into ``src/``, git-ignored), so setuptools' ``build_ext`` finds them newer than their
sources and packs them instead of compiling the C++ a second time (minutes). That the sources
compile is the install's check; this module checks what the wheel carries and that it runs.
An extension the checkout has not built, or one older than a source file, the wheel build compiles.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from distutils.core import run_setup
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p.name for p in (ROOT / "robots").glob("*.toml"))
SHIPPED = sorted(SCENARIOS + [p.name for p in (ROOT / "robots").glob("*.obj")])   # scenarios and their meshes


def _copy_tracked_files(dest: Path) -> None:
    """The checkout's git-tracked files (as they are in the work tree, links kept) into ``dest``,
    so that the build writes its build/ and .egg-info there and not into the checkout."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout
    for rel in filter(None, listed.decode().split("\0")):
        src, dst = ROOT / rel, dest / rel
        if not src.is_symlink() and not src.exists():
            continue                                     # deleted in the work tree, not yet committed
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        else:
            shutil.copy2(src, dst)


class Extension(NamedTuple):
    """One extension module of setup.py: its name, its file relative to a package root, where a build writes it."""

    name: str          # coop_pin.dynamics._core
    file: Path         # coop_pin/dynamics/_core.cpython-311-x86_64-linux-gnu.so: in src/, and in the wheel
    build_path: Path   # build/lib.linux-x86_64-cpython-311/coop_pin/...: relative to the copy's root


def _declared_extensions() -> list[Extension]:
    """The extension modules setup.py declares, with setuptools' own file names and build paths."""
    dist = run_setup(str(ROOT / "setup.py"), stop_after="init")
    build_ext = dist.get_command_obj("build_ext")
    build_ext.ensure_finalized()
    return [Extension(ext.name, Path(build_ext.get_ext_filename(ext.name)), Path(build_ext.get_ext_fullpath(ext.name)))
            for ext in dist.ext_modules]


@pytest.fixture(scope="module")
def built():
    """The declared extensions that the checkout has built (none in a source checkout that never built them)."""
    return [ext for ext in _declared_extensions() if (ROOT / "src" / ext.file).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory, built):
    tmp = tmp_path_factory.mktemp("wheel")
    _copy_tracked_files(tmp / "src")
    for ext in built:   # modification times kept: build_ext takes them as up to date
        (tmp / "src" / ext.build_path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / "src" / ext.file, tmp / "src" / ext.build_path)
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(tmp / "dist"), str(tmp / "src")], capture_output=True, text=True)
    assert build.returncode == 0, build.stdout + build.stderr
    (path,) = (tmp / "dist").glob("coop_pin-*.whl")
    return path


def test_the_wheel_holds_every_scenario(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(Path(n).name for n in names if n.startswith("coop_pin/scenarios/"))
    assert shipped == SHIPPED, f"robots/ {SHIPPED}, in the wheel {shipped}"


def test_the_wheel_holds_the_compiled_extensions(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    missing = [ext.file.as_posix() for ext in _declared_extensions() if ext.file.as_posix() not in names]
    assert not missing, f"setup.py declares them, the wheel lacks them: {missing}"


def _run(args, cwd, site):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(site),
                                                                          "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_the_unpacked_wheel_runs_from_an_empty_folder(wheel, tmp_path):
    site, empty = tmp_path / "site", tmp_path / "empty"
    zipfile.ZipFile(wheel).extractall(site)
    empty.mkdir()
    where = _run(["-c", "import coop_pin; print(coop_pin.__file__)"], empty, site)
    assert Path(where.stdout.strip()).is_relative_to(site), f"coop_pin imported from elsewhere: {where}"
    listing = _run(["-m", "coop_pin", "scenarios"], empty, site)
    assert listing.returncode == 0, listing.stderr
    assert sorted(line.split()[0] for line in listing.stdout.splitlines()) == [Path(s).stem for s in SCENARIOS]
    inspect = _run(["-m", "coop_pin", "inspect", "dual_panda_beam"], empty, site)
    assert inspect.returncode == 0, inspect.stderr
    assert "closure residual" in inspect.stdout and str(site) in inspect.stdout, inspect.stdout
    for ext in _declared_extensions():   # loads from the unpacked wheel, on the environment's pinocchio
        loaded = _run(["-c", f"import {ext.name} as m; print(m.__file__)"], empty, site)
        assert loaded.returncode == 0, loaded.stderr
        assert Path(loaded.stdout.strip()).is_relative_to(site), f"{ext.name} loaded from elsewhere: {loaded.stdout}"
    assert not list(empty.iterdir()), "the commands wrote into the folder they ran in"
