"""Helpers of the test suite (not test modules: pytest does not collect them); importable as
``support`` through ``pythonpath = ["tests"]`` in pyproject.toml."""
