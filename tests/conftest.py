"""Shared fixtures.

MUJOCO_GL is read once, when mujoco is first imported, and a backend that cannot start here
(``glfw`` without a display, ``osmesa`` without libOSMesa, a typo) aborts the whole test process
inside the renderer. The suite therefore sets it itself, before anything imports mujoco: Mesa's
EGL renders headless on a CPU and on NVIDIA GPUs alike. A user's own value is kept in
``MJQUAD_USER_MUJOCO_GL`` for tests that want it; tests of other backends start subprocesses
with their own environment.
"""

import os

if os.environ.get("MUJOCO_GL", "egl") != "egl":
    os.environ["MJQUAD_USER_MUJOCO_GL"] = os.environ["MUJOCO_GL"]
os.environ["MUJOCO_GL"] = "egl"

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mjquad.model.world import build_world  # noqa: E402
from mjquad.scenario import Obstacle, Scenario, VehicleSpec  # noqa: E402


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under ``pytest -n N --dist loadgroup`` (the Makefile's ``make test``), a test file's tests
    stay on one worker, so its module fixtures fly once (what ``--dist loadfile`` does), except
    in a file that sets ``SPREAD_OVER_WORKERS = True`` (independent cases, e.g. the README's
    examples), whose tests the workers share out one by one. An explicit ``xdist_group`` wins.
    """
    for item in items:
        module = getattr(item, "module", None)
        if module is None or getattr(module, "SPREAD_OVER_WORKERS", False) or item.get_closest_marker("xdist_group"):
            continue
        item.add_marker(pytest.mark.xdist_group(module.__name__))
    # Long work first: xdist hands work out in collection order, so the README's examples (a
    # minute or more each, the campaigns longest) and the files of long tests start at once and
    # the short tests fill in behind them, instead of one long case starting last on one worker.
    items[:] = sorted(items, key=_start_rank)  # a stable sort: the order within a rank is kept


#: Files whose tests start first (their sum is most of the suite's time), in this order.
LONG_FILES = ("test_readme", "test_compare_faults", "test_compare", "test_video", "test_reliability")
#: The README's examples by expected cost: campaigns, then Python scripts, then the demo.
README_ORDER = ("[compare", "[python", "makefile")


def _start_rank(item) -> tuple[int, int]:
    name = getattr(getattr(item, "module", None), "__name__", "")
    if name not in LONG_FILES:
        return (len(LONG_FILES), 0)
    sub = next((k for k, key in enumerate(README_ORDER) if key in item.nodeid), len(README_ORDER))
    return (LONG_FILES.index(name), sub)


@pytest.fixture(autouse=True)
def _no_mujoco_log(tmp_path, monkeypatch):
    """Run every test in its own directory so a stray MUJOCO_LOG.TXT never lands in the repo."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def one_world():
    return build_world(["uav1"], [(0.0, 0.0, 1.0)])


@pytest.fixture
def three_world():
    return build_world(["uav1", "uav2", "uav3"], [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)], [Obstacle((3.0, 3.0), 0.15, 2.0)])


def short_scenario(duration_s=2.0, **kw) -> Scenario:
    """A one-vehicle hop of a few seconds, for tests that need a flight but not a long one."""
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((0.5, 0.0, 1.0),), dwell_s=duration_s)
    return Scenario(name="hop", duration_s=duration_s, vehicles=(v,), **kw)


def hop_toml(name: str = "hop", duration_s: float = 2.0, dwell_s: float = 2.0, control_dt_s: float | None = None) -> str:
    """A scenario file of one vehicle hopping 0.5 m along x: the shortest real flight (tables such
    as ``[[obstacles]]`` or ``[disturbances]`` may be appended to it)."""
    rate = "" if control_dt_s is None else f"control_dt_s = {control_dt_s}\n"
    return (f'name = "{name}"\nduration_s = {duration_s}\n{rate}[[vehicles]]\nname = "uav1"\nstart = [0.0, 0.0, 1.0]\n'
            f"waypoints = [[0.5, 0.0, 1.0]]\ndwell_s = {dwell_s}\n")


def logs_equal(a, b) -> bool:
    """Bit-identical logs (every recorded array and event)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes():
                return False
        elif x != y:
            return False
    return True


def rollouts_on_both_backends(c, ctx, x0, seqs, *, cutoff_m: float = 1.0):
    """The same sequences ``seqs`` from ``x0`` rolled out by an mppi controller ``c`` (reset on
    ``ctx``) on the shared model and on the MuJoCo scene: (numpy's Rollouts, MuJoCo's Rollouts).
    """
    from mjquad.control.mppi_rollouts import MujocoRollout, NumpyRollout

    a = NumpyRollout(c.model, c.loop, ctx, ctx.control_dt_s, cutoff_m=cutoff_m).rollout(x0, seqs)
    mj = MujocoRollout(c.loop, ctx, ctx.control_dt_s, cutoff_m=cutoff_m)
    try:
        b = mj.rollout(x0, seqs)
    finally:
        mj.close()
    return a, b
