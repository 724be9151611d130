"""Shared fixtures: registry arms and shipped scenarios, built once per session.

OpenBLAS is pinned to one thread before numpy loads: the project's linear algebra is on
6x6 and 7x7 blocks, where a multi-threaded OpenBLAS is 10-40x slower on a 2-core machine.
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
