"""The OpenGL back-ends MuJoCo is asked for. ``MUJOCO_GL`` is read once, when mujoco is first
imported, so it is set before then: :data:`DEFAULT_GL` by ``import mjquad`` (unless the user set a
value), :data:`VIEWER_GL` by ``mjquad view``.
"""

#: Off-screen rendering: EGL renders headless, on Mesa (CPU) and on NVIDIA GPUs alike. See
#: :mod:`mjquad.video.backend` for the OSMesa fallback.
DEFAULT_GL = "egl"

#: The back-end of MuJoCo's interactive viewer (``mjquad view``): its window is a GLFW window, and
#: under MUJOCO_GL=egl its buffer swaps fail on an X display and it hangs.
VIEWER_GL = "glfw"

__all__ = ["DEFAULT_GL", "VIEWER_GL"]
