"""The package version, in a module of its own so that any layer may read it (pyproject.toml
declares the same; tests/test_architecture.py checks they agree)."""

__version__ = "0.1.0"
