"""One version: the package's, pyproject's and the installed distribution's agree."""

import importlib.metadata
import sys
from pathlib import Path

import pytest

import coop_pin
from coop_pin.model.version import VERSION

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_pyproject_and_package_agree():
    assert tomllib.loads(PYPROJECT.read_text())["project"]["version"] == VERSION == coop_pin.__version__


def test_installed_metadata_agrees():
    try:
        installed = importlib.metadata.version("coop_pin")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("coop_pin is not installed (a source checkout on PYTHONPATH)")
    assert installed == VERSION
