"""The package runs anywhere: a wheel of the checkout carries every scenario, and its CLI works
from an empty folder with nothing from the checkout on the path (deliverable 1 of issue 12)."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p.name for p in (ROOT / "robots").glob("*.toml"))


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


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    _copy_tracked_files(tmp / "src")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(tmp / "dist"), str(tmp / "src")], capture_output=True, text=True)
    assert build.returncode == 0, build.stdout + build.stderr
    (path,) = (tmp / "dist").glob("coop_pin-*.whl")
    return path


def test_the_wheel_holds_every_scenario(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(Path(n).name for n in names if n.startswith("coop_pin/scenarios/"))
    assert shipped == SCENARIOS, f"robots/*.toml {SCENARIOS}, in the wheel {shipped}"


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
    assert not list(empty.iterdir()), "the commands wrote into the folder they ran in"
