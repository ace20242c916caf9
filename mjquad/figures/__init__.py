"""Figures from a log: the standard set, the formation set, the house style."""

__all__: list[str] = []
