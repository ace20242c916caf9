"""The README opens with the demo GIF that experiments/demo_gif.py writes (docs/demo.gif): it is
there, it is referenced at the top of the README (an image, not a code block), and it is what
the run's GIF path makes: GIF_WIDTH_PX wide, playing the script's flight in real time.
"""

import importlib.util
from pathlib import Path

import pytest
from test_video import _gif_duration_s

from mjquad import video

ROOT = Path(__file__).resolve().parents[1]
GIF = ROOT / "docs" / "demo.gif"
#: A README asset loads with the page: a few MB at most [MB].
MAX_GIF_MB = 5.0
#: The GIF must appear within the README's first lines (right under the title).
TOP_LINES = 5


def demo_script():
    spec = importlib.util.spec_from_file_location("demo_gif", ROOT / "experiments" / "demo_gif.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_demo_gif_is_committed_and_small():
    assert GIF.is_file()
    assert demo_script().DEMO_GIF == GIF
    assert GIF.stat().st_size <= MAX_GIF_MB * 1e6


def test_the_readme_opens_with_the_demo_gif():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("# ")
    top = lines[:TOP_LINES]
    at = [i for i, ln in enumerate(top) if ln.startswith("![") and ln.rstrip().endswith("(docs/demo.gif)")]
    assert at, top
    assert not any(ln.startswith("```") for ln in lines[: at[0]])  # an image line, outside any code block


def test_the_demo_gif_is_the_runs_gif_of_the_declared_flight():
    from PIL import Image

    with Image.open(GIF) as im:
        assert im.width == video.GIF_WIDTH_PX
        assert im.n_frames == round(demo_script().DEMO_DURATION_S * video.GIF_FPS)
    # whole centiseconds per frame (checked inside), so the delays add up to the flight's duration
    assert _gif_duration_s(GIF) == pytest.approx(demo_script().DEMO_DURATION_S, rel=0.02)
