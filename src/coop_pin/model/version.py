"""The package version, in one place: ``coop_pin.__version__``, ``coop-pin --version`` and the
campaign stores read it; pyproject.toml's ``[project] version`` equals it (tests/test_version.py)."""

VERSION = "0.1.0"
