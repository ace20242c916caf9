"""Video files: mp4 (H.264 through imageio-ffmpeg's ffmpeg) and GIF (Pillow), each written under a
temporary name and renamed when complete.
"""

from __future__ import annotations

import contextlib
import errno
import os
import time
from pathlib import Path
from typing import Iterable

import numpy as np

from mjquad.files import tmp_name
from mjquad.video.backend import ensure_ffmpeg
from mjquad.video.framing import DEFAULT_FPS

__all__ = [
    "X264_PRESET",
    "X264_CRF",
    "GIF_FPS",
    "GIF_WIDTH_PX",
    "GifFrames",
    "write_video",
]

#: H.264 encoding through libx264: preset and constant rate factor (lower = better, 23 is
#: x264's default). ``veryfast`` is about 2× cheaper than the default ``medium`` at about the
#: same size for these mostly static scenes; the encoder shares the CPU with llvmpipe.
X264_PRESET = "veryfast"


X264_CRF = 23


#: GIF frame rate [frames/s]: GIF stores frame delays in whole centiseconds, so 100/GIF_FPS
#: must be an integer (10, 20, 25, 50) or the GIF plays at the wrong speed; frames are picked
#: from the video's at the GIF's own times (nearest frame). Width of a GIF [px] (for a README;
#: a smaller video keeps its own size).
GIF_FPS = 20


GIF_WIDTH_PX = 480


def _write_error(e: BaseException, path: Path) -> OSError:
    """An OSError naming ``path`` for a failed video write (ffmpeg reports a full disk in its
    stderr, which mediapy passes on as a RuntimeError).
    """
    if isinstance(e, OSError) and e.errno:
        return OSError(e.errno, e.strerror, str(path))
    text = str(e)
    if "No space left" in text:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), type(e).__name__)
    return OSError(errno.EIO, f"writing the video failed ({first[:200]})", str(path))


class GifFrames:
    """The GIF's frames, picked from a video's as they stream by (see :func:`write_video`):
    resized to :data:`GIF_WIDTH_PX` and mapped to one 256-colour palette (that of the first
    frame) as they come, so each costs width × height bytes of memory.
    """

    def __init__(self, video_fps: float):
        self.video_fps = float(video_fps)
        self.frames: list = []
        self._palette = None

    def add(self, i: int, frame: np.ndarray) -> None:
        """Video frame i (shows t = i/video_fps): kept for every GIF time it is nearest to."""
        from PIL import Image

        img = None
        while int(np.floor(len(self.frames) * self.video_fps / GIF_FPS + 0.5)) <= i:
            if img is None:
                img = Image.fromarray(frame)
                if img.width > GIF_WIDTH_PX:
                    img = img.resize(
                        (GIF_WIDTH_PX, max(2, int(round(img.height * GIF_WIDTH_PX / img.width)))),
                        Image.Resampling.LANCZOS,
                    )
                if self._palette is None:
                    self._palette = img.quantize(256, method=Image.Quantize.MEDIANCUT)
                img = img.quantize(palette=self._palette, dither=Image.Dither.NONE)
            self.frames.append(img)

    def save(self, path: Path, duration_s: float) -> None:
        n = max(1, min(len(self.frames), int(round(duration_s * GIF_FPS))))
        first, rest = self.frames[0], self.frames[1:n]
        first.save(path, format="GIF", save_all=True, append_images=rest, duration=int(round(1000 / GIF_FPS)), loop=0)


def write_video(
    frames: Iterable[np.ndarray],
    path: Path,
    fps: float = DEFAULT_FPS,
    *,
    gif_path: Path | None = None,
    timings: dict[str, float] | None = None,
    duration_s: float | None = None,
) -> int:
    """Stream frames to an mp4 (mediapy → ffmpeg, H.264) and optionally a GIF; returns the
    frame count.

    The GIF plays at :data:`GIF_FPS` (a whole number of centiseconds per frame), its frame j
    the video's frame nearest to t = j/GIF_FPS, round(duration_s·GIF_FPS) frames (``duration_s``:
    the flight's duration [s]; default: the video's frames' span), so it lasts the flight's
    duration; it is :data:`GIF_WIDTH_PX` wide (or the video's width if smaller).

    Files are written under a temporary name and renamed when complete. ``timings``, if given,
    receives ``encode`` (wall seconds this process spent handing frames to ffmpeg and waiting
    for it) and ``encode_cpu`` (CPU seconds of the ffmpeg process).
    """
    import resource

    import mediapy

    ensure_ffmpeg()
    path = Path(path)
    tmp = tmp_name(path)
    gtmp = tmp_name(Path(gif_path)) if gif_path is not None else None
    gif = GifFrames(fps) if gif_path is not None else None
    count = 0
    writer = None
    enc = 0.0
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        try:
            for fr in frames:
                t0 = time.perf_counter()
                if writer is None:
                    writer = mediapy.VideoWriter(
                        tmp,
                        shape=fr.shape[:2],
                        fps=fps,
                        codec="h264",
                        crf=X264_CRF,
                        ffmpeg_args=["-preset", X264_PRESET],
                    )
                    writer.__enter__()
                writer.add_image(fr)
                enc += time.perf_counter() - t0
                if gif is not None:
                    gif.add(count, fr)
                count += 1
        finally:
            if writer is not None:
                t0 = time.perf_counter()
                writer.__exit__(None, None, None)
                enc += time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if timings is not None:
            timings["encode"] = enc
            timings["encode_cpu"] = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        if count == 0:
            raise ValueError("no frames to write")
        os.replace(tmp, path)
        if gif is not None:
            gif.save(gtmp, duration_s if duration_s is not None else (count - 1) / fps)
            os.replace(gtmp, gif_path)
    except (RuntimeError, BrokenPipeError, OSError) as e:
        raise _write_error(e, gif_path if (gif_path is not None and path.exists() and count) else path) from None
    finally:
        for p in (tmp, gtmp):
            if p is not None:
                with contextlib.suppress(OSError):
                    os.unlink(p)
    return count
