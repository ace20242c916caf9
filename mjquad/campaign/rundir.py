"""Run bookkeeping: the resume rule, failure records, shipped run directories, the campaign
directory itself.

**Resume rule** (:func:`run_state`). A run is finished when its ``metrics.json`` parses, its
``exit_status`` is not ``interrupted`` or ``io_error`` (nor does it record an
``output_error``), its plots were written, and, when it flew (``completed``, ``diverged``,
``controller_failed``), its ``log.npz`` (a complete zip: every member's CRC checked),
``scene.xml`` and ``scenario.toml`` are there. The campaign's own failure records (``error``,
``config_error``, ``crashed``: no log) are finished. On resume a flown run is also checked against
its job (:func:`run_state` with the job): its ``metrics.json`` has every field the tables read
(:data:`METRICS_KEYS`, :data:`VEHICLE_METRICS_KEYS` per vehicle) and the job's seed, its
``scenario.toml`` parses to the job's scenario, and its log's arrays have the shapes that
scenario implies. A run directory that is not finished is named, cleared and run again.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import zipfile
from pathlib import Path
from typing import Any, Sequence

from mjquad.campaign.spec import RUNS_DIR, CampaignSpec, ControllerEntry, Job, run_dir
from mjquad.errors import ConfigError, ExitStatus, RunState, describe
from mjquad.files import LOCK_FILE, TMP_MARK, atomic_write_bytes, atomic_write_text, prepare_out_dir, unique_dir
from mjquad.scenario import scenario_from_dict
from mjquad.version import __version__

__all__ = [
    "CAMPAIGN_FORMAT",
    "CAMPAIGN_FILE",
    "LOG_MEMBERS",
    "RUN_FILES",
    "METRICS_KEYS",
    "VEHICLE_METRICS_KEYS",
    "DISK_ERRNOS",
    "FRAME_DIR",
    "log_problem",
    "run_state",
    "is_finished",
    "clear_partial",
    "failure_record",
    "write_failure_record",
    "is_io_error",
    "write_shipped",
    "sweep",
    "scan_runs",
    "campaign_data",
    "write_campaign_dir",
    "read_campaign",
    "default_campaign_dir",
]

#: Format version of campaign.json.
CAMPAIGN_FORMAT = 1
CAMPAIGN_FILE = "campaign.json"
#: Members a flown run's log.npz must hold (what the campaign reads).
LOG_MEMBERS = ("t", "pos", "ref", "qpos", "qpos_initial", "wind_mps", "sensor_noise", "exit_status")
#: Run files written before the flight: a run that flew has them.
RUN_FILES = ("scenario.toml", "scene.xml")
#: Errors of a full or failing disk, also when wrapped in another exception.
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS})
#: The hidden frame folder of a video being rendered (``video/.<scenario>_seed<N>-<random>``).
FRAME_DIR = re.compile(r"^\..+_seed\d+-")
#: What ``metrics.json`` says of the plots of a run that stopped while making them.
_FIGURES_UNFINISHED = ("pending", "interrupted")


def log_problem(path: Path) -> str:
    """'' when ``path`` is a complete log.npz (zip CRCs and the members the campaign reads);
    otherwise what is wrong with it, in a few words.
    """
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return "log.npz is missing"
    except OSError as e:
        return f"log.npz is unreadable ({e.strerror or e})"
    if size == 0:
        return "log.npz is unreadable (an empty file)"
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
            names = set(z.namelist())
    except Exception as e:  # BadZipFile, EOFError, OSError, struct.error, ...: never raise
        return f"log.npz is unreadable ({size} bytes, truncated or corrupt: {describe(e)})"
    if bad is not None:
        return f"log.npz is unreadable ({size} bytes, member {bad} is corrupt)"
    missing = [k for k in LOG_MEMBERS if f"{k}.npy" not in names]
    if missing:
        return f"log.npz is incomplete (no {missing[0]})"
    return ""


#: What a flown run's metrics.json must hold for the tables (top level, and per vehicle).
METRICS_KEYS = ("scenario", "controller", "seed", "exit_status", "sim_time_s", "vehicles", "success")
VEHICLE_METRICS_KEYS = ("reference_kind", "rmse_m", "max_error_m", "max_tilt_deg", "collisions", "saturation_fraction")


def _npy_shapes(path: Path, names: Sequence[str]) -> dict[str, tuple[int, ...]]:
    """The shapes of members of a .npz, read from their headers (nothing else is loaded)."""
    import numpy as np

    fmt = np.lib.format
    out = {}
    with zipfile.ZipFile(path) as z:
        for n in names:
            with z.open(f"{n}.npy") as f:
                version = fmt.read_magic(f)
                if version == (1, 0):
                    shape = fmt.read_array_header_1_0(f)[0]
                elif version == (2, 0):
                    shape = fmt.read_array_header_2_0(f)[0]
                else:  # a newer header: load the member (a log's arrays are small)
                    with np.load(path) as zz:
                        shape = zz[n].shape
                out[n] = tuple(shape)
    return out


def _comparable(d: dict[str, Any]) -> dict[str, Any]:
    """A scenario's dict without what a run resolves or ships (its vehicles' controllers, a
    user vehicle's or CSV file's path, copied into the run directory): what must match.
    """
    d = json.loads(json.dumps(d, default=str))
    for v in d.get("vehicles", []):
        v.pop("controller", None)
        if "/" in str(v.get("vehicle", "")) or str(v.get("vehicle", "")).endswith(".xml"):
            v.pop("vehicle")
        tr = v.get("trajectory")
        if isinstance(tr, dict):
            tr.pop("file", None)
    return d


def _matches_job(d: Path, m: dict[str, Any], job: Job) -> str:
    """'' when the flown run in ``d`` is ``job``'s: its metrics have every field the tables read,
    its scenario.toml is the job's scenario, its log's arrays have the shapes the scenario implies;
    otherwise what is wrong, in a few words.
    """
    import tomllib

    missing = [k for k in METRICS_KEYS if k not in m]
    if missing:
        return f"metrics.json has no {missing[0]}"
    s = job.scenario
    veh = m["vehicles"] if isinstance(m["vehicles"], dict) else {}
    for v in s.vehicles:
        vm = veh.get(v.name)
        if not isinstance(vm, dict):
            return f"metrics.json has no vehicle {v.name}"
        gone = [k for k in VEHICLE_METRICS_KEYS if k not in vm]
        if gone:
            return f"metrics.json has no {v.name}.{gone[0]}"
    if m["seed"] != job.seed:
        return f"metrics.json is of seed {m['seed']!r}, not {job.seed}"
    try:
        flown = scenario_from_dict(tomllib.loads((d / "scenario.toml").read_text(encoding="utf-8")))
    except Exception as e:  # TOMLDecodeError, ConfigError, OSError: never raise
        return f"scenario.toml does not parse ({describe(e)})"
    if _scenario_key(_comparable(flown.to_dict())) != _scenario_key(_comparable(s.to_dict())):
        return "scenario.toml is not this campaign's scenario"
    try:
        sh = _npy_shapes(d / "log.npz", ("t", "pos", "ref", "qpos", "qpos_initial"))
    except Exception as e:
        return f"log.npz is unreadable ({describe(e)})"
    K, V = round(s.duration_s / s.control_dt_s), len(s.vehicles)
    k = sh["t"][0] if len(sh["t"]) == 1 else -1
    nq = sh["qpos_initial"][0] if len(sh["qpos_initial"]) == 1 else -1
    completed = m["exit_status"] == ExitStatus.COMPLETED.label
    if k < 0 or k > K or (completed and k != K) or sh["pos"] != (k, V, 3) or sh["ref"] != (k, V, 3):
        return (f"log.npz has the wrong shapes for its scenario (t {sh['t']}, pos {sh['pos']}; "
                f"expected {K} ticks of {V} vehicle(s))")
    if len(sh["qpos"]) != 2 or sh["qpos"][1] != nq or sh["qpos"][0] > K * s.substeps or (completed and sh["qpos"][0] != K * s.substeps):
        return f"log.npz has the wrong shapes for its scenario (qpos {sh['qpos']}, expected {K * s.substeps} steps of {nq})"
    return ""


def run_state(run_dir: Path, job: Job | None = None) -> tuple[RunState, str]:
    """The resume rule for one run directory (module docstring): ``(state, why)``. With ``job``
    a flown run is finished only when it is that job's (:func:`_matches_job`). Never raises.
    """
    d = Path(run_dir)
    try:
        text = (d / "metrics.json").read_text(encoding="utf-8")
    except FileNotFoundError:
        return RunState.MISSING, "no metrics.json"
    except (OSError, ValueError) as e:
        return RunState.UNREADABLE, f"metrics.json is unreadable ({describe(e)})"
    try:
        m = json.loads(text)
    except ValueError as e:
        return RunState.UNREADABLE, f"metrics.json does not parse ({describe(e)})"
    if not isinstance(m, dict) or not isinstance(m.get("exit_status"), str):
        return RunState.UNREADABLE, "metrics.json has no exit_status"
    status = ExitStatus.from_label(m["exit_status"])
    if status is None:
        return RunState.UNREADABLE, f"metrics.json has an unknown exit_status {m['exit_status']!r}"
    if status is ExitStatus.INTERRUPTED:
        return RunState.UNFINISHED, "interrupted"
    if status is ExitStatus.IO_ERROR or m.get("output_error"):
        return RunState.IO_ERROR, str(m.get("message") or m.get("output_error") or "")
    if m.get("figures") in _FIGURES_UNFINISHED:
        return RunState.UNFINISHED, "stopped while writing its plots"
    if not status.flew:
        return RunState.FINISHED, ""  # a failure record (error, config_error, crashed): no log
    for name in RUN_FILES:
        if not (d / name).is_file():
            return RunState.UNREADABLE, f"{name} is missing"
    why = log_problem(d / "log.npz")
    if not why and job is not None:
        why = _matches_job(d, m, job)
    return (RunState.UNREADABLE, why) if why else (RunState.FINISHED, "")


def is_finished(run_dir: Path) -> bool:
    """The resume rule (:func:`run_state`): the run is a result and is kept on resume."""
    return run_state(Path(run_dir))[0] is RunState.FINISHED


def clear_partial(run_dir: Path) -> None:
    """Remove a run directory that holds no finished run (what an interrupt or crash left)."""
    if run_dir.exists() and not is_finished(run_dir):
        shutil.rmtree(run_dir)


def failure_record(job: Job, status: ExitStatus, message: str) -> dict[str, Any]:
    """The ``metrics.json`` the campaign writes for a run that produced none of its own."""
    return {
        "scenario": job.scenario.name,
        "controller": job.controller.spec,
        "seed": job.seed,
        "exit_status": status.label,
        "message": message,
        "vehicles": {},
        "solver": {},
    }


def write_failure_record(out: Path, job: Job, status: ExitStatus, *, message: str, traceback_text: str) -> None:
    """``error.txt`` and ``metrics.json`` of a failure record, each atomic (OSError passes)."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "error.txt", traceback_text)
    atomic_write_text(out / "metrics.json", json.dumps(failure_record(job, status, message), indent=2) + "\n")


def is_io_error(e: BaseException) -> bool:
    """An OSError, or an exception caused by a full or failing disk (e.g. the one-line
    ConfigError of an output directory that cannot be written for lack of space).
    """
    if isinstance(e, OSError):
        return True
    seen: set[int] = set()
    x: BaseException | None = e
    while x is not None and id(x) not in seen:
        seen.add(id(x))
        if isinstance(x, OSError) and x.errno in DISK_ERRNOS:
            return True
        x = x.__cause__ or x.__context__
    return False


def write_shipped(job: Job, files: dict[str, bytes]) -> None:
    """Write a shipped run directory, each file atomically, metrics.json last."""
    out = Path(job.run_dir)
    clear_partial(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        parts = Path(name).parts
        if name == "metrics.json" or not parts or Path(name).is_absolute() or ".." in parts or any(x.startswith(".") for x in parts):
            continue
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / name, data)
    if "metrics.json" in files:
        atomic_write_bytes(out / "metrics.json", files["metrics.json"])


def sweep(directory: Path, frame_dirs: bool = False) -> None:
    """Remove what a killed process left in ``directory``: temporary files (``.*.tmp.*``), write
    probes and, with ``frame_dirs``, the video's hidden frame folders. Never raises.
    """
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return
    for e in entries:
        n = e.name
        if not n.startswith("."):
            continue
        with contextlib.suppress(OSError):
            if e.is_dir(follow_symlinks=False):
                if TMP_MARK in n or (frame_dirs and FRAME_DIR.match(n)):
                    shutil.rmtree(e.path, ignore_errors=True)
            elif TMP_MARK in n or n.startswith(".write-probe-"):
                os.unlink(e.path)


def scan_runs(root: Path, jobs: Sequence[Job], warn) -> list[Job]:
    """Apply the resume rule to every job's run directory; returns the jobs to run. An
    unreadable directory is named in one warning line (``warn``) and cleared; finished ones are
    swept of temporary files.
    """
    todo = []
    again_io = 0
    for j in jobs:
        d = Path(j.run_dir)
        state, why = run_state(d, j)
        if state is RunState.FINISHED:
            sweep(d)
            continue
        if state is RunState.UNREADABLE:
            shown = run_dir(root, j.scenario.name, j.controller.label, seed=j.seed)
            warn(f"mjquad: warning: {shown}: {why}; running it again")
            shutil.rmtree(d, ignore_errors=True)
        elif state is RunState.IO_ERROR:
            again_io += 1
        todo.append(j)
    if again_io:
        warn(f"mjquad: running {again_io} run(s) again that could not write their files before (io_error)")
    return todo


def _scenario_key(d: dict[str, Any]) -> str:
    return json.dumps(d, sort_keys=True)


def campaign_data(root: Path, spec: CampaignSpec, video_seed: int | None, *, rebuild: bool = False) -> dict[str, Any]:
    """Check that ``root`` is new, empty or a campaign that this spec may resume (nothing is
    written); returns the campaign.json to write. ``rebuild``: a campaign directory (it has
    ``runs/``) whose campaign.json is missing or damaged is taken as this spec's; the resume
    rule then keeps exactly the runs that are this spec's jobs (:func:`run_state`).
    """
    root = Path(root)
    old: dict[str, Any] = {}
    cfile = root / CAMPAIGN_FILE
    if root.exists() and not root.is_dir():
        raise ConfigError("--out", f"{str(root)!r} is not a directory")
    has_runs = (root / RUNS_DIR).is_dir()
    hint = ("; give --rebuild to rebuild it from this command (the runs that are its own are kept, the others run again), "
            "or use another --out") if has_runs else "; use another --out"
    if cfile.exists():
        try:
            old = json.loads(cfile.read_text(encoding="utf-8"))
            if not isinstance(old, dict) or not isinstance(old.get("scenarios", {}), dict):
                raise ValueError("not a campaign's")
        except (ValueError, OSError):
            if not (rebuild and has_runs):
                raise ConfigError("--out", f"{str(cfile)!r} is not a campaign file (damaged){hint}") from None
            old = {}
        made = old.get("request", {}).get("figures") if isinstance(old.get("request"), dict) else None
        if made is not None and made != spec.figures:
            raise ConfigError(
                "--figures",
                f"{str(root)!r} holds a campaign whose runs were made with --figures {made}, not {spec.figures}; "
                f"give --figures {made} to resume it, or use another --out",
            )
        for s in spec.scenarios:
            before = old.get("scenarios", {}).get(s.name)
            if before is not None and _scenario_key(before) != _scenario_key(s.to_dict()):
                raise ConfigError(
                    "--out",
                    f"{str(root)!r} holds a campaign whose scenario {s.name!r} has other settings "
                    "(disturbances, duration, ...); use another --out, or delete the directory to start over",
                )
    elif root.exists() and any(p.name != LOCK_FILE for p in root.iterdir()) and not (rebuild and has_runs):
        raise ConfigError("--out", f"{str(root)!r} exists and is not a campaign directory (no {CAMPAIGN_FILE}){hint}")
    scen = dict(old.get("scenarios", {}))
    scen.update({s.name: s.to_dict() for s in spec.scenarios})
    return {
        "format": CAMPAIGN_FORMAT,
        "mjquad": __version__,
        "scenarios": scen,
        "request": {
            "scenarios": [s.name for s in spec.scenarios],
            "scenario_labels": list(spec.scenario_labels),
            "controllers": [c.label for c in spec.controllers],
            "controller_specs": {c.label: c.spec for c in spec.controllers},
            "seeds": list(spec.seeds),
            "plugins": list(spec.plugins),
            "video_seed": video_seed,
            "baseline": spec.baseline,
            "figures": spec.figures,
        },
    }


def write_campaign_dir(root: Path, data: dict[str, Any]) -> None:
    """Create the campaign directory (probing that it is writable) and write campaign.json."""
    prepare_out_dir(Path(root))
    atomic_write_text(Path(root) / CAMPAIGN_FILE, json.dumps(data, indent=2) + "\n")


def read_campaign(root: Path) -> tuple[CampaignSpec, int | None]:
    """The spec of the campaign in ``root`` (its last request) and its video seed, from
    campaign.json; a ConfigError naming the file when it is not a campaign's.
    """
    cfile = Path(root) / CAMPAIGN_FILE
    try:
        camp = json.loads(cfile.read_text(encoding="utf-8"))
        req = camp["request"]
        scen = tuple(scenario_from_dict(camp["scenarios"][n]) for n in req["scenarios"])
        specs = req.get("controller_specs") or {}
        ctrls = tuple(ControllerEntry(c, specs.get(c, c)) for c in req["controllers"])
        spec = CampaignSpec(scen, ctrls, tuple(req["seeds"]), tuple(req.get("plugins") or ()),
                            tuple(req.get("scenario_labels") or ()), baseline=req.get("baseline") or "",
                            figures=req.get("figures") or CampaignSpec.figures)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(str(cfile), f"cannot read the campaign: {describe(e)}") from None
    return spec, req.get("video_seed")


def default_campaign_dir() -> Path:
    """campaigns/compare-<UTC time>[-n], never an existing directory."""
    return unique_dir(Path("campaigns"), "compare")
