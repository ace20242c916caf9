"""A resume trusts nothing it has not checked: a finished run counts as finished only when its
metrics.json has every field the tables read, its scenario.toml is the campaign's scenario and
its log's arrays have the shapes that scenario implies; otherwise it is named in one line and run
again. A damaged campaign.json is one line pointing at ``--rebuild``, which rebuilds it from the
command and keeps the runs that are the campaign's."""

import csv
import json

import numpy as np
import pytest
from conftest import hop_toml

from mjquad.cli import main
from mjquad.simulation.log import Log


def compare(scen, out, *extra):
    return main(["compare", str(scen), "--controllers", "pd,mpc", "--seeds", "0,1", "--out", str(out), "--no-video",
                 "--no-report", "--quiet", "--figures", "none", "--workers", "2", *extra])


@pytest.fixture
def campaign(tmp_path, capsys):
    scen = tmp_path / "hop.toml"
    scen.write_text(hop_toml(duration_s=1.0, dwell_s=1.0))
    out = tmp_path / "c"
    assert compare(scen, out) == 0, capsys.readouterr().err
    capsys.readouterr()
    return scen, out


def run_dir(out, c, seed):
    return out / "runs" / "hop" / c / f"seed{seed}"


def test_damaged_runs_are_named_and_run_again_and_the_others_kept(campaign, capsys):
    scen, out = campaign
    d = run_dir(out, "pd", 0)  # metrics.json without the vehicles the tables read
    m = json.loads((d / "metrics.json").read_text())
    del m["vehicles"]
    (d / "metrics.json").write_text(json.dumps(m))
    d = run_dir(out, "pd", 1)  # a log whose qpos lost a column
    log = Log.load(d / "log.npz")
    Log.save(type(log)(**{**log.__dict__, "qpos": log.qpos[:, :-1]}), d / "log.npz")
    d = run_dir(out, "mpc", 0)  # the scenario of another flight
    (d / "scenario.toml").write_text((d / "scenario.toml").read_text().replace("duration_s = 1.0", "duration_s = 2.0"))
    kept = run_dir(out, "mpc", 1) / "log.npz"
    before = kept.stat().st_mtime_ns
    assert compare(scen, out) == 0
    err = capsys.readouterr().err
    for c, seed, why in (("pd", 0, "metrics.json has no vehicles"), ("pd", 1, "log.npz has the wrong shapes for its scenario (qpos"),
                         ("mpc", 0, "scenario.toml is not this campaign's scenario")):
        assert f"runs/hop/{c}/seed{seed}: {why}" in err and "running it again" in err, err
    assert kept.stat().st_mtime_ns == before  # the run that was its own is kept
    with open(out / "runs.csv", newline="") as f:
        assert all(r["exit_status"] == "completed" for r in csv.DictReader(f))
    assert np.asarray(Log.load(run_dir(out, "pd", 1) / "log.npz").qpos).shape[1] == 7  # flown again, whole


def test_a_damaged_campaign_file_points_at_rebuild_which_keeps_the_campaigns_runs(campaign, capsys):
    scen, out = campaign
    (out / "campaign.json").write_text("{ half a file")
    kept = run_dir(out, "mpc", 1) / "log.npz"
    before = kept.stat().st_mtime_ns
    assert compare(scen, out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "campaign.json' is not a campaign file (damaged); give --rebuild" in err[0], err
    assert compare(scen, out, "--rebuild") == 0
    assert json.loads((out / "campaign.json").read_text())["request"]["controllers"] == ["pd", "mpc"]
    assert kept.stat().st_mtime_ns == before  # every run was the campaign's: none flown again


def test_campaign_json_records_the_figures_and_a_resume_keeps_to_them(campaign, capsys):
    """The runs of one campaign have one figure set: campaign.json records the ``--figures`` it
    was run with (and the report's rebuild reads it back); a resume with another is refused in one
    line naming the recorded one, nothing written; a resume with the same keeps every run."""
    from mjquad.campaign.rundir import read_campaign

    scen, out = campaign
    assert json.loads((out / "campaign.json").read_text())["request"]["figures"] == "none"
    assert read_campaign(out)[0].figures == "none"
    cfile = (out / "campaign.json").read_text()
    kept = run_dir(out, "pd", 0) / "log.npz"
    before = kept.stat().st_mtime_ns
    assert compare(scen, out, "--figures", "thesis") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "made with --figures none, not thesis; give --figures none to resume it" in err[0], err
    assert (out / "campaign.json").read_text() == cfile and kept.stat().st_mtime_ns == before
    assert compare(scen, out) == 0  # the same --figures: a resume with nothing left to fly
    assert kept.stat().st_mtime_ns == before
    assert json.loads((out / "campaign.json").read_text())["request"]["figures"] == "none"
