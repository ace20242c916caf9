"""mjquad's version (recorded in every run's ``metrics.json`` and every campaign)."""

__version__ = "0.1.0"

__all__ = ["__version__"]
