"""hrcplan: human-robot collaborative task planning that anticipates failures."""

__version__ = "0.1.0"
