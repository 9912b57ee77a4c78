"""The package's version, the one place it is written (pyproject.toml reads it from here).

A constant, not ``importlib.metadata.version``: that import and look-up cost 50 ms of every
command, ``kneedyn --help`` included (tests/integration/test_cli.py checks the installed
metadata agrees)."""

__version__ = "0.1.0"
