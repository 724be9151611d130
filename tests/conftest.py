"""Shared fixtures: registry arms and shipped scenarios, built once per session."""

from pathlib import Path

import pytest

from coop_pin import Arm, load_scenario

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
