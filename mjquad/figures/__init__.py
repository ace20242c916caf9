"""Figures from a log: the standard set, the formation set, which a run writes, the house style.

This package's ``__init__`` imports nothing (matplotlib comes with the modules that draw), so the
command line and a campaign's spec can name :data:`FIGURE_SETS` for free.
"""

__all__ = ["FIGURE_SETS"]

#: Which figures a run writes: ``all`` (the thesis' numbered figures where the flight is one of
#: the thesis', and the standard ones), ``thesis`` (the thesis' figures only: a campaign's runs,
#: which get its overlay plots) or ``none`` (nothing drawn: log, metrics and video only).
FIGURE_SETS = ("all", "thesis", "none")
