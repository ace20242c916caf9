"""Which OpenGL back-end renders here (EGL, OSMesa in a child process), ffmpeg, and the one-line
message when none can.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Sequence

import mujoco

from mjquad.errors import RenderUnavailable, describe

__all__ = [
    "INSTALL_HINT",
    "unavailable_message",
    "check_backend",
    "osmesa_available",
    "render_in_subprocess",
    "ensure_ffmpeg",
]

INSTALL_HINT = (
    "install Mesa's EGL (apt-get install libegl1 libgl1-mesa-dri; MUJOCO_GL=egl, the default) "
    "or OSMesa (apt-get install libosmesa6; MUJOCO_GL=osmesa), or skip the video with --no-video"
)


def unavailable_message(backend: str, cause: str, fallback: str = "") -> str:
    """The one-line reason that no video can be made, with what to install.

    ``cause``: why ``backend`` failed; ``fallback``: why the OSMesa fallback failed, if tried.
    """
    fb = f", and the OSMesa fallback {fallback}" if fallback else ""
    return f"no off-screen OpenGL: MUJOCO_GL={backend or '(unset)'} cannot render ({cause}){fb}; {INSTALL_HINT}"


def _unavailable(backend: str, cause: str) -> RenderUnavailable:
    e = RenderUnavailable(unavailable_message(backend, cause))
    e.backend, e.cause = backend, cause  # for the fallback's message
    return e


def check_backend() -> str:
    """Start a tiny renderer; returns the backend name or raises RenderUnavailable (one line).

    GLFW's "DISPLAY is missing" warnings are silenced here: the exception says it all.
    """
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
            with mujoco.Renderer(m, 32, 32) as r:
                r.update_scene(mujoco.MjData(m))
                r.render()
    except Exception as e:  # FatalError, ImportError, AttributeError... (no usable GL backend)
        raise _unavailable(backend, describe(e)) from None
    return backend


def osmesa_available() -> bool:
    """Whether libOSMesa can be found (PyOpenGL loads it by this name)."""
    return ctypes.util.find_library("OSMesa") is not None


def render_in_subprocess(run_dir: Path, backend: str, extra: Sequence[str] = ()) -> subprocess.CompletedProcess:
    """Re-render a saved run (``mjquad render RUN_DIR *extra``) in a child process with another
    MUJOCO_GL backend; stdout and stderr are captured.
    """
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)  # let mujoco's backend module choose it
    return subprocess.run(
        [sys.executable, "-m", "mjquad.cli", "render", str(run_dir), *extra],
        env=env,
        capture_output=True,
        text=True,
    )


def ensure_ffmpeg() -> str:
    """Point mediapy at imageio-ffmpeg's bundled ffmpeg; returns its path."""
    import imageio_ffmpeg
    import mediapy

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    mediapy.set_ffmpeg(exe)
    return exe
