"""Thesis §8.1 — the square with the saturated PD (Figs 8.1–8.4).

Run: .venv/bin/python experiments/square_pd.py [--out DIR] [--no-video] [--figure-format png,pdf] [--camera VIEW]
"""

import sys

from _common import main

if __name__ == "__main__":
    sys.exit(main("square_pd", "square", "pd", __doc__.splitlines()[0], figures=range(1, 5)))
