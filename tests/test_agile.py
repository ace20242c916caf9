"""The agile benchmark: the parameterised built-ins ``agile-circle`` and ``agile-lemniscate``
(a speed, gusty wind, a start at rest on the reference), ``--sweep speed_mps=...`` making one
scenario per speed, the agile outputs (agile.csv, agile.md, plots/error_vs_speed.png), and every
campaign figure's text inside its figure.
"""

import csv
import json
import math

import numpy as np
import pytest
from scipy import stats as st

from mjquad.campaign import run_dir
from mjquad.campaign.rundir import read_campaign
from mjquad.cli import main
from mjquad.flight.metrics import TRACKING_SETTLING_S
from mjquad.reference.trajectories import reference_for
from mjquad.scenario import builtin as B
from mjquad.scenario import load_scenario, scenario_from_dict

#: The tiny sweep: two speeds, two seeds, two controllers, flights just past the settling time.
SPEEDS = (1, 2)
SEEDS = (0, 1)
CONTROLLERS = ("pd", "mpc")
DURATION_S = 6.0
#: Samples of one lap for the curves' integrals: a polyline's length falls short of the arc by
#: about κ²·Δs²/24 per unit length; at 20000 samples of a 27 m figure-eight (Δs ≈ 1.4 mm, κ ≤ 1
#: 1/m) that is under 1e-7 of it.
LAP_SAMPLES = 20000


def read_csv(p):
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def test_a_speed_spec_gives_its_scenario_named_and_recorded():
    s = load_scenario("agile-circle[speed_mps=3]")
    tr = s.vehicles[0].trajectory
    assert s.name == "agile-circle-speed_mps-3" and s.parameters == (("speed_mps", 3.0),)
    assert tr.kind == "circle" and tr.speed_mps == 3.0 and tr.radius_m == B.AGILE_CIRCLE_RADIUS_M
    assert s.reach_tolerance_m == B.AGILE_REACH_TOLERANCE_M
    d = s.disturbances
    assert d.wind_mps == B.AGILE_WIND_MPS and d.gust_std_mps == B.AGILE_GUST_STD_MPS > 0
    plain = load_scenario("agile-lemniscate")  # the defaults, recorded too; the plain name
    assert plain.name == "agile-lemniscate" and plain.parameters == (("speed_mps", B.AGILE_DEFAULT_SPEED_MPS),)
    # the record survives the TOML layout (campaign.json, a run's scenario.toml)
    assert scenario_from_dict(s.to_dict()).parameters == s.parameters
    assert B.AGILE_SETTLING_S == TRACKING_SETTLING_S  # the scenario layer's copy of the metrics' settling time


@pytest.mark.parametrize("name", ["agile-circle", "agile-lemniscate"])
def test_the_vehicle_starts_at_rest_on_its_reference_and_flies_its_laps_after_settling(name):
    for v in (0.5, 1.0, 3.0):
        s = load_scenario(f"{name}[speed_mps={v}]")
        veh = s.vehicles[0]
        ref = reference_for(veh)
        pos, vel, acc = ref.sample(np.array([0.0]))
        assert np.allclose(pos[0], veh.start, atol=1e-12) and np.allclose(vel[0], 0.0, atol=1e-12)
        assert np.allclose(acc[0], 0.0, atol=1e-12)  # the smoothstep ramp starts with zero acceleration
        # after the settling time the curve runs at full speed (the ramp is over) for its laps
        laps = B.AGILE_CIRCLE_LAPS if name == "agile-circle" else B.AGILE_LEMNISCATE_LAPS
        lap_s = ref.span_s - ref.ramp_s
        assert B.AGILE_RAMP_S < B.AGILE_SETTLING_S
        assert laps * lap_s <= s.duration_s - B.AGILE_SETTLING_S < laps * lap_s + 1.0  # rounded up to a whole second


def test_the_lemniscate_flies_the_speed_on_average_and_asks_the_circles_peak_acceleration():
    """Over one figure-eight at full speed, length / period = the speed parameter; its largest
    acceleration is 1.003·v²/R of the circle (the size's argument), within 1 %."""
    v = 2.0
    s = load_scenario(f"agile-lemniscate[speed_mps={v}]")
    ref = reference_for(s.vehicles[0])
    period = ref.period_s
    t = B.AGILE_RAMP_S + np.linspace(0.0, period, LAP_SAMPLES + 1)
    pos, vel, acc = ref.sample(t)
    length = np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()
    assert length / period == pytest.approx(v, rel=1e-6)
    assert np.linalg.norm(vel, axis=1).max() / v == pytest.approx(2.0 * math.pi * math.sqrt(2.0) / B.GERONO_ARC_PER_SIZE, rel=1e-6)
    peak = np.linalg.norm(acc, axis=1).max()
    assert 1.0 <= peak / (v * v / B.AGILE_CIRCLE_RADIUS_M) < 1.01


@pytest.mark.parametrize("args, field", [
    (["agile-circle[speed=3]"], "agile-circle.speed"),
    (["agile-circle[speed_mps=-1]"], "agile-circle.speed_mps"),
    (["agile-circle[speed_mps=fast]"], "agile-circle.speed_mps"),
    (["agile-circle", "--sweep", "speed_mps=1,0"], "speed_mps"),
    (["agile-circle", "--sweep", "speed_mps=1,1"], "speed_mps"),
    (["square", "--sweep", "speed_mps=1,2"], "no scenario of the campaign has the parameter 'speed_mps'"),
    (["agile-circle", "--sweep", "agile-circle.radius_m=1,2"], "agile-circle.radius_m"),
    (["agile-circle", "--controllers", "pd,mpc", "--baseline", "se3"], "--baseline"),
])
def test_a_bad_scenario_parameter_is_one_line_naming_it_and_nothing_is_written(args, field, tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["compare", *args, "--seeds", "0", "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and field in err[0] and not out.exists(), err


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """``compare agile-circle agile-lemniscate --sweep speed_mps=1,2`` with pd and mpc, two
    seeds, flights of 6 s (one second scored after the 5 s settling), no video."""
    out = tmp_path_factory.mktemp("agile") / "c"
    code = main(["compare", "agile-circle", "agile-lemniscate", "--controllers", ",".join(CONTROLLERS),
                 "--sweep", "speed_mps=" + ",".join(map(str, SPEEDS)), "--seeds", ",".join(map(str, SEEDS)),
                 "--duration", str(DURATION_S), "--workers", "2", "--out", str(out), "--no-video", "--quiet", "--figures", "none"])
    assert code == 0
    return out


def _metric(root, scenario, controller, seed):
    m = json.loads((run_dir(root, scenario, controller, seed=seed) / "metrics.json").read_text())
    return m["vehicles"]["uav1"]["tracking_rms_m"]


@pytest.mark.slow
def test_a_speed_sweep_flies_one_scenario_per_speed_on_identical_seeds(sweep):
    names = {f"{b}-speed_mps-{v}" for b in ("agile-circle", "agile-lemniscate") for v in SPEEDS}
    assert {p.name for p in (sweep / "runs").iterdir()} == names
    table = read_csv(sweep / "table.csv")
    assert {r["scenario"] for r in table} == {f"{b}[speed_mps={v}]" for b in ("agile-circle", "agile-lemniscate") for v in SPEEDS}
    assert "Identical physics: verified for 8 cell(s)" in (sweep / "table.md").read_text()
    # the paired columns of table.csv: mpc − pd on the same seeds, the t-interval of the differences
    for r in table:
        if r["metric"] != "tracking_rms_m" or r["controller"] != "mpc":
            continue
        name = r["scenario"].replace("[", "-").replace("=", "-").rstrip("]")
        d = np.array([_metric(sweep, name, "mpc", s) - _metric(sweep, name, "pd", s) for s in SEEDS])
        lo, hi = st.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=st.sem(d))
        assert r["baseline"] == "pd" and int(r["paired_n"]) == len(SEEDS)
        assert float(r["paired_mean"]) == pytest.approx(d.mean(), rel=1e-8, abs=1e-12)
        assert float(r["paired_ci_low"]) == pytest.approx(lo, rel=1e-8) and float(r["paired_ci_high"]) == pytest.approx(hi, rel=1e-8)
        assert r["paired_excludes_zero"] == str(int(lo > 0 or hi < 0))


@pytest.mark.slow
def test_the_agile_table_gives_each_speed_its_mean_interval_and_successes(sweep):
    rows = read_csv(sweep / "agile.csv")
    runs = read_csv(sweep / "runs.csv")
    assert len(rows) == 2 * len(CONTROLLERS) * len(SPEEDS)
    for r in rows:
        name = f"{r['scenario']}-speed_mps-{r['value']}"
        x = np.array([_metric(sweep, name, r["controller"], s) for s in SEEDS])
        lo, hi = st.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=st.sem(x))
        assert r["parameter"] == "speed_mps" and int(r["n"]) == len(SEEDS)
        assert float(r["tracking_rms_m_mean"]) == pytest.approx(x.mean(), rel=1e-8)
        assert float(r["ci_low"]) == pytest.approx(lo, rel=1e-8) and float(r["ci_high"]) == pytest.approx(hi, rel=1e-8)
        ok = [x for x in runs if x["run_dir"].startswith(f"runs/{name}/{r['controller']}/")]
        assert int(r["succeeded"]) == sum(int(x["success"]) for x in ok) and int(r["runs"]) == len(SEEDS)
        w = st.binomtest(int(r["succeeded"]), len(SEEDS)).proportion_ci(method="wilson")
        assert float(r["success_ci_low"]) == pytest.approx(w.low, abs=1e-9)


@pytest.mark.slow
def test_the_highest_speed_flown_follows_its_definition(sweep):
    """The highest speed: the largest swept one at which every seed succeeded, and at every lower
    one; computed here from runs.csv and read back from agile.md."""
    runs = read_csv(sweep / "runs.csv")
    md = (sweep / "agile.md").read_text()
    section = md.split("## Highest value flown")[1]
    for base in ("agile-circle", "agile-lemniscate"):
        for c in CONTROLLERS:
            best = None
            for v in SPEEDS:
                ok = [int(r["success"]) for r in runs if r["run_dir"].startswith(f"runs/{base}-speed_mps-{v}/{c}/")]
                if len(ok) != len(SEEDS) or not all(ok):
                    break
                best = v
            (line,) = [x for x in section.splitlines() if x.startswith(f"| `{base}` | `ardrone` | `{c}` |")]
            cells = [x.strip() for x in line.strip("|").split("|")]
            assert cells[4] == ("—" if best is None else str(best)), line
    assert (sweep / "plots" / "error_vs_speed.png").stat().st_size > 0
    page = (sweep / "report.html").read_text()
    assert "Tracking error against the swept scenario parameter" in page and "against the swept scenario parameter, one line" in page


@pytest.mark.slow
def test_every_campaign_figure_keeps_its_text_inside_it(sweep, monkeypatch, tmp_path):
    """Each figure the campaign draws (the xy and error overlays of every scenario, the sweep
    plot), rendered with Agg: every text artist it draws (titles, labels, tick labels, legends)
    has its window extent inside the figure's bbox, to one pixel of rounding."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.text import Text

    from mjquad.campaign import plots
    from mjquad.campaign.aggregate import aggregate, collect
    from mjquad.campaign.agile import parameter_sweeps, point_results
    from mjquad.figures import style

    checked = []

    def check(fig):
        """Draw ``fig``, recording each text artist that draws itself (a tick label outside the
        view limits exists but is not drawn), and check its extent."""
        drawn, draw = [], Text.draw

        def recording(self, renderer):
            drawn.append(self)
            return draw(self, renderer)

        with monkeypatch.context() as m:
            m.setattr(Text, "draw", recording)
            fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        box = fig.bbox
        texts = [t for t in drawn if t.get_visible() and t.get_text().strip()]
        assert texts
        for t in texts:
            e = t.get_window_extent(renderer)
            assert e.x0 >= box.x0 - 1 and e.y0 >= box.y0 - 1 and e.x1 <= box.x1 + 1 and e.y1 <= box.y1 + 1, (
                f"{t.get_text()!r} reaches outside the figure: {e} not in {box}")
        checked.append(fig)

    save_fig, save = plots._save_fig, style.save
    monkeypatch.setattr(plots, "_save_fig", lambda fig, *a, **k: (check(fig), save_fig(fig, *a, **k))[1])
    monkeypatch.setattr(style, "save", lambda fig, *a, **k: (check(fig), save(fig, *a, **k))[1])
    spec, seed = read_campaign(sweep)
    root = tmp_path / "c"
    root.mkdir()
    (root / "runs").symlink_to(sweep / "runs", target_is_directory=True)
    plots.write_overlay_plots(root, spec, seed)
    rows = collect(root, spec)
    agg = aggregate(rows, spec)
    sweeps = parameter_sweeps(spec)
    plots.write_sweep_plot(root / "plots" / "error_vs_speed.png", sweeps, [point_results(s, rows, agg) for s in sweeps],
                           controllers=spec.labels)
    assert len(checked) == 2 * len(spec.scenarios) + 1
