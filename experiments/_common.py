"""Shared entry of the experiment scripts: fly one of the thesis' flights and write its run directory.

Each script is ``mjquad run <scenario> --controller <controller> --out runs/experiments/<name>``
with the script's defaults, so errors, interrupts and full disks behave exactly as for
``mjquad run`` (one line, the documented exit status, nothing lost). Each script declares the
thesis' figures it reproduces (``figures``: Fig. 8.N as N); after the flight the run's
``metrics.json`` must list every one of them, or the script fails (exit 1) saying which is missing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjquad import cli

ROOT = Path(__file__).resolve().parent.parent


def main(name: str, scenario: str, controller: str, doc: str, *, figures: range) -> int:
    p = argparse.ArgumentParser(description=doc)
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments" / name)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--figure-format", default="png", metavar="FMT[,FMT]", help="png, pdf, svg, comma-separated (default png)"
    )
    p.add_argument("--camera", default=None, metavar="overview|top|chase|NAME", help="video view (default overview)")
    a = p.parse_args()
    argv = [
        "run",
        scenario,
        "--controller",
        controller,
        "--out",
        str(a.out),
        "--seed",
        str(a.seed),
        "--figure-format",
        a.figure_format,
        "--overwrite",  # the experiment's own folder: running it again replaces its last run
    ] + (["--camera", a.camera] if a.camera else [])
    status = cli.main(argv + (["--no-video"] if a.no_video else []))
    if status != 0:
        return status
    written = json.loads((a.out / "metrics.json").read_text(encoding="utf-8")).get("figures", {})
    missing = [f"Fig. 8.{n}" for n in figures if f"fig8.{n}" not in written]
    if missing:
        print(f"{name}: the run wrote no {', '.join(missing)} (expected Figs 8.{figures[0]}–8.{figures[-1]})", file=sys.stderr)
        return 1
    print(f"{name}: Figs 8.{figures[0]}–8.{figures[-1]} in {a.out}")
    return 0
