"""The campaign report: one self-contained static HTML page (``report.html``), rendered from
the jinja2 template ``templates/report.html.j2``.

It leads with what a reader wants (:func:`~mjquad.campaign.headline.headline_document`): one
table with a row per scenario × vehicle × controller — success rate, tracking error [m],
clearance [m] where there are obstacles, compute time per tick [µs] (median, p95, max) — the
rows in which some tick's compute took longer than the control period marked (the ``overrun``
style and :data:`~mjquad.campaign.document.OVERRUN_MARK`), a sentence saying what the mark means,
and those runs listed. Then what was flown, the overlay plots and the side-by-side videos, each
with a caption saying what it shows; then, collapsed (``<details>``), every other metric and
counter (the results and timing documents that ``table.md`` and ``timing.md`` are written from:
the same :class:`~mjquad.campaign.document.Document` objects). Every number goes through
:func:`~mjquad.campaign.document.cell_text`.

Images and videos are embedded as base64 ``data:`` URIs and the style sheet is inline, so the
file reads offline, alone, in any browser: no script, no external asset, no network access. A
video larger than ``max_video_mb`` is linked (relative path) instead of embedded.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

from mjquad.campaign.aggregate import aggregate, collect
from mjquad.campaign.agile import agile_document, parameter_sweeps
from mjquad.campaign.document import Code, Column, Document, Strong, Table, cell_text
from mjquad.campaign.headline import headline_document
from mjquad.campaign.physics import physics_paragraph
from mjquad.campaign.rundir import read_campaign
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.tables import results_document
from mjquad.campaign.timing_tables import timing_document, timing_table
from mjquad.files import atomic_write_text
from mjquad.scenario.disturbances import Disturbances
from mjquad.version import __version__

__all__ = [
    "MAX_VIDEO_MB",
    "TEMPLATE",
    "write_report",
    "rebuild_report",
]

#: Videos above this size [MB] are linked instead of embedded.
MAX_VIDEO_MB = 40.0
TEMPLATE = "report.html.j2"
_TEMPLATES = Path(__file__).with_name("templates")


def _parts(p) -> list[tuple[str, str]]:
    """A paragraph (or one fragment) as (kind, text) pairs for the template."""
    items = p if isinstance(p, (tuple, list)) else (p,)
    return [("code", x.text) if isinstance(x, Code) else ("strong", x.text) if isinstance(x, Strong) else ("text", str(x))
            for x in items]


def _environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(_TEMPLATES)), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=False, lstrip_blocks=False)
    env.filters["parts"] = _parts
    env.filters["cell"] = cell_text
    env.globals["zip"] = zip
    return env


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _flown(spec: CampaignSpec) -> Table:

    defaults = Disturbances().to_dict()
    rows = []
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        dist = s.disturbances.to_dict()
        diff = ", ".join(f"{k} = {json.dumps(v)}" for k, v in dist.items() if defaults.get(k) != v) or "none"
        rows.append((label, vehicle, s.duration_s, len(s.vehicles), len(s.obstacles), diff))
    cols = (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("duration_s", "duration", "s", kind="num"), Column("vehicles", "vehicles", kind="int"),
            Column("obstacles", "obstacles", kind="int"), Column("disturbances", "disturbances"))
    return Table(cols, tuple(rows))


def write_report(root: Path, spec: CampaignSpec, headline: Document, *, results: Document, timing: Document,
                 out: Path | None = None, max_video_mb: float = MAX_VIDEO_MB, video_seed: int | None = None,
                 agile: Document | None = None) -> Path:
    """Write ``report.html`` for a campaign directory from its documents (``video_seed``: the
    seed its plots and videos show, default the first; ``agile``: the sweep of a scenario
    parameter, :mod:`mjquad.campaign.agile`, shown after the headline); returns its path.
    """
    from mjquad.campaign.plots import SWEEP_PLOT, plot_captions  # local: matplotlib only when the report is made
    from mjquad.campaign.video import video_captions  # local: the rendering stack only when the report is made

    root = Path(root)
    out = Path(out) if out is not None else root / "report.html"
    seed = spec.seeds[0] if video_seed is None else video_seed
    vcap, pcap = video_captions(spec, seed), plot_captions(spec, seed)
    videos: list[dict[str, Any]] = []
    for v in sorted((root / "video").glob("*.mp4")) if (root / "video").is_dir() else []:
        mb = v.stat().st_size / 1e6
        videos.append({"name": v.stem, "caption": vcap.get(v.stem, v.stem), "mb": mb, "rel": v.relative_to(root).as_posix(),
                       "data_uri": _data_uri(v, "video/mp4") if mb <= max_video_mb else ""})
    files = sorted((root / "plots").glob("*.png")) if (root / "plots").is_dir() else []
    files.sort(key=lambda p: p.stem != SWEEP_PLOT)  # the sweep's summary first, then per scenario
    plots = [{"name": p.stem, "caption": pcap.get(p.stem, p.stem), "data_uri": _data_uri(p, "image/png")} for p in files]
    page = _environment().get_template(TEMPLATE).render(
        name=root.resolve().name, version=__version__, flown=_flown(spec), controllers=spec.labels, seeds=spec.seeds,
        plugins=spec.plugins, headline=headline, agile=agile, results=results, timing=timing, videos=videos, plots=plots)
    atomic_write_text(out, page)
    return out


def rebuild_report(campaign_dir: Path, out: Path | None = None, max_video_mb: float = MAX_VIDEO_MB) -> Path:
    """Write ``report.html`` again from a campaign directory: its last request
    (``campaign.json``) and its run directories; returns its path.
    """
    root = Path(campaign_dir)
    spec, video_seed = read_campaign(root)
    rows = collect(root, spec)
    agg = aggregate(rows, spec)
    results = results_document(spec, agg, rows, physics=physics_paragraph(root, spec))
    timing = timing_document(timing_table(rows, agg), ("Rebuilt from the run directories: the throughput of the call "
                                                       "that ran them is in ", Code("timing.md"), "."))
    sweeps = parameter_sweeps(spec)
    return write_report(root, spec, headline_document(spec, agg, rows), results=results, timing=timing, out=out,
                        max_video_mb=max_video_mb, video_seed=video_seed,
                        agile=agile_document(sweeps, rows, agg, outside=spec.outside_envelope) if sweeps else None)
