"""Shared fixtures: registry arms and shipped scenarios, built once per session (per worker
under ``pytest -n``); how a parallel run deals out the tests; the check that the suite writes
nothing into the checkout.

OpenBLAS is pinned to one thread before numpy loads: the project's linear algebra is on
6x6 and 7x7 blocks, where a multi-threaded OpenBLAS only adds overhead, and on a shared 2-core
machine makes whole calls several times slower (benchmarks/bench_openblas.py).
The setting reaches the notebook kernels too (they inherit the environment).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from coop_pin import Arm, load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "robots").glob("*.toml"))


@pytest.fixture(scope="session")
def scenario_paths():
    return SCENARIOS


@pytest.fixture(scope="session")
def systems():
    """Every shipped scenario, loaded (chain closed) once."""
    return {p.stem: load_scenario(p) for p in SCENARIOS}


@pytest.fixture(scope="session")
def panda():
    return Arm.from_robot("panda")


# ---------------------------------------------------------------- the suite writes nothing into the checkout
import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

from hypothesis import configuration, settings  # noqa: E402

HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="coop_pin_hypothesis_")   # not .hypothesis/ here
atexit.register(shutil.rmtree, HYPOTHESIS_HOME, ignore_errors=True)
configuration.set_hypothesis_home_dir(HYPOTHESIS_HOME)
settings.register_profile("coop_pin", database=None)                                      # no example database
settings.load_profile("coop_pin")

PYTHON_CACHES = {"__pycache__", ".pytest_cache", ".venv", ".git"}


def checkout_files() -> set:
    """Every file under the checkout but Python's and git's own caches and the virtual environment."""
    found = set()
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in PYTHON_CACHES and not d.endswith(".egg-info")]
        found.update(Path(folder, f).relative_to(ROOT).as_posix() for f in files)
    return found


def is_xdist_worker(config) -> bool:
    """True in a ``pytest -n`` worker; False in the controller of a parallel run and in a serial run."""
    return hasattr(config, "workerinput")


def pytest_sessionstart(session):
    if not is_xdist_worker(session.config):   # the controller sees every worker's files; a worker sees others' scratch
        session.config.stash[CHECKOUT_KEY] = checkout_files()


def pytest_sessionfinish(session, exitstatus):
    """Fail the run if a test or notebook left a file in the checkout (scratch belongs in tmp_path).

    Under ``pytest -n`` the controller checks, once, after every worker has finished: its snapshot
    is taken before the workers start, and its exit status is the run's."""
    before = session.config.stash.get(CHECKOUT_KEY, None)
    if before is None:
        return
    stray = sorted(checkout_files() - before)
    if stray:
        session.config.get_terminal_writer().line(f"tests wrote into the checkout: {stray}", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


CHECKOUT_KEY = pytest.StashKey[set]()


# ---------------------------------------------------------------- parallel runs: pytest -n 2 --dist loadgroup
# README's test command runs the suite on two workers. pyproject.toml's addopts select xdist's loadgroup
# scheduler, which hands out one group at a time to whichever worker is free, in collection order (and
# --no-loadscope-reorder keeps that order; by default xdist sorts the groups by their number of tests). Each test
# module is one group, so a module's fixtures (a wheel build, a browser, a Dask scheduler, a closed-loop run)
# are built on one worker only; a test that names its own group (each notebook) is dealt out alone. The groups
# are ordered longest first, so that no long one starts last while the other worker idles.
LONGEST_FIRST = [   # test modules, longest first (--durations of a `pytest -n 2` run, seconds); the rest follow
    "test_browser.py",             # 61: one Chromium renders three scenes (module fixture)
    "test_notebooks.py",           # 150 in eight groups, longest first (test_notebooks.SECONDS)
    "test_campaign_cluster.py",    # 54: a Dask scheduler and workers (module fixture)
    "test_adaptive_cooperation.py",   # then modules with tests of 5-16 s
    "test_robust_hold.py",         # three 0.3 s holds and two peak-gain integrations
    "test_wrench_filter.py",       # three 0.6 s closed-loop holds
    "test_viz.py",
    "test_payload_sag.py",
    "test_estimators.py",
    "test_readme.py",
    "test_compiled.py",
    "test_compiled_control.py",
    "test_arm.py",
    "test_viz_server.py",
    "test_planar_adaptive.py",
    "test_control_loop.py",
    "test_robust_sweep.py",
    "test_robust_refinement.py",
    "test_interop_mujoco.py",
    "test_optimal.py",             # ~20 on the shared machine: NumDiff of the action model, short solves
]


@pytest.hookimpl(trylast=True)   # after pytest's own reordering by fixture parameters
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.path.name))
    unknown = set(LONGEST_FIRST) - {p.name for p in Path(__file__).parent.glob("test_*.py")}
    if unknown:
        raise pytest.UsageError(f"conftest.LONGEST_FIRST names test modules that do not exist: {sorted(unknown)}")
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))   # stable: each module keeps its order
