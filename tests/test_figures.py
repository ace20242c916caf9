"""Figures of every run: names, formats, the style (size, text), thesis numbers, and the data drawn.

The flights are a 1.5 s one-vehicle hop and a 3 s formation flight (both with ``pd``): the files
and figure contents do not depend on the flight's length.
"""

import dataclasses
import struct
import tomllib
import types

import matplotlib
import numpy as np
import pytest

from mjquad import control
from mjquad.cli import main as cli_main
from mjquad.control import DangerZone
from mjquad.errors import ExitStatus
from mjquad.figures import style
from mjquad.figures.data import danger_zones, plan_array, reference_samples
from mjquad.figures.paths import plot_paths_overlay
from mjquad.figures.sets import run_figures
from mjquad.flight import runner
from mjquad.reference.base import Reference
from mjquad.scenario import Obstacle, Scenario, VehicleSpec
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

#: Figures every one-vehicle run writes (file stems), beside the thesis' four.
STANDARD = ("states", "error", "inputs_uav1", "rotors_uav1", "compute_time")
THESIS_ONE = ("xy_path", "x_t", "y_t", "angles")


def hop() -> Scenario:
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((1.0, 0.5, 1.0),), dwell_s=1.5)
    return Scenario(name="hop", duration_s=1.5, vehicles=(v,))


@pytest.fixture(scope="module")
def hop_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("hop")
    res = runner.run(hop(), "pd", out_dir=out, video=False, progress=False, figure_formats=("png", "pdf"))
    assert res.status is ExitStatus.COMPLETED
    return res


def _png_size_and_dpi(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    i = data.find(b"pHYs")
    ppm = struct.unpack(">I", data[i + 4 : i + 8])[0] if i > 0 else 0
    return w, h, ppm * 0.0254


def test_every_run_writes_the_documented_figures_in_png_and_pdf(hop_run):
    out = hop_run.out_dir
    figs = hop_run.metrics["figures"]
    assert set(figs) == {*THESIS_ONE, *STANDARD}  # not a thesis scenario: keyed by file stem
    for stem in (*THESIS_ONE, *STANDARD):
        assert figs[stem] == f"{stem}.png"
        png, pdf = out / f"{stem}.png", out / f"{stem}.pdf"
        assert pdf.read_bytes()[:5] == b"%PDF-"
        w, h, dpi = _png_size_and_dpi(png)
        assert dpi == pytest.approx(style.PNG_DPI, abs=1)
        # one column wide: the tight bounding box trims or adds at most a few tenths of an inch
        assert 3.0 <= w / style.PNG_DPI <= 4.2, (stem, w)
    assert not (out / "plans.png").exists()  # the log holds no MPC plans


def test_thesis_scenarios_get_their_figure_numbers(tmp_path):
    s = dataclasses.replace(scenarios.load_scenario("square"), duration_s=1.0)
    for ctrl, first in (("pd", 1), ("mpc", 5)):  # the thesis' figures only: the numbered ones
        res = runner.run(s, ctrl, out_dir=tmp_path / ctrl, video=False, progress=False, figures="thesis")
        figs = res.metrics["figures"]
        assert [figs[f"fig8.{first + j}"] for j in range(4)] == ["xy_path.png", "x_t.png", "y_t.png", "angles.png"]


def test_figures_have_paper_size_text_and_a_plain_numbered_title(monkeypatch, tmp_path):
    """Every text of every figure is at least 8 pt at the figure's single-column width, and
    each thesis figure's title is its number and the thesis' caption."""
    seen = {}
    real = style.save

    def inspect(fig, path, formats=style.DEFAULT_FORMATS):
        w, _ = fig.get_size_inches()
        sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text().strip()]
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        seen[path.stem] = (w, min(sizes), titles)
        return real(fig, path, formats)

    monkeypatch.setattr(style, "save", inspect)
    s = dataclasses.replace(scenarios.load_scenario("square"), duration_s=1.0)
    runner.run(s, "pd", out_dir=tmp_path / "r", video=False, progress=False)
    assert set(seen) >= {*THESIS_ONE, *STANDARD}
    for stem, (w, smallest, _titles) in seen.items():
        assert w == pytest.approx(style.COLUMN_WIDTH_IN), stem
        assert smallest >= 8.0, stem
    assert seen["xy_path"][2] == ["Fig. 8.1: Square trajectory"]
    assert seen["x_t"][2] == ["Fig. 8.2: Position x of the vehicle"]
    assert seen["angles"][2] == ["Fig. 8.4: Angles of the vehicle"]


def test_style_is_not_applied_globally(hop_run):
    """The figures' settings live in a context: matplotlib's own defaults are untouched."""
    assert matplotlib.rcParams["font.size"] == matplotlib.rcParamsDefault["font.size"]
    assert matplotlib.rcParams["savefig.dpi"] == matplotlib.rcParamsDefault["savefig.dpi"]


def test_reference_is_sampled_from_the_reference_objects(hop_run):
    """A reference that moves is drawn as it moves: sampling r(t) over the log's times, not
    joining waypoints (a circle reference here, synthetic)."""
    log = hop_run.log

    class Circle(Reference):
        def position(self, t):
            return np.array([np.cos(t), np.sin(t), 1.0])

    class Placed(Circle):  # placed from measured states (as a virtual point): its position() only extrapolates
        follows_states = True

    r = reference_samples([Circle()], log)
    np.testing.assert_allclose(r[:, 0, 0], np.cos(log.t))
    # a reference placed from measured states comes from the log
    np.testing.assert_array_equal(reference_samples([Placed()], log), log.ref)


def test_plans_figure_from_a_log_with_plans(hop_run, tmp_path):
    """A Log with MPC plans (predicted positions per tick) gets the plans figure."""
    log = hop_run.log
    K = len(log.t)
    H = 20
    # a synthetic plan: from each tick's position straight to the waypoint, H points
    goal = np.array([1.0, 0.5, 1.0])
    frac = np.linspace(1 / H, 1.0, H)[None, :, None]
    plan = log.pos[:, 0][:, None, :] + frac * (goal - log.pos[:, 0])[:, None, :]
    plan[::3] = np.nan  # ticks without a plan are skipped
    withplan = dataclasses.replace(log, plan=plan[:, None])
    prep = prepare(hop(), "pd")
    figs = run_figures(
        withplan,
        prep.scenario,
        prep.references,
        params=prep.world.vehicles,
        controller_names=prep.controller_names,
        controllers=prep.controllers,
        out=tmp_path,
        formats=("png",),
    )
    assert figs["plans"] == "plans.png" and (tmp_path / "plans.png").stat().st_size > 1000
    assert plan_array(plan, 1).shape == (K, 1, H, 3)


def test_danger_zones_are_labelled_with_their_radii():
    def declaring(*zones):  # a controller as the plots see it: its declared danger zones
        return types.SimpleNamespace(danger_zones=lambda o: tuple(DangerZone(s, e, o.radius + 0.26 + e) for s, e in zones))

    o = Obstacle((0.0, 0.0), 0.15, 2.0)
    z = danger_zones([declaring(("d_D", 0.6), ("d_M", 0.8))], [o])
    assert [round(r, 2) for _, _, r, _ in z] == [1.01, 1.21]
    assert "d_D = 0.60 m" in z[0][3] and "1.01 m" in z[0][3] and "d_M = 0.80 m" in z[1][3]
    (one,) = danger_zones([declaring(("d_D", 0.6), ("d_M", 0.6))], [o])  # equal radii: one circle, both names
    assert "d_D = 0.60 m = d_M = 0.60 m" in one[3]
    assert danger_zones([control.make("pd")], [o]) == []  # a controller without zones draws none


def test_obstacle_mpc_declares_its_zones_from_its_parameters_and_hull():
    prep = prepare(scenarios.load_scenario("obstacle"), "obstacle-mpc")
    c, o = prep.controllers[0], prep.scenario.obstacles[0]
    c.reset(control.ControllerContext(prep.world.vehicles[0], prep.scenario.control_dt_s, prep.scenario.physics_dt_s,
                                      prep.scenario.obstacles))
    d_d, d_m = c.danger_zones(o)
    p = c.obstacle
    assert (d_d.symbol, d_d.edge_m, d_m.symbol, d_m.edge_m) == ("d_D", p.danger_m, "d_M", p.dm_m)
    # the centre is R + r_hull + d from the axis when the hull is d from the surface
    assert d_d.centre_radius_m == pytest.approx(o.radius + c.r_hull + p.danger_m)
    assert d_m.centre_radius_m - d_d.centre_radius_m == pytest.approx(p.dm_m - p.danger_m)
    assert c.r_hull >= prep.world.vehicles[0].radius_m


def test_only_a_scenario_that_declares_thesis_figures_gets_their_numbers(tmp_path):
    """The numbering is the scenario's declaration, not its name: the built-in square under
    another name keeps 8.5-8.8; with the declaration removed its figures are keyed by file."""
    s = dataclasses.replace(scenarios.load_scenario("square"), name="my-square", duration_s=1.0)
    assert s.first_thesis_figure("mpc") == 5 and s.first_thesis_figure("pd") == 1
    plain = dataclasses.replace(s, thesis_figures=())
    assert plain.first_thesis_figure("mpc") is None
    figs = runner.run(plain, "mpc", out_dir=tmp_path / "p", video=False, progress=False).metrics["figures"]
    assert not any(k.startswith("fig8.") for k in figs) and figs["xy_path"] == "xy_path.png"


def test_formation_figures_use_the_thesis_numbers_and_names(tmp_path):
    s = dataclasses.replace(scenarios.load_scenario("formation"), duration_s=3.0)
    res = runner.run(s, "pd", out_dir=tmp_path / "f", video=False, progress=False)
    figs = res.metrics["figures"]
    assert [figs[f"fig8.{n}"] for n in range(13, 24)] == [
        "uav1_x_t.png",
        "uav1_y_t.png",
        "uav1_3d.png",
        "uav2_x_t.png",
        "uav2_y_t.png",
        "uav2_3d.png",
        "uav3_x_t.png",
        "uav3_y_t.png",
        "uav3_3d.png",
        "angles.png",
        "formation_plane.png",
    ]
    for stem in ("states", "error", "compute_time", "inputs_uav1", "inputs_uav2", "inputs_uav3", "rotors_uav3"):
        assert (tmp_path / "f" / f"{stem}.png").exists()
    from mjquad.figures.formation import reference_names, roles_of

    assert roles_of(s, ["uav1", "uav2", "uav3"]) == ["leader", "follower 0", "follower 1"]
    assert reference_names(s, ["uav1", "uav2", "uav3"]) == ["reference", "virtual point", "virtual point"]


def test_figure_format_flag(tmp_path, capsys):
    toml = tmp_path / "hop.toml"
    toml.write_text(
        'duration_s = 0.5\n[[vehicles]]\nname = "uav1"\nstart = [0.0, 0.0, 1.0]\nwaypoints = [[0.2, 0.0, 1.0]]\n'
    )
    assert (
        cli_main(
            ["run", str(toml), "--figure-format", "png,jpeg", "--out", str(tmp_path / "x"), "--no-video", "--quiet"]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--figure-format" in err[0] and "png, pdf, svg" in err[0]
    assert not (tmp_path / "x").exists()
    assert (
        cli_main(["run", str(toml), "--figure-format", "svg", "--out", str(tmp_path / "y"), "--no-video", "--quiet"])
        == 0
    )
    assert (tmp_path / "y" / "xy_path.svg").read_text().lstrip().startswith("<?xml")
    assert not (tmp_path / "y" / "xy_path.png").exists()


def test_overlaid_paths_never_hide_each_other(monkeypatch, tmp_path):
    """Two controllers flying the same path (the worst case): distinct colours and line styles,
    the first drawn widest and the second narrower on top, so both stay visible."""
    lines = {}
    real = style.save

    def grab(fig, path, formats=style.DEFAULT_FORMATS):
        ax = fig.axes[0]
        lines.update({ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")})
        return real(fig, path, formats)

    monkeypatch.setattr(style, "save", grab)
    t = np.linspace(0, 1, 50)
    pos = np.stack([t, t, 0 * t + 1], axis=1)[:, None]
    plot_paths_overlay(
        tmp_path / "o.png", "overlay", [("pd", pos, True), ("mpc", pos, True), ("pd", pos + 0.01, False)]
    )
    pd_, mpc = lines["pd"], lines["mpc"]
    assert pd_.get_linewidth() > mpc.get_linewidth() + 0.5  # the lower one shows on both sides
    assert mpc.get_zorder() > pd_.get_zorder()
    assert pd_.get_color() != mpc.get_color() and pd_.get_linestyle() != mpc.get_linestyle()
    assert (tmp_path / "o.png").exists()


def test_thesis_figures_round_trip_and_bad_entries_name_the_field():
    from mjquad.errors import ConfigError
    from mjquad.scenario import scenario_from_dict, to_toml

    s = scenarios.load_scenario("square")
    assert scenario_from_dict(tomllib.loads(to_toml(s.to_dict()))) == s  # a run's scenario.toml flies the same figures
    for value, msg in (({"pd": 30}, r"^thesis_figures\.pd: expected the number N of a thesis figure 8\.N, 1 to 23, got 30$"),
                       ({"pd": True}, r"^thesis_figures\.pd: expected"), ([1], r"^thesis_figures: expected a table")):
        with pytest.raises(ConfigError, match=msg):
            scenario_from_dict({**s.to_dict(), "thesis_figures": value})


#: metrics.json keys that measure this machine's wall time (they differ between any two runs).
_TIMING_KEYS = ("wall_time_s", "realtime_factor")


def _without_timing(m):
    """metrics with the wall-clock measurements left out (``solve_time_*`` are compute times)."""
    if isinstance(m, dict):
        return {k: _without_timing(v) for k, v in m.items() if k not in _TIMING_KEYS and not k.startswith("solve_time")}
    if isinstance(m, list):
        return [_without_timing(v) for v in m]
    return m


def _figure_files(out):
    return sorted(p.name for p in out.iterdir() if p.suffix in (".png", ".pdf", ".svg"))


def test_figures_none_writes_no_figure_and_changes_nothing_else(hop_run, tmp_path, capsys):
    """``figures="none"`` (runner.run and ``mjquad run --figures none``): no figure file, an
    empty ``figures`` mapping, and the same flight, log and metrics as the default run, which
    writes them all (``hop_run``: the default figures)."""
    import json

    from conftest import logs_equal

    from mjquad.simulation.log import Log

    default = hop_run.out_dir
    assert _figure_files(default) and all((default / f).is_file() for f in hop_run.metrics["figures"].values())
    res = runner.run(hop(), "pd", out_dir=tmp_path / "none", video=False, progress=False, figure_formats=("png", "pdf"),
                     figures="none")
    out = res.out_dir
    assert res.status is ExitStatus.COMPLETED and _figure_files(out) == []
    m = json.loads((out / "metrics.json").read_text())
    assert m["figures"] == {} and res.metrics["figures"] == {}
    d = json.loads((default / "metrics.json").read_text())
    assert _without_timing({**m, "figures": None}) == _without_timing({**d, "figures": None})
    assert logs_equal(Log.load(out / "log.npz"), Log.load(default / "log.npz"))
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in default.iterdir() if p.name not in _figure_files(default))
    # the command line: --figures none, and a value it does not know is one line, exit 2
    from mjquad.campaign import spec

    with pytest.raises(runner.ConfigError, match="--figures"):
        spec.CampaignSpec((hop(),), ("pd",), (0,), figures="some")
    toml = tmp_path / "hop.toml"
    toml.write_text(runner.to_toml(hop().to_dict(), []))
    assert cli_main(["run", str(toml), "--figures", "none", "--out", str(tmp_path / "cli"), "--no-video", "--quiet"]) == 0
    assert _figure_files(tmp_path / "cli") == [] and json.loads((tmp_path / "cli" / "metrics.json").read_text())["figures"] == {}
    capsys.readouterr()
    assert cli_main(["run", str(toml), "--figures", "some", "--out", str(tmp_path / "bad"), "--no-video", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--figures" in err[0] and not (tmp_path / "bad").exists()
    with pytest.raises(runner.ConfigError, match="figures"):
        runner.run(hop(), "pd", out_dir=tmp_path / "bad2", video=False, progress=False, figures="some")
    assert not (tmp_path / "bad2").exists()
