"""Off-screen videos of a flight, made by replaying its log (never inside the simulation loop).

The pipeline, one module each: :mod:`~mjquad.video.backend` (which OpenGL back-end renders here,
ffmpeg), :mod:`~mjquad.video.framing` (where the cameras look), :mod:`~mjquad.video.overlays`
(what is drawn over the model), :mod:`~mjquad.video.render` (frames from the log, and why they are
fast on a CPU), :mod:`~mjquad.video.encode` (mp4 and GIF files) and :mod:`~mjquad.video.viewer`
(``mjquad view``). The names below are the ones the rest of mjquad and a user's script use.
"""

from mjquad.video.backend import check_backend, ensure_ffmpeg, osmesa_available, render_in_subprocess, unavailable_message
from mjquad.video.encode import GIF_FPS, GIF_WIDTH_PX, X264_CRF, X264_PRESET, GifFrames, write_video
from mjquad.video.framing import (
    DEFAULT_CAMERA,
    DEFAULT_FPS,
    DEFAULT_SIZE,
    OVERVIEW_ELEVATION_DEG,
    TOP_ELEVATION_DEG,
    VIEWS,
    AutoView,
    ChaseView,
    check_camera,
    fit_distance,
    make_views,
    min_vehicle_px,
    sight_blocked,
)
from mjquad.video.overlays import VERDICT_RGB, Overlay, draw_verdict, verdict_region
from mjquad.video.render import MAX_SCENE_GEOMS, STAGES, FrameRenderer, frame_indices, look_model, render_frames, replay_state
from mjquad.video.viewer import (
    KEY_COMMA,
    KEY_END,
    KEY_HOME,
    KEY_LEFT,
    KEY_PERIOD,
    KEY_RIGHT,
    KEY_SPACE,
    SCRUB_S,
    Replay,
    has_display,
    view_run,
)

__all__ = [
    "DEFAULT_CAMERA", "DEFAULT_FPS", "DEFAULT_SIZE", "GIF_FPS", "GIF_WIDTH_PX", "KEY_COMMA", "KEY_END", "KEY_HOME", "KEY_LEFT",
    "KEY_PERIOD", "KEY_RIGHT", "KEY_SPACE", "MAX_SCENE_GEOMS", "OVERVIEW_ELEVATION_DEG", "SCRUB_S", "STAGES", "TOP_ELEVATION_DEG",
    "VERDICT_RGB", "VIEWS", "X264_CRF", "X264_PRESET", "AutoView", "ChaseView", "FrameRenderer", "GifFrames", "Overlay", "Replay",
    "check_backend", "check_camera", "draw_verdict", "ensure_ffmpeg", "fit_distance", "frame_indices", "has_display", "look_model",
    "make_views", "min_vehicle_px", "osmesa_available", "render_frames", "render_in_subprocess", "replay_state", "sight_blocked",
    "unavailable_message", "verdict_region", "view_run", "write_video",
]
