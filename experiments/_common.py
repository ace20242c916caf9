"""Shared entry of the experiment scripts: fly one seed flight and write its run directory."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mjquad  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from mjquad import runner, scenarios
from mjquad.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def main(name: str, scenario: str, controller: str, doc: str) -> int:
    p = argparse.ArgumentParser(description=doc)
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments" / name)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    try:
        res = runner.run(scenarios.get(scenario), controller=controller, out_dir=a.out, seed=a.seed, video=not a.no_video)
    except ConfigError as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return 2
    print(runner.vehicle_summary(res.metrics))
    print(f"figures: {res.metrics['figures']}")
    print(f"results in {res.out_dir}")
    return res.status.code
