"""Thesis §8.3 — head-on obstacle avoidance with the obstacle-aware MPC (Figs 8.9–8.12).

Run: .venv/bin/python experiments/obstacle_avoidance.py [--out DIR] [--no-video] [--figure-format png,pdf] [--camera VIEW]
"""

import sys

from _common import main

if __name__ == "__main__":
    sys.exit(main("obstacle_avoidance", "obstacle", "obstacle-mpc", __doc__.splitlines()[0], figures=range(9, 13)))
