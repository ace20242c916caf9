"""Thesis §8.2 — the square with linear MPC (Figs 8.5–8.8).

Run: .venv/bin/python experiments/square_mpc.py [--out DIR] [--no-video] [--figure-format png,pdf] [--camera VIEW]
"""

import sys

from _common import main

if __name__ == "__main__":
    sys.exit(main("square_mpc", "square", "mpc", __doc__.splitlines()[0], figures=range(5, 9)))
