"""Controller variants and parameter sweeps in ``mjquad compare``: each variant a row of the
tables, flown on identical physics, with the values it flew recorded in its run."""

import csv
import json

from conftest import hop_toml

from mjquad.cli import main


def test_a_sweep_gives_one_row_per_variant_on_identical_physics(tmp_path, capsys):
    """``--controllers pd,mpc --sweep mpc.horizon_s=0.5,1,2``: pd and three MPC variants (the
    swept controller replaced by its variants), four rows; each run's metrics.json states the
    horizon it flew, and the identical-physics check covers every variant."""
    scen = tmp_path / "hop.toml"
    scen.write_text(hop_toml())
    out = tmp_path / "c"
    code = main(["compare", str(scen), "--controllers", "pd,mpc", "--sweep", "mpc.horizon_s=0.5,1,2", "--seeds", "0",
                 "--out", str(out), "--no-video", "--no-report", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with open(out / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    labels = list(dict.fromkeys(r["controller"] for r in rows))  # table.csv: one row per (cell, metric)
    assert len(labels) == 4 and labels[0] == "pd", labels
    flown = {}
    for lab in labels[1:]:
        (m,) = [json.loads(p.read_text()) for p in out.glob(f"runs/*/{lab}/*/metrics.json")]
        flown[lab] = m["controllers"]["uav1"]["params"]["horizon_s"]
    assert sorted(flown.values()) == [0.5, 1.0, 2.0]
    assert "Identical physics: verified" in (out / "table.md").read_text()
    # a campaign's runs keep the thesis' figures only (the campaign draws its own overlays)
    (pd_run,) = out.glob("runs/*/pd/*")
    assert (pd_run / "xy_path.png").exists() and not (pd_run / "states.png").exists()


def test_a_sweep_value_out_of_bounds_is_one_line_and_nothing_is_written(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["compare", "square", "--controllers", "mpc", "--sweep", "mpc.horizon_s=0.5,0", "--seeds", "0",
                 "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "horizon_s" in err[0] and not out.exists(), err


def test_a_variant_spec_in_controllers_is_a_row_of_its_own(tmp_path, capsys):
    scen = tmp_path / "hop.toml"
    scen.write_text(hop_toml())
    out = tmp_path / "c"
    code = main(["compare", str(scen), "--controllers", "mpc,mpc[horizon_s=1,q_xy=20]", "--seeds", "0",
                 "--out", str(out), "--no-video", "--no-report", "--quiet", "--figures", "none"])
    assert code == 0, capsys.readouterr().err
    with open(out / "table.csv", newline="") as f:
        labels = list(dict.fromkeys(r["controller"] for r in csv.DictReader(f)))
    assert len(labels) == 2 and labels[0] == "mpc" and labels[1] != "mpc"
