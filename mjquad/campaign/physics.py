"""The identical-physics check, from the saved runs: every controller of a (scenario, seed)
cell flew the same compiled model (``scene.xml``), from the same initial state
(``qpos_initial``), through the same disturbance realisation (``wind_mps``, ``sensor_noise``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.campaign.document import Code, Paragraph, Strong, inline_md
from mjquad.campaign.rundir import run_state
from mjquad.campaign.spec import CampaignSpec, run_dir
from mjquad.errors import ExitStatus, RunState, describe, warn
from mjquad.files import read_metrics

__all__ = [
    "COMPARED",
    "load_arrays",
    "physics_paragraph",
    "check_identical_physics",
]

#: The arrays of log.npz compared across the controllers of a cell.
COMPARED = ("qpos_initial", "wind_mps", "sensor_noise")


def load_arrays(path: Path, keys: Sequence[str]) -> dict[str, np.ndarray] | None:
    """The named arrays of an .npz file, or None when it cannot be read (never raises)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in keys if k in z.files}
    except Exception:  # OSError, ValueError, EOFError, BadZipFile, ...
        return None


def _rel(root: Path, d: Path) -> str:
    try:
        return Path(d).relative_to(root).as_posix()
    except ValueError:
        return str(d)


def physics_paragraph(root: Path, spec: CampaignSpec) -> Paragraph:
    """Check every cell; returns the paragraph of table.md that states the result. A mismatch
    and a run directory that says it flew but cannot be read are also printed as warnings.
    Runs that did not fly (failure records) or have not run are left out. Never raises.
    """
    root = Path(root)
    cells = 0
    bad: list[str] = []
    unreadable: list[tuple[Path, str]] = []
    for s in spec.scenarios:
        for seed in spec.seeds:
            ref: tuple[bytes, dict[str, np.ndarray]] | None = None
            first = ""
            for c in spec.labels:
                d = run_dir(root, s.name, c, seed=seed)
                state, why = run_state(d)
                if state is RunState.UNREADABLE:
                    unreadable.append((d, why))
                    continue
                m = read_metrics(d) if state is RunState.FINISHED else None
                status = ExitStatus.from_label(str(m.get("exit_status"))) if m else None
                if status is None or not status.flew:
                    continue
                try:
                    xml = (d / "scene.xml").read_bytes()
                except OSError as e:
                    unreadable.append((d, f"scene.xml is unreadable ({describe(e)})"))
                    continue
                arr = load_arrays(d / "log.npz", COMPARED)
                if arr is None:
                    unreadable.append((d, "log.npz is unreadable"))
                    continue
                if ref is None:
                    ref, first = (xml, arr), c
                    continue
                differ = ["scene.xml"] if xml != ref[0] else []
                for k in COMPARED:
                    a, b = arr.get(k, np.zeros(0)), ref[1].get(k, np.zeros(0))
                    if k != "qpos_initial":  # over the ticks both runs lasted: one that stopped early records fewer
                        n = min(len(a), len(b))
                        a, b = a[:n], b[:n]
                    if a.shape != b.shape or a.tobytes() != b.tobytes():
                        differ.append(k)
                if differ:
                    bad.append(f"{s.name} seed {seed}: {c} vs {first} differ in {', '.join(differ)}")
            if ref is not None:
                cells += 1
    for b in bad:
        warn(f"physics differ: {b}")
    for d, why in unreadable:
        warn(f"{d}: {why}; the identical-physics check could not read it")
    if bad or unreadable:
        out: list = ["Identical physics: ", Strong("NOT verified"), ": "]
        parts: list[Paragraph] = [(b,) for b in bad] + [(Code(_rel(root, d)), f": {why}") for d, why in unreadable]
        for i, p in enumerate(parts):
            out += (["; "] if i else []) + list(p)
        return tuple(out) + (".",)
    return (f"Identical physics: verified for {cells} cell(s) (scenario × seed): every controller of a cell flew the same "
            "compiled model (", Code("scene.xml"), "), from the same initial state, through the same disturbance realisation.")


def check_identical_physics(root: Path, spec: CampaignSpec) -> str:
    """:func:`physics_paragraph` as the Markdown line of table.md."""
    return inline_md(physics_paragraph(root, spec))
