"""The test suite's own wall time: `make test`'s recipe (ruff, then pytest on every core), run
from the repository's root in a child process, timed end to end. Measured here, never asserted
in a test. It takes minutes: `.venv/bin/python bench/run_all.py bench_suite` runs only it.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def recipe() -> list[list[str]]:
    """The command lines of the Makefile's ``test`` target, ``$(BIN)/`` as this venv's bin."""
    mk = (ROOT / "Makefile").read_text()
    body = mk[mk.index("\ntest:") + 1:].splitlines()[1:]
    lines = []
    for line in body:
        if not line.startswith("\t"):
            break
        lines.append(shlex.split(line.strip().replace("$(BIN)/", str(Path(sys.executable).parent) + "/")))
    return lines


def run() -> str:
    env = dict(os.environ, MUJOCO_GL="egl")
    t0 = time.perf_counter()
    last = ""
    for words in recipe():
        r = subprocess.run(words, cwd=ROOT, env=env, capture_output=True, text=True)
        last = r.stdout
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(words)}: exit {r.returncode}\n{r.stdout[-3000:]}{r.stderr[-3000:]}")
    wall = time.perf_counter() - t0
    summary = next((ln.strip("= ") for ln in reversed(last.splitlines()) if re.search(r"\d+ passed", ln)), "")
    slowest = [ln for ln in last.splitlines() if re.match(r"^\d+\.\d+s (call|setup|teardown) ", ln)][:15]
    la = os.getloadavg()
    cmd = "; ".join(" ".join(w).replace(str(Path(sys.executable).parent) + "/", ".venv/bin/") for w in recipe())
    return "\n".join([
        "## The test suite (`make test`)",
        "",
        f"Command: `make test` (`{cmd}`), from a warm checkout (venv installed); "
        "`.venv/bin/python bench/run_all.py bench_suite` runs only this. Wall time end to end, lint included.",
        "",
        "| wall time [min:s] | result |",
        "|---:|---|",
        f"| {int(wall // 60)}:{wall % 60:04.1f} | {summary} |",
        "",
        f"Load average after: {la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} on {os.cpu_count()} cores (the machine may be shared). "
        "The 15 slowest tests, as pytest printed them:",
        "",
        "```",
        *slowest,
        "```",
    ])
