"""hrcplan: human-robot collaborative task planning that anticipates failures."""

__version__ = "0.1.0"
"""The version of hrcplan, defined here only: the package metadata reads it (pyproject.toml)."""
