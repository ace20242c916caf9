"""Honest campaign tables: a flight cut short of its waypoint schedule is scored on the waypoints
it scheduled and the tables say so; seeds that cannot change a flight are reported as identical
runs, not as a spread of zero; the vehicle is a column; a run's scenario.toml escapes what TOML
cannot hold raw. (``--executor ray`` without an address starting a Ray instance of its own:
tests/test_compare.py, on the suite's one Ray start-up.)
"""

import csv
import dataclasses
import os
import textwrap
import tomllib
from pathlib import Path

import pytest
from conftest import hop_toml, short_scenario

from mjquad.campaign import CampaignSpec
from mjquad.campaign.aggregate import run_success, schedule_cuts, scheduled_waypoints
from mjquad.cli import main
from mjquad.scenario import VehicleSpec, to_toml

#: Two waypoints 0.5 m apart, 2 s each, in a 2 s flight: the second one's turn never begins.
#: The PD reaches a 0.5 m step within 2 s (the success of tests/test_compare.py's 2 s hop), so
#: the flight succeeds on its one scheduled waypoint and would fail on both.
CUT = """
name = "cut"
duration_s = 2.0
[[vehicles]]
name = "uav1"
start = [0.0, 0.0, 1.0]
waypoints = [[0.5, 0.0, 1.0], [1.0, 0.0, 1.0]]
dwell_s = 2.0
"""
#: The same single hop under position noise: the realisation, hence the flight, depends on the seed.
NOISY = hop_toml("noisy") + "[disturbances]\nnoise_pos_m = 0.01\n"
VEHICLES = ("ardrone", "micro-x")


def read_csv(p: Path) -> list[dict[str, str]]:
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def test_scheduled_waypoints_follow_the_schedule_and_the_flight():
    """A waypoint is scheduled within the flight when its turn begins before the last physics
    step: turns begin at i·dwell_s."""
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((0.5, 0.0, 1.0), (1.0, 0.0, 1.0), (1.5, 0.0, 1.0)), dwell_s=2.0)
    for duration_s, k in ((2.0, 1), (2.1, 2), (4.0, 2), (5.0, 3), (6.0, 3), (60.0, 3)):
        s = dataclasses.replace(short_scenario(), duration_s=duration_s, vehicles=(v,))
        assert scheduled_waypoints(v, s) == k, duration_s
        assert schedule_cuts(s) == ([("uav1", k, 3)] if k < 3 else [])
        ok = {"exit_status": "completed", "vehicles": {"uav1": {"waypoints_reached": k, "waypoints_total": 3, "collisions": 0}}}
        short = {"exit_status": "completed", "vehicles": {"uav1": {"waypoints_reached": k - 1, "waypoints_total": 3, "collisions": 0}}}
        assert run_success(ok, s) and not run_success(short, s)
        assert not run_success({**ok, "exit_status": "diverged"}, s)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The two scenario files × two vehicles × seeds 0, 1 with the PD, through the command line."""
    base = tmp_path_factory.mktemp("tables")
    for name, text in (("cut", CUT), ("noisy", NOISY)):
        (base / f"{name}.toml").write_text(textwrap.dedent(text))
    out = base / "camp"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(base)
        code = main(["compare", "cut.toml", "noisy.toml", "--controllers", "pd", "--vehicles", ",".join(VEHICLES),
                     "--seeds", "0,1", "--workers", "2", "--out", str(out), "--no-video", "--quiet", "--figures", "none"])
    assert code == 0
    return out


@pytest.mark.slow
def test_a_cut_schedule_is_scored_on_its_scheduled_waypoints_and_said(campaign):
    md = (campaign / "table.md").read_text()
    table = read_csv(campaign / "table.csv")
    for v in VEHICLES:
        rate = [r for r in table if (r["scenario"], r["vehicle"], r["metric"]) == ("cut", v, "success_rate")]
        assert [r["mean"] for r in rate] == ["1"]  # both seeds: the one scheduled waypoint reached
        total = [r for r in table if (r["scenario"], r["vehicle"], r["metric"]) == ("cut", v, "waypoints_total")]
        assert float(total[0]["mean"]) == 2.0  # the flight's own count is unchanged
    section = md.split("## `cut`, vehicle `ardrone`")[1].split("## ")[0]
    assert "Waypoint schedule cut" in section and "uav1: 1 of 2" in section
    assert "Waypoint schedule cut" not in md.split("## `noisy`, vehicle `ardrone`")[1].split("## ")[0]


@pytest.mark.slow
def test_seeds_that_change_nothing_are_identical_runs_not_a_zero_spread(campaign):
    md = (campaign / "table.md").read_text()
    table = read_csv(campaign / "table.csv")
    still = md.split("## `cut`, vehicle `ardrone`")[1].split("## ")[0]
    noisy = md.split("## `noisy`, vehicle `ardrone`")[1].split("## ")[0]
    # one value and no bracketed interval where the seeds change nothing (its width is zero, and said so)
    rmse_line = next(line for line in still.splitlines() if line.startswith("| rmse_m |"))
    assert "gave identical runs" in still and "no gusts and no sensor noise" in still and "zero width" in still and "[" not in rmse_line
    # the noise realisation differs between the seeds, and so does the flight it perturbs: a t-interval
    assert "identical runs" not in noisy and next(line for line in noisy.splitlines() if line.startswith("| rmse_m |")).count("[") == 1
    rmse = {r["scenario"]: r for r in table if r["metric"] == "rmse_m" and r["vehicle"] == "ardrone"}
    assert float(rmse["cut"]["std"]) == 0.0 and rmse["cut"]["min"] == rmse["cut"]["max"]
    assert float(rmse["noisy"]["std"]) > 0.0


@pytest.mark.slow
def test_the_vehicle_is_a_column(campaign):
    for name in ("table.csv", "runs.csv", "timing.csv"):
        rows = read_csv(campaign / name)
        assert {(r["scenario"], r["vehicle"]) for r in rows} == {(s, v) for s in ("cut", "noisy") for v in VEHICLES}, name
    runs = read_csv(campaign / "runs.csv")
    for r in runs:  # the run directories keep the vehicle in the scenario's directory name
        assert r["run_dir"] == f"runs/{r['scenario']}-{r['vehicle']}/pd/seed{r['seed']}"
        assert (campaign / r["run_dir"] / "metrics.json").is_file()
    md = (campaign / "table.md").read_text()
    assert "| scenario | vehicle | controller | succeeded | success rate, 95 % Wilson CI [%] |" in md
    assert "| `cut` | `micro-x` | `pd` | 2/2 | 100 [34, 100] |" in md  # Wilson at 2/2: [2/(2 + 1.96²), 1]
    page = (campaign / "report.html").read_text()
    assert "<td><code>micro-x</code></td>" in page and "Waypoint schedule cut" in page


# ``--executor ray`` without an address starting an instance of its own (RAY_ADDRESS ignored):
# tests/test_compare.py, on the suite's one Ray start-up.


def test_workers_with_ray_are_described_by_the_help(capsys):
    assert main(["compare", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "with --executor ray, at most this many runs at once" in out


def test_scenario_toml_escapes_control_characters_and_keeps_comments():
    """A vehicle file name may hold a quote, a backslash or a newline: the text still parses
    back to the same scenario, and a note with a newline stays one comment line."""
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((0.5, 0.0, 1.0),), dwell_s=2.0, vehicle=os.sep + 'tmp/we"ird\\\nname\x01.xml')
    s = dataclasses.replace(short_scenario(), vehicles=(v,))
    text = to_toml(s.to_dict(), ["resolved scenario (seed 0)", "uav1: a note\nacross two lines"])
    assert tomllib.loads(text) == s.to_dict()
    assert text.splitlines()[:2] == ["# resolved scenario (seed 0)", "# uav1: a note\\nacross two lines"]
    assert "start = [0.0, 0.0, 1.0]" in text  # a point stays on one line


def test_grouped_statistics_match_each_cell_computed_alone():
    """The one-pass grouped statistics equal numpy's per-cell mean, sample std, min and max (to
    rounding: sums in another order differ by a few ulp), with a metric missing from one run."""
    import numpy as np

    from mjquad.campaign.aggregate import Row, aggregate
    from mjquad.errors import RunState

    rng = np.random.default_rng(7)
    scen = (short_scenario(), dataclasses.replace(short_scenario(), name="hop2"))
    spec = CampaignSpec(scen, ("pd", "mpc"), (0, 1, 2))
    rows, expect = [], {}
    for s in scen:
        for seed in spec.seeds:
            for c in spec.labels:
                vals = {"rmse_m": float(rng.normal(1.0, 0.3)), "max_tilt_deg": float(rng.uniform(0, 10))}
                if (s.name, c, seed) == ("hop2", "mpc", 1):
                    del vals["max_tilt_deg"]
                for k, v in vals.items():
                    expect.setdefault((s.name, c, k), []).append(v)
                rows.append(Row(s.name, s.name, "ardrone", c, seed, RunState.FINISHED, "completed", "", True, vals, {}))
    agg = aggregate(rows, spec)
    assert set(agg.stats) == set(expect)
    for key, vals in expect.items():
        st, a = agg.stats[key], np.array(vals)
        assert st.n == len(vals) and st.total == 3 and not st.identical
        assert st.mean == pytest.approx(a.mean(), rel=1e-14) and st.std == pytest.approx(a.std(ddof=1), rel=1e-12)
        assert (st.min, st.max) == (a.min(), a.max())
    assert agg.cell("hop2", "mpc").runs == 3 and not agg.cell("hop2", "mpc").identical


def test_equal_values_have_their_own_mean_and_no_spread():
    """Three seeds that give the same value (0.1, whose sum 0.30000000000000004 divided by 3 is
    not 0.1): the mean is the value and the standard deviation exactly 0, as min = max says."""
    from mjquad.campaign.aggregate import Row, aggregate
    from mjquad.errors import RunState

    spec = CampaignSpec((short_scenario(),), ("pd",), (0, 1, 2))
    rows = [Row("hop", "hop", "ardrone", "pd", seed, RunState.FINISHED, "completed", "", True,
                {"rmse_m": 0.1, "max_tilt_deg": [3.0, 4.0, 5.0][seed]}, {}) for seed in spec.seeds]
    agg = aggregate(rows, spec)
    st = agg.stats[("hop", "pd", "rmse_m")]
    assert (st.mean, st.std, st.min, st.max) == (0.1, 0.0, 0.1, 0.1)
    spread = agg.stats[("hop", "pd", "max_tilt_deg")]  # and a metric that differs keeps its spread
    assert (spread.mean, spread.std) == (4.0, 1.0)
