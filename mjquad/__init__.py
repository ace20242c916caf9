"""mjquad: a MuJoCo testbed for model predictive control of quadrotor UAVs.

Units are SI throughout (m, s, kg, N, N·m, rad); quaternions are MuJoCo's, w first.
See README.md for the set-up and docs/conventions.md for the conventions.
"""

__version__ = "0.1.0"

import os as _os

# Off-screen rendering defaults to EGL (headless, works on Mesa and on NVIDIA). MUJOCO_GL is
# read once, when mujoco is first imported, so it is set here, before any submodule imports
# mujoco; a value the user set wins. See mjquad/video.py for the OSMesa fallback.
_os.environ.setdefault("MUJOCO_GL", "egl")

#: The OpenGL backend of MuJoCo's interactive viewer (``mjquad view``): its window is a GLFW
#: window, and under MUJOCO_GL=egl its buffer swaps fail on an X display and it hangs, so
#: ``mjquad view`` sets MUJOCO_GL to this before mujoco is imported.
VIEWER_GL = "glfw"
