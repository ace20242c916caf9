"""`make bench`: run every benchmark module and write BENCHMARKS.md.

Each module ``bench/bench_*.py`` has ``run() -> str`` returning a Markdown section (its own
heading, the table, and the command that regenerates it). Speed is measured here, never
asserted in tests. Run on a quiet machine: the numbers are wall-clock.
"""

from __future__ import annotations

import importlib.util
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


#: Iterations of the pure-Python loop that gives the machine's speed in the header (≈ 1 s here).
PYTHON_SPEED_ITERATIONS = 5_000_000


def _python_speed_s() -> float:
    """Seconds this machine takes for a pure-Python loop of PYTHON_SPEED_ITERATIONS additions:
    the scale for comparing this file with one measured elsewhere (most of mjquad's loop is Python)."""
    t = time.perf_counter()
    total = 0
    for i in range(PYTHON_SPEED_ITERATIONS):
        total += i
    return time.perf_counter() - t


def main(argv: list[str]) -> int:
    only = set(argv[1:])
    speed_before = _python_speed_s()
    mods = sorted(HERE.glob("bench_*.py"))
    sections = []
    for path in mods:
        name = path.stem
        if only and name not in only:
            continue
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        text = mod.run()
        print(text, flush=True)
        print(f"({name}: {time.perf_counter() - t0:.0f} s)", flush=True)
        sections.append(text)
    if only:
        return 0
    speed_after = _python_speed_s()
    head = (
        "# Benchmarks\n\n"
        "Regenerate with `make bench` (runs `bench/run_all.py`; one module: "
        "`.venv/bin/python bench/run_all.py bench_NAME`, which prints without rewriting this file).\n\n"
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; measured {time.strftime('%Y-%m-%d', time.gmtime())}. "
        f"Speed of the machine: a pure-Python loop of {PYTHON_SPEED_ITERATIONS:,} additions took {speed_before:.2f} s "
        f"before the benchmarks and {speed_after:.2f} s after them (compare it before comparing the numbers below with "
        "another file's; where the two differ, the machine's speed changed during the run, and rows measured side by "
        "side in one section are what compares).\n"
    )
    (ROOT / "BENCHMARKS.md").write_text(head + "\n" + "\n\n".join(sections) + "\n")
    print("wrote BENCHMARKS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
