"""The campaign report leads with what a reader wants: one headline table (success, tracking
error, clearance, compute time per tick, each with its unit), the other counters collapsed in a
``<details>`` section below, the runs whose controller overran the control period flagged, and
a caption on every plot. Read from the ``report.html`` of a real small campaign with
``html.parser``.
"""

import json
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
from conftest import hop_toml

from mjquad import control
from mjquad.campaign import rebuild_report, run_dir
from mjquad.campaign.document import OVERRUN_MARK, number_text, rate_text
from mjquad.cli import main

PLUGIN = str(Path(__file__).resolve().with_name("compare_plugin.py"))
#: The 2 s hop of tests/test_compare.py (the PD completes it) at a 40 ms control period, with a
#: cylinder 1 m off the path (a clearance to report). At 40 ms a PD tick (tens of µs of compute)
#: overruns only if the scheduler stops it for 40 ms within those µs; overrun-pd sleeps 60 ms on
#: every tenth tick (tests/compare_plugin.py), so it overruns on those ticks whatever the load.
CONTROL_DT_S, DURATION_S = 0.04, 2.0
HOP = hop_toml("hop", DURATION_S, DURATION_S, CONTROL_DT_S) + "[[obstacles]]\ncenter = [0.25, 1.0]\nradius = 0.15\nheight = 2.0\n"
#: The ticks on which overrun-pd sleeps: k % 10 == 5 for k < 50 control ticks.
SLEEPING_TICKS = sum(1 for k in range(round(DURATION_S / CONTROL_DT_S)) if k % 10 == 5)


class Page(HTMLParser):
    """The page as a flat sequence: every table (its position, rows as (class, cells)), the
    position of ``<details>``, every caption and paragraph, and the text with positions."""

    def __init__(self):
        super().__init__()
        self.pos = 0  # a counter of start tags and text pieces, in document order
        self.tables: list[dict] = []
        self.details: tuple[int, int] | None = None
        self.captions: list[str] = []
        self.texts: list[tuple[int, str]] = []
        self._row = self._cell = self._caption = None
        self._depth_details = None

    def handle_starttag(self, tag, attrs):
        self.pos += 1
        a = dict(attrs)
        if tag == "table":
            self.tables.append({"pos": self.pos, "rows": []})
        elif tag == "tr":
            self._row = (a.get("class") or "", [])
            self.tables[-1]["rows"].append(self._row)
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "figcaption":
            self._caption = []
        elif tag == "details":
            self._depth_details = self.pos

    def handle_endtag(self, tag):
        self.pos += 1
        if tag in ("td", "th"):
            self._row[1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "figcaption":
            self.captions.append("".join(self._caption).strip())
            self._caption = None
        elif tag == "details":
            self.details = (self._depth_details, self.pos)

    def handle_data(self, data):
        self.pos += 1
        self.texts.append((self.pos, data))
        for buf in (self._cell, self._caption):
            if buf is not None:
                buf.append(data)

    def where(self, text: str) -> list[int]:
        return [p for p, t in self.texts if text in t]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """pd and overrun-pd on the hop, seed 0, through the command line (plots, no video)."""
    control.names()  # the built-ins first; the plugin's controllers are removed after the module
    saved = dict(control._REGISTRY)
    base = tmp_path_factory.mktemp("report")
    (base / "hop.toml").write_text(HOP)
    out = base / "camp"
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.chdir(base)
            code = main(["compare", "hop.toml", "--controllers", "pd,overrun-pd", "--seeds", "0", "--workers", "2",
                         "--plugin", PLUGIN, "--out", str(out), "--no-video", "--quiet", "--figures", "none"])
    finally:
        control._REGISTRY.clear()
        control._REGISTRY.update(saved)
        for name in [m for m in sys.modules if m.startswith("mjquad_plugin_compare_plugin")]:
            del sys.modules[name]
    assert code == 0
    metrics = {c: json.loads((run_dir(out, "hop", c, seed=0) / "metrics.json").read_text()) for c in ("pd", "overrun-pd")}
    return parse(out / "report.html"), metrics, out


def parse(path: Path) -> "Page":
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def headline(page: Page) -> tuple[list[str], dict[str, tuple[str, dict[str, str]]]]:
    t = page.tables[0]
    head = t["rows"][0][1]
    return head, {cells[head.index("controller")]: (cls, dict(zip(head, cells))) for cls, cells in t["rows"][1:]}


@pytest.mark.slow
def test_the_headline_table_comes_first_with_units(report):
    page, metrics, _ = report
    head, rows = headline(page)
    for h in ("success rate, 95 % Wilson CI [%]", "tracking error (RMS) [m]", "tracking error − pd [m]", "clearance (min) [m]", "compute per tick: median [µs]",
              "p95 [µs]", "max [µs]", "ticks over the control period"):
        assert h in head, h
    assert page.details is not None and page.tables[0]["pos"] < page.details[0]
    assert set(rows) == {"pd", "overrun-pd"}
    for c, (_, r) in rows.items():
        v = metrics[c]["vehicles"]["uav1"]
        # built from the runs' own numbers, in the tables' one format (4 significant digits, positional)
        assert r["tracking error (RMS) [m]"] == number_text(v["rmse_m"])
        assert r["clearance (min) [m]"] == number_text(v["min_clearance_m"])
        assert r["max [µs]"] == number_text(metrics[c]["solver"]["solve_time_max_us"])
        assert r["success rate, 95 % Wilson CI [%]"] == rate_text(int(metrics[c]["success"]), 1)  # one seed


@pytest.mark.slow
def test_the_other_counters_are_in_the_details(report):
    page, _, _ = report
    lo, hi = page.details
    head, _ = headline(page)
    for counter in ("saturation_fraction", "max_tilt_deg", "waypoints_reached", "collisions"):
        at = page.where(counter)
        assert at and all(lo < p < hi for p in at), counter
        assert counter not in " ".join(head)
    inside = [t for t in page.tables if lo < t["pos"] < hi]
    assert inside and any(r[1] and r[1][0] == "saturation_fraction" for t in inside for r in t["rows"])


@pytest.mark.slow
def test_a_run_over_the_control_period_is_flagged_and_one_within_it_is_not(report):
    page, metrics, _ = report
    _, rows = headline(page)
    over = metrics["overrun-pd"]["solver"]["solve_time_overrun_ticks"]
    assert over >= SLEEPING_TICKS  # each sleep lasts 1.5 control periods
    assert metrics["overrun-pd"]["solver"]["solve_time_max_us"] > 1e6 * CONTROL_DT_S
    cls, r = rows["overrun-pd"]
    assert cls == "overrun" and r["ticks over the control period"] == f"{OVERRUN_MARK} {over}"
    assert "e+" not in r["max [µs]"]  # tens of thousands of µs, written out
    # the PD computes for tens of µs per tick, three orders of magnitude below the 40 ms period
    assert metrics["pd"]["solver"]["solve_time_overrun_ticks"] == 0
    assert metrics["pd"]["solver"]["solve_time_max_us"] < 1e6 * CONTROL_DT_S
    cls, r = rows["pd"]
    assert cls == "" and r["ticks over the control period"] == "0" and OVERRUN_MARK not in "".join(r.values())
    # a sentence before the details says what the mark means
    lo, _ = page.details
    said = [p for p in page.where("marks a row in which at least one control tick") if p < lo]
    assert said and any(OVERRUN_MARK in t for p, t in page.texts if said[0] - 3 <= p <= said[0])
    assert "40 ms" in next(t for p, t in page.texts if p == said[0])
    # the run is listed, with its seed, in the table of runs over the period
    listed = [cells for t in page.tables[1:] if t["pos"] < lo for cls, cells in t["rows"] if cls == "overrun"]
    assert [c[2:4] for c in listed] == [["overrun-pd", "0"]]


@pytest.mark.slow
def test_every_plot_has_a_caption_that_says_what_it_shows(report):
    page, _, _ = report
    assert len(page.captions) == 2
    xy, err = sorted(page.captions, key=lambda c: "distance" in c)
    assert "xy paths [m]" in xy and "pd, overrun-pd" in xy and "obstacles" in xy
    assert "distance to the reference" in err and "[m]" in err and "time [s]" in err
    assert not any(c in ("hop_xy", "hop_error") for c in page.captions)


@pytest.mark.slow
def test_a_rebuilt_report_has_the_same_headline(report, tmp_path):
    """rebuild_report (from the run directories alone) flags the same rows with the same counts."""
    page, _, out = report
    again = parse(rebuild_report(out, tmp_path / "again.html"))
    assert headline(again) == headline(page)
