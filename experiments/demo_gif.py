"""The README's demo GIF (docs/demo.gif): the thesis' leader–follower triangle flown with ``mpc``.

The flight is the built-in ``formation`` scenario (thesis §8.4: a leader and two followers at
l_d = 1.3 m, every vehicle on the linear MPC) with the leader's path at a brisker pace, so that
a short loop shows the whole path: it starts at (2, 0) as the thesis' does and is sent to the
thesis' other DEMO_WAYPOINTS waypoints, (3, −2), (2, 2), (1, 0), (0, 0), DEMO_DWELL_S each
instead of 10 s, for DEMO_DURATION_S in all. At that pace the leader, held to its 10° tilt, does
not settle within the reach tolerance at every waypoint (metrics.json says which): the GIF shows
the formation moving; the thesis' flight itself is experiments/formation.py's. The GIF is the one ``mjquad run --gif`` writes (mjquad.video: GIF_FPS
frames per second, whole centiseconds per frame, GIF_WIDTH_PX wide, so it plays in real time),
copied to docs/demo.gif; the run directory (video.mp4, log, figures, metrics.json) stays in --out.

Run: .venv/bin/python experiments/demo_gif.py [--out DIR] [--gif PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from pathlib import Path

import mjquad  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios

ROOT = Path(__file__).resolve().parent.parent
SCENARIO, CONTROLLER = "formation", "mpc"
#: How long each of the leader's waypoints is its reference [s] (the thesis': 10 s), how many of
#: them are flown, and the flight's duration [s]: the GIF lasts as long.
DEMO_DWELL_S = 3.0
DEMO_WAYPOINTS = 4
DEMO_DURATION_S = DEMO_DWELL_S * DEMO_WAYPOINTS
DEMO_GIF = ROOT / "docs" / "demo.gif"


def demo_scenario():
    """The formation with the leader's waypoints after its start, DEMO_WAYPOINTS of them,
    DEMO_DWELL_S each."""
    s = scenarios.load_scenario(SCENARIO)
    leader = s.vehicles[0]
    wps = leader.waypoints[1 : 1 + DEMO_WAYPOINTS]
    lead = dataclasses.replace(leader, waypoints=wps, dwell_s=DEMO_DWELL_S)
    # not the thesis' flight (its pace differs), so its figures are not numbered as the thesis' are
    return dataclasses.replace(s, name="formation-demo", duration_s=DEMO_DURATION_S, vehicles=(lead, *s.vehicles[1:]),
                               thesis_figures=())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments" / "demo_gif")
    p.add_argument("--gif", type=Path, default=DEMO_GIF, help="where the GIF goes (default docs/demo.gif)")
    a = p.parse_args(argv)
    res = runner.run(demo_scenario(), CONTROLLER, a.out, gif=True, figures="seed", progress=False)
    if res.status.label != "completed":
        print(f"demo_gif: the flight ended {res.status.label}: {res.metrics.get('message')}", file=sys.stderr)
        return 1
    a.gif.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(a.out / "video.gif", a.gif)
    print(f"{a.gif} ({a.gif.stat().st_size / 1e6:.1f} MB, {DEMO_DURATION_S:g} s); run directory {a.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
