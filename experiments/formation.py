"""Thesis §8.4 — three-vehicle leader–follower triangle (Figs 8.13–8.23).

Run: .venv/bin/python experiments/formation.py [--out DIR] [--no-video] [--figure-format png,pdf] [--camera VIEW]
"""

import sys

from _common import main

if __name__ == "__main__":
    sys.exit(main("formation", "formation", "mpc", __doc__.splitlines()[0], figures=range(13, 24)))
