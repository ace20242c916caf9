"""Command line: ``mjquad run``, ``mjquad list``, ``mjquad render``, ``mjquad view``, ``mjquad compare``.

Exit status: 0 completed; 1 any other error of mjquad's (one line, e.g. campaign workers that
could not start); 2 bad input (one line on stderr naming the field, nothing written);
3 diverged; 4 controller failed; 5 I/O error; 130 interrupted. A run that stops early keeps
everything it recorded in its run directory.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path

from mjquad.errors import ConfigError, ExitStatus, MjquadError, RenderUnavailable, describe, one_line_warnings
from mjquad.figures import FIGURE_SETS
from mjquad.files import describe_os_error, remove_dead_leftovers, remove_leftovers
from mjquad.gl import VIEWER_GL
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import apply_disturbance_overrides
from mjquad.scenario.vehicles import is_builtin, resolve_path

__all__ = [
    "build_parser",
    "apply_vehicle_override",
    "main",
]



class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage + error otherwise)
        print(f"mjquad: error: {message}", file=sys.stderr)
        raise SystemExit(2)


#: Largest video width or height [px]: 4096 covers 4K UHD (3840 × 2160); an off-screen frame
#: buffer beyond it is 64 MiB a frame and past what Mesa's llvmpipe renders (its largest
#: renderbuffer is 8192 px on a side), so a larger size is a typo, refused before any work
#: instead of failing at the first frame as "no OpenGL".
MAX_VIDEO_SIDE_PX = 4096


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 640x480, got {text!r}") from None
    if w <= 0 or h <= 0 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"expected positive even width and height, got {text!r}")
    if w > MAX_VIDEO_SIDE_PX or h > MAX_VIDEO_SIDE_PX:
        raise argparse.ArgumentTypeError(f"expected a width and height of at most {MAX_VIDEO_SIDE_PX} px, got {text!r}")
    return w, h


def _fps(text: str) -> float:
    try:
        f = float(text)
    except ValueError:
        f = -1.0
    if not (0 < f <= 240):
        raise argparse.ArgumentTypeError(f"expected a frame rate in (0, 240] frames/s, got {text!r}")
    return f


def _formats(text: str) -> tuple[str, ...]:
    from mjquad.figures.style import FORMATS  # local: matplotlib only when a figure format is parsed

    items = tuple(dict.fromkeys(x.strip().lower() for x in text.split(",") if x.strip()))
    if not items or any(x not in FORMATS for x in items):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(FORMATS)}, got {text!r}")
    return items


def _camera(text: str) -> str:
    if not text.strip() or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"expected overview, top, chase or a camera name of the scene, got {text!r}")
    return text


def _seed(text: str) -> int:
    try:
        s = int(text)
    except ValueError:
        s = -1
    if s < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return s


def build_parser() -> argparse.ArgumentParser:
    """The ``mjquad`` command line parser (its subcommands and their options)."""
    p = _Parser(prog="mjquad", description="MuJoCo testbed for MPC of quadrotors")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="fly a scenario and write its run directory")
    r.add_argument("scenario", help="built-in scenario name (see `mjquad list`) or a .toml file")
    r.add_argument("--controller", help="controller for every vehicle (overrides the scenario): a name, "
                                        "or a spec such as mpc[horizon_s=1.5]")
    r.add_argument("--param", action="append", default=[], metavar="[CONTROLLER.]KEY=VALUE",
                   help="override a controller parameter, e.g. horizon_s=1.5, or mpc.horizon_s=1.5 for the "
                        "vehicles flying mpc (repeatable; see docs/parameters.md)")
    r.add_argument("--vehicle", metavar="NAME|FILE",
                   help="vehicle for every vehicle of the scenario: a built-in name (see `mjquad list`) or an MJCF file")
    r.add_argument("--out", type=Path, help="run directory (default runs/<scenario>-<controller>-<time>); new or empty, "
                                            "or holding a run only with --overwrite")
    r.add_argument("--overwrite", action="store_true", help="replace the run in --out (its files are removed first)")
    r.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    r.add_argument("--no-video", action="store_true", help="skip the video")
    r.add_argument("--gif", action="store_true", help="also write video.gif")
    r.add_argument("--video-size", type=_size, default=(640, 480), help="WIDTHxHEIGHT [px] (default 640x480)")
    r.add_argument("--fps", type=_fps, default=30.0, help="video frame rate [1/s] (default 30)")
    r.add_argument("--full-look", action="store_true", help="shadows and reflections (slow on a CPU)")
    r.add_argument("--figure-format", type=_formats, default=("png",), metavar="FMT[,FMT]",
                   help="figure file formats, comma-separated: png, pdf, svg (default png)")
    r.add_argument("--camera", type=_camera, default=None, metavar="overview|top|chase|NAME",
                   help="video view: overview (framed on the flight, default), top, chase, or a camera of the scene")
    r.add_argument("--figures", choices=FIGURE_SETS, default="all",
                   help="figures to write: all (default), thesis (the thesis' only) or none (log, metrics and video only)")
    r.add_argument("--disturb", action="append", default=[], metavar="KEY=VALUE",
                   help="override a [disturbances] key, e.g. wind_mps=[2,0,0] or mass_scale=1.1 (repeatable)")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    r.add_argument("--plugin", action="append", default=[], metavar="MODULE|FILE.py",
                   help="import a module or .py file first, e.g. one that registers your controllers (repeatable)")
    sub.add_parser("list", help="list scenarios and controllers")
    rd = sub.add_parser("render", help="re-render the video of a saved run from its log")
    rd.add_argument("run_dir", type=Path)
    rd.add_argument("--gif", action="store_true", help="also write video.gif")
    rd.add_argument("--video-size", type=_size, default=(640, 480))
    rd.add_argument("--fps", type=_fps, default=30.0)
    rd.add_argument("--full-look", action="store_true")
    rd.add_argument("--camera", type=_camera, default=None, metavar="overview|top|chase|NAME",
                    help="video view: overview (framed on the flight, default), top, chase, or a camera of the scene")
    rd.add_argument("--plugin", action="append", default=[], metavar="MODULE|FILE.py",
                   help="import a module or .py file first, e.g. one that registers your controllers (repeatable)")
    vw = sub.add_parser("view", help="replay a saved run in MuJoCo's interactive viewer (needs a display)")
    vw.add_argument("run_dir", type=Path)
    vw.add_argument("--once", action="store_true",
                    help="play the replay once, from the start to the end at real time, then close the viewer (scripts, tests)")
    vw.add_argument("--plugin", action="append", default=[], metavar="MODULE|FILE.py",
                    help="import a module or .py file first, e.g. one that registers your controllers (repeatable)")
    # `mjquad compare`: see mjquad/campaign/ and the README
    c = sub.add_parser("compare", help="fly controllers x scenarios x seeds on identical physics: tables, plots, video, report")
    c.add_argument("scenarios", nargs="*", help="built-in scenario names or .toml files (default: every built-in scenario)")
    c.add_argument("--controllers", help="comma-separated controller names or specs, e.g. pd,mpc[horizon_s=1] "
                                         "(default: every registered controller)")
    c.add_argument("--sweep", action="append", default=[], metavar="[CONTROLLER.|SCENARIO.]KEY=V1,V2,...",
                   help="fly one variant of CONTROLLER per value, each a row of the tables, e.g. mpc.horizon_s=0.5,1,2 "
                        "(repeatable: several keys of one controller give every combination); a KEY without a dot, or "
                        "SCENARIO.KEY, is a scenario parameter: one variant of every (or that) built-in scenario with it per "
                        "value, e.g. speed_mps=1,2,3 for agile-circle and agile-lemniscate")
    c.add_argument("--rebuild", action="store_true", help="rebuild a missing or damaged campaign.json in --out from this "
                   "command; the runs there that are its own are kept, the others run again")
    c.add_argument("--baseline", metavar="CONTROLLER", help="the controller the tables' paired differences (controller - "
                   "baseline, on identical seeds) are taken from (default: the first controller listed)")
    c.add_argument("--vehicles", metavar="A,B,...", help="fly every scenario with each of these vehicles (built-in names or MJCF files); "
                   "the vehicle is a column of the tables")
    c.add_argument("--seeds", default="0-2", help="seeds, e.g. 0,1,2 or 0-4 or 0-2,7 (default 0-2)")
    c.add_argument("--out", type=Path, help="campaign directory (default campaigns/compare-<time>); an existing campaign is resumed")
    c.add_argument("--workers", type=_positive_int, help="parallel runs (default: one per core); with --executor ray, at most "
                   "this many runs at once (default: one per CPU of the Ray cluster)")
    c.add_argument("--executor", choices=("local", "ray"), default="local", help="local process pool (default) or Ray")
    c.add_argument("--address", help="Ray cluster address (with --executor ray; default: start a local Ray instance of its own)")
    c.add_argument("--plugin", action="append", default=[], metavar="MODULE|FILE.py",
                   help="import a module or .py file in every worker first, e.g. to register controllers (repeatable)")
    c.add_argument("--disturb", action="append", default=[], metavar="KEY=VALUE",
                   help="override a [disturbances] key of every scenario, e.g. wind_mps=[2,0,0] (repeatable)")
    c.add_argument("--duration", type=_duration, help="override every scenario's duration [s] (quick looks)")
    c.add_argument("--no-video", action="store_true", help="skip the side-by-side videos")
    c.add_argument("--video-seed", type=_seed, help="seed shown in the videos and drawn bold in the plots (default: the first)")
    c.add_argument("--video-size", type=_size, default=(320, 240), help="size of one tile WIDTHxHEIGHT [px] (default 320x240)")
    c.add_argument("--fps", type=_fps, default=30.0, help="video frame rate [1/s] (default 30)")
    c.add_argument("--no-report", action="store_true", help="skip report.html")
    c.add_argument("--figures", choices=FIGURE_SETS, default="thesis",
                   help="each run's own figures: thesis (the thesis', default), all, or none (the campaign's plots are made either way)")
    c.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return p


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


def _duration(text: str) -> float:
    try:
        d = float(text)
    except ValueError:
        d = -1.0
    if not (0 < d < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return d


def apply_vehicle_override(s, vehicle: str | None):
    """``--vehicle NAME|FILE``: that vehicle for every vehicle of the scenario (a file relative
    to the working directory).
    """
    import dataclasses


    if vehicle is None:
        return s
    spec = vehicle if is_builtin(vehicle) else str(resolve_path(vehicle, "--vehicle"))
    return dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=spec) for v in s.vehicles))


def _sigterm(signum, frame):  # turn SIGTERM into the same clean stop as Ctrl-C
    raise KeyboardInterrupt


def _mujoco_importable() -> str:
    """'' if mujoco imports; else one line saying why (MUJOCO_GL is read once, when mujoco is imported)."""
    try:
        import mujoco  # noqa: F401
    except Exception as e:  # AttributeError (osmesa without libOSMesa), RuntimeError (bad value)...
        gl = os.environ.get("MUJOCO_GL", "")
        return (
            f"MUJOCO_GL={gl!r}: cannot import mujoco ({describe(e)}); set MUJOCO_GL=egl "
            "(Mesa's EGL works headless) or install the backend (osmesa: apt-get install libosmesa6)"
        )
    return ""


def _viewer_backend() -> None:
    """``mjquad view``: MuJoCo's viewer draws with GLFW whatever off-screen backend videos use,
    so MUJOCO_GL is set to :data:`mjquad.gl.VIEWER_GL` while mujoco is not imported yet (otherwise
    :func:`mjquad.video.view_run` says why it cannot open the viewer).
    """
    if "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = VIEWER_GL


def _first_interrupt_only(signum, frame) -> None:
    """SIGINT handler of ``compare``: a KeyboardInterrupt the first time, then SIGINT is ignored."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run the ``mjquad`` command line (``argv`` default: ``sys.argv[1:]``); returns the exit status.
    The library's warnings (:class:`~mjquad.errors.MjquadWarning`) are printed as one line each.
    """
    own = threading.current_thread() is threading.main_thread()
    before = signal.getsignal(signal.SIGINT) if own else None
    try:
        with one_line_warnings():
            return _main(argv)
    except KeyboardInterrupt:  # a Ctrl-C that came while another was being handled: no traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # and none for a third, while this process exits
        print("mjquad: interrupted", file=sys.stderr)
        return ExitStatus.INTERRUPTED.code
    finally:
        # the console script (argv None) is about to exit: a dropped Ctrl-C stays dropped; a caller
        # from Python (tests, scripts) gets its own SIGINT handler back
        if own and argv is not None and before is not None:
            signal.signal(signal.SIGINT, before)


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # usage errors (exit 2) and --help (exit 0)
        return int(e.code or 0)
    if args.cmd == "view":
        _viewer_backend()
    why = _mujoco_importable()
    if why:
        print(f"mjquad: error: {why}", file=sys.stderr)
        return ExitStatus.CONFIG_ERROR.code
    signal.signal(signal.SIGTERM, _sigterm)
    try:
        if args.cmd in ("run", "render", "view"):
            from mjquad.control.plugins import load_plugins  # local: only the subcommand that needs it pays for its import (mjquad --help, list)

            load_plugins(args.plugin)
        if args.cmd == "list":
            from mjquad import control  # local: only the subcommand that needs it pays for its import (mjquad --help, list)
            from mjquad.model.world import (
                describe_builtin_vehicles,  # local: only the subcommand that needs it pays for its import (mjquad --help, list)
            )

            print("scenarios:   " + ", ".join(scenarios.names()))
            print("controllers: " + ", ".join(control.names()))
            print("vehicles:")
            for name, p, what in describe_builtin_vehicles():
                print(f"  {name:<9} {p.mass_kg * 1000:7.1f} g  {p.layout:<6} thrust/weight {p.thrust_to_weight:4.2f}  "
                      f"hull radius {p.radius_m:.3f} m  {what}")
            return 0
        if args.cmd == "run":
            from mjquad.flight import runner  # local: only the subcommand that needs it pays for its import (mjquad --help, list)

            s = apply_vehicle_override(apply_disturbance_overrides(scenarios.load_scenario(args.scenario), args.disturb), args.vehicle)
            res = runner.run(
                s,
                controller=args.controller,
                out_dir=args.out,
                seed=args.seed,
                video=not args.no_video,
                gif=args.gif,
                progress=None if not args.quiet else False,
                video_size=args.video_size,
                video_fps=args.fps,
                full_look=args.full_look,
                params=args.param,
                figure_formats=args.figure_format,
                camera=args.camera,
                figures=args.figures,
                overwrite=args.overwrite,
            )
            if not args.quiet:
                print(runner.vehicle_summary(res.metrics))
                print(f"results in {res.out_dir}/ (metrics.json, log.npz, plots, {res.metrics.get('video')})")
            if res.status is not ExitStatus.COMPLETED:
                print(f"mjquad: run stopped: {res.status.label}: {res.metrics.get('message') or res.log.message}", file=sys.stderr)
            return res.status.code
        if args.cmd == "compare":
            if threading.current_thread() is threading.main_thread():
                # the first Ctrl-C stops the campaign; the user's further ones while it stops its workers and
                # writes its line are dropped, so they cannot cut that short or end it in a traceback
                # (main(argv) called from Python gets its own handler back at the end: see main)
                signal.signal(signal.SIGINT, _first_interrupt_only)
            from mjquad.campaign import CompareOptions, compare  # local: only the subcommand that needs it pays for its import (mjquad --help, list)

            return compare(CompareOptions(
                scenarios=tuple(args.scenarios), controllers=args.controllers, sweep=tuple(args.sweep), vehicles=args.vehicles, seeds=args.seeds,
                out=args.out, workers=args.workers, executor=args.executor, address=args.address, plugins=tuple(args.plugin),
                disturb=tuple(args.disturb), duration_s=args.duration, video=not args.no_video, video_seed=args.video_seed,
                video_size=args.video_size, video_fps=args.fps, report=not args.no_report, quiet=args.quiet,
                figures=args.figures, baseline=args.baseline, rebuild=args.rebuild))
        if args.cmd == "view":
            from mjquad import video  # local: only the subcommand that needs it pays for its import (mjquad --help, list)
            from mjquad.flight import runner  # local: only the subcommand that needs it pays for its import (mjquad --help, list)

            if not video.has_display():  # before loading anything: one line, exit 2
                video.view_run(None, None, args.run_dir)
            prep, log = runner.load_run(args.run_dir)
            rp = video.view_run(prep.world.model, log, args.run_dir, once=args.once)
            if args.once:
                print(f"mjquad view: played to t = {rp.t:.3f} s, physics step {rp.index + 1} of {len(log.qpos)}", file=sys.stderr)
            return 0
        if args.cmd == "render":
            from mjquad.flight import runner  # local: only the subcommand that needs it pays for its import (mjquad --help, list)

            prep, log = runner.load_run(args.run_dir)
            if args.camera is not None:
                runner.check_camera(prep.world.model, args.camera)
            remove_dead_leftovers(args.run_dir)  # what a killed run or render left (kill -9), before writing there
            try:
                desc = runner.write_video(prep, log, args.run_dir, gif=args.gif, size=args.video_size, fps=args.fps,
                                          full_look=args.full_look, camera=args.camera)
                m = runner.read_metrics(args.run_dir)
                if m is not None:
                    m["video"] = desc
                    runner.write_metrics(args.run_dir, m)
            finally:
                remove_leftovers(args.run_dir)
            print(f"wrote {args.run_dir / 'video.mp4'}: {desc}")
            return 0
    except ConfigError as e:
        print(f"mjquad: error: {e}", file=sys.stderr)
        return ExitStatus.CONFIG_ERROR.code
    except RenderUnavailable as e:
        print(f"mjquad: error: {e}", file=sys.stderr)
        return ExitStatus.IO_ERROR.code
    except KeyboardInterrupt as e:
        out = getattr(e, "out_dir", None)
        where = (f" while writing the {e.phase}; the flight's log.npz and metrics.json are kept in {out}/"
                 f" (`mjquad render {out}` makes the video)") if out is not None else ""
        print(f"mjquad: interrupted{where}", file=sys.stderr)
        return ExitStatus.INTERRUPTED.code
    except OSError as e:

        print(f"mjquad: error: {describe_os_error(e)}", file=sys.stderr)
        return ExitStatus.IO_ERROR.code
    except MjquadError as e:
        print(f"mjquad: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
