"""What a campaign flies: controllers × scenarios × seeds, and where each run's directory is.

A campaign is data (:class:`CampaignSpec`): scenarios (each with its own name, the run key, and
the labels the tables show: the scenario it was made from and the vehicle that flies it),
controller entries (a label, the column of the tables and the run directory's name, and a spec
string, what :func:`mjquad.flight.runner.run` is given; today the two are the same controller name),
and seeds. :meth:`CampaignSpec.jobs` turns it into one :class:`Job` per run.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any, Sequence

from mjquad.errors import ConfigError
from mjquad.figures import FIGURE_SETS
from mjquad.scenario import Scenario
from mjquad.scenario import builtin as _builtin
from mjquad.scenario.specs import KEY_RE, NAME_RE, sweep_values
from mjquad.scenario.vehicles import is_builtin, resolve_path

__all__ = [
    "RUNS_DIR",
    "SAFE_NAME",
    "MAX_SEED_RANGE",
    "ControllerEntry",
    "vehicle_label",
    "Job",
    "CampaignSpec",
    "run_dir",
    "parse_seeds",
    "parse_list",
    "vehicle_variants",
    "split_sweeps",
    "scenario_variants",
]

RUNS_DIR = "runs"
#: A name that can be one component of a path on every platform.
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
#: A seed range longer than this is a typo, not a campaign.
MAX_SEED_RANGE = 100000


@dataclasses.dataclass(frozen=True)
class ControllerEntry:
    """One controller of a campaign: ``label`` names its column and its run directories, ``spec``
    is what the runner builds (a registered name today; parameter variants give both later).
    """

    label: str
    spec: str

    @classmethod
    def of(cls, x: "ControllerEntry | str") -> "ControllerEntry":
        """An entry from itself or from a controller name (label and spec the same)."""
        return x if isinstance(x, ControllerEntry) else cls(str(x), str(x))

    def __str__(self) -> str:
        return self.label


def vehicle_label(s: Scenario) -> str:
    """The vehicles of a scenario, as the tables show them: built-in names, a user's file by
    its stem; several different ones joined with ``+``.
    """
    names = [v.vehicle if is_builtin(v.vehicle) else Path(v.vehicle).stem for v in s.vehicles]
    return "+".join(dict.fromkeys(names))


@dataclasses.dataclass(frozen=True)
class Job:
    """One run of a campaign (picklable; sent to a worker).

    Attributes:
        scenario: the scenario (the same object for every controller of a cell).
        controller: the controller entry (a plain name is taken as label and spec).
        seed: the run's seed (it draws the disturbance realisation).
        run_dir: the run directory (absolute) on the campaign's machine.
        plugins: modules or ``.py`` files to import in the worker first.
        ship: run in a temporary directory and return the files (remote workers) instead of
            writing ``run_dir``.
        figures: the run's own figures, as :func:`mjquad.flight.runner.run`'s ``figures``: ``thesis``
            (the thesis' figures, the default), ``all`` or ``none``.
    """

    scenario: Scenario
    controller: ControllerEntry
    seed: int
    run_dir: str
    plugins: tuple[str, ...] = ()
    ship: bool = False
    figures: str = "thesis"

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller", ControllerEntry.of(self.controller))

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.scenario.name, self.controller.label, self.seed)

    @property
    def label(self) -> str:
        return f"{self.scenario.name}/{self.controller.label}/seed{self.seed}"


@dataclasses.dataclass(frozen=True)
class CampaignSpec:
    """What a campaign flies: every controller on every scenario with every seed.

    Attributes:
        scenarios: each flown as it is; its ``name`` keys the run directories.
        controllers: controller entries or plain names.
        seeds: non-negative, distinct.
        plugins: imported in every process before anything runs.
        scenario_labels: per scenario, the name of the scenario it was made from (the
            ``scenario`` column of the tables); default its own name. :func:`vehicle_variants`
            sets it.
        figures: each run's own figures (``--figures``): ``thesis`` (the thesis' figures, the
            default), ``all`` or ``none`` (no per-run figure; the campaign's tables, overlay
            plots, videos and report are made from the logs either way).
        baseline: the label of the controller the tables' paired differences are taken from
            (``--baseline``); default the first controller.
        outside_envelope: (scenario name, why) of the points of a scenario sweep that are not
            flown because they are beyond their vehicle's envelope (``mjquad compare`` drops them).
    """

    scenarios: tuple[Scenario, ...]
    controllers: tuple[ControllerEntry, ...]
    seeds: tuple[int, ...]
    plugins: tuple[str, ...] = ()
    scenario_labels: tuple[str, ...] = ()
    figures: str = "thesis"
    baseline: str = ""
    #: (scenario name, why) of the sweep's points not flown: beyond their vehicle's envelope
    outside_envelope: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
        object.__setattr__(self, "controllers", tuple(ControllerEntry.of(c) for c in self.controllers))
        object.__setattr__(self, "seeds", tuple(self.seeds))
        object.__setattr__(self, "plugins", tuple(self.plugins))
        if not self.scenario_labels:
            object.__setattr__(self, "scenario_labels", tuple(s.name for s in self.scenarios))
        if not self.scenarios:
            raise ConfigError("scenario", "expected at least one scenario")
        if not self.controllers:
            raise ConfigError("--controllers", "expected at least one controller")
        if not self.seeds:
            raise ConfigError("--seeds", "expected at least one seed")
        if len(self.scenario_labels) != len(self.scenarios):
            raise ValueError(f"expected one scenario label per scenario, got {len(self.scenario_labels)} for {len(self.scenarios)}")
        names = [s.name for s in self.scenarios]
        for n in names:
            if not SAFE_NAME.match(n) or n in (".", ".."):
                raise ConfigError("scenario", f"scenario name {n!r} cannot name a directory; expected letters, digits, '.', '_', '-', '+'")
            if names.count(n) > 1:
                raise ConfigError("scenario", f"two scenarios are named {n!r}; give each a distinct name")
        labels = [c.label for c in self.controllers]
        for c in labels:
            if not SAFE_NAME.match(c):
                raise ConfigError("--controllers", f"controller name {c!r} cannot name a directory")
            if labels.count(c) > 1:
                raise ConfigError("--controllers", f"controller {c!r} is listed twice")
        for s in self.seeds:
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ConfigError("--seeds", f"expected non-negative integers, got {s!r}")
        if len(set(self.seeds)) != len(self.seeds):
            raise ConfigError("--seeds", f"a seed is listed twice in {list(self.seeds)}")
        if self.figures not in FIGURE_SETS:
            raise ConfigError("--figures", f"expected one of {', '.join(FIGURE_SETS)}, got {self.figures!r}")
        if not self.baseline:
            object.__setattr__(self, "baseline", labels[0])
        elif self.baseline not in labels:
            raise ConfigError("--baseline", f"expected one of the campaign's controllers {labels}, got {self.baseline!r}")

    @property
    def labels(self) -> tuple[str, ...]:
        """The controllers' labels (the tables' controller columns)."""
        return tuple(c.label for c in self.controllers)

    def origin(self, s: Scenario) -> tuple[str, str]:
        """(scenario label, vehicle label) of one of the spec's scenarios: the table's columns."""
        return self.scenario_labels[self.scenarios.index(s)], vehicle_label(s)

    def jobs(self, root: Path, ship: bool = False) -> list[Job]:
        """Every run, cell by cell (scenario, seed), every controller within a cell."""
        root = Path(root).resolve()
        return [
            Job(s, c, seed, str(run_dir(root, s.name, c.label, seed=seed)), self.plugins, ship, self.figures)
            for s in self.scenarios
            for seed in self.seeds
            for c in self.controllers
        ]


def run_dir(root: Path, scenario: str, controller: str, *, seed: int) -> Path:
    """``<root>/runs/<scenario>/<controller label>/seed<N>``."""
    return Path(root) / RUNS_DIR / scenario / str(controller) / f"seed{seed}"


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0,1,2``, ``0-4`` (inclusive) or a mix such as ``0-2,7``; duplicates are an error."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if not m:
            raise ConfigError("--seeds", f"expected non-negative integers and ranges such as 0,1,2 or 0-4, got {text!r}")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise ConfigError("--seeds", f"expected a range low-high with low <= high, got {part!r}")
        if b - a >= MAX_SEED_RANGE:
            raise ConfigError("--seeds", f"range {part!r} is too long")
        out.extend(range(a, b + 1))
    if len(set(out)) != len(out):
        raise ConfigError("--seeds", f"a seed is listed twice in {text!r}")
    return tuple(out)


def parse_list(text: str, field: str, what: str) -> tuple[str, ...]:
    """A comma-separated list of names (``--controllers``, ``--vehicles``), none empty."""
    items = tuple(x.strip() for x in str(text).split(",") if x.strip())
    if not items:
        raise ConfigError(field, f"expected a comma-separated list of {what}, got {text!r}")
    return items


def vehicle_variants(s: Scenario, vehicles: Sequence[str] | None, label: str | None = None) -> list[tuple[Scenario, str]]:
    """``--vehicles A,B,...``: per vehicle, the scenario with that vehicle for every one of its
    vehicles, named ``<scenario>-<vehicle>`` (a file's stem for a user's file), with ``label``
    (default the scenario's own name) as its label; without vehicles, the scenario as it is.
    Each variant is its own identical-physics cell (the vehicle changes the physics).
    """
    label = s.name if label is None else label
    if vehicles is None:
        return [(s, label)]
    out = []
    for v in vehicles:
        spec = v if is_builtin(v) else str(resolve_path(v, "--vehicles"))
        vname = v if is_builtin(v) else Path(spec).stem
        variant = dataclasses.replace(s, name=f"{s.name}-{vname}",
                                      vehicles=tuple(dataclasses.replace(x, vehicle=spec) for x in s.vehicles))
        out.append((variant, label))
    return out


#: A scenario sweep: (the built-in it applies to, None for every one with the key; key; values).
ScenarioSweep = tuple[str | None, str, list[Any]]


def split_sweeps(sweeps: Sequence[str], scenarios: Sequence[str]) -> tuple[list[ScenarioSweep], list[str]]:
    """``--sweep`` items → (scenario sweeps, controller sweeps). ``KEY=V1,V2,...`` (no dot)
    sweeps a scenario parameter of every scenario of the campaign that has it;
    ``SCENARIO.KEY=...`` where SCENARIO is a built-in the campaign flies sweeps it there only;
    anything else (``CONTROLLER.KEY=...``) is a controller's sweep, left to
    :func:`mjquad.control.expand_sweep`.
    """
    bases = {p[0] for x in scenarios if (p := _builtin.split_scenario_spec(x)) is not None}
    out: list[ScenarioSweep] = []
    rest = []
    for text in sweeps:
        key, eq, val = text.partition("=")
        target, dot, k = key.strip().rpartition(".")
        if dot and target not in bases:
            rest.append(text)
            continue
        where = f"--sweep {key.strip()}"
        if not eq or not KEY_RE.match(k) or (dot and not NAME_RE.match(target)):
            raise ConfigError("--sweep", f"expected KEY=V1,V2,... (a scenario parameter, e.g. speed_mps=1,2,3), SCENARIO.KEY=... "
                                         f"or CONTROLLER.KEY=..., got {text!r}")
        vals = sweep_values(val, where)
        t = target or None
        if any(s == t and kk == k for s, kk, _ in out):
            raise ConfigError(where, "swept twice; give all its values in one --sweep")
        if not any(k in {p.name for p in _builtin.parameters(b)} for b in (bases if t is None else {t})):
            have = "; ".join(f"{b}: {', '.join(p.name for p in _builtin.parameters(b))}" for b in sorted(bases) if _builtin.parameters(b))
            raise ConfigError(where, f"no scenario of the campaign has the parameter {k!r} "
                                     f"({'parameters: ' + have if have else 'none of them takes parameters'}); "
                                     "a controller's parameter is swept as CONTROLLER.KEY=V1,V2,...")
        out.append((t, k, vals))
    return out, rest


def scenario_variants(text: str, sweeps: Sequence[ScenarioSweep]) -> list[tuple[Scenario, str]]:
    """The scenario ``text`` names (a built-in, a spec ``agile-circle[speed_mps=3]`` or a file),
    one variant per combination of the swept values of its parameters (the first sweep varying
    slowest), each with its label: the spec that loads it (``agile-circle[speed_mps=3]``), a
    file's scenario by its own name.
    """
    parsed = _builtin.split_scenario_spec(text)
    if parsed is None:
        s = _builtin.load_scenario(text)
        return [(s, s.name)]
    base, given = parsed
    names = {p.name for p in _builtin.parameters(base)}
    mine = [(k, vals) for t, k, vals in sweeps if (t is None or t == base) and k in names]
    out = []
    for combo in itertools.product(*[vals for _, vals in mine]) if mine else [()]:
        over = {**given, **dict(zip([k for k, _ in mine], combo))}
        where = f"--sweep {base}.{mine[0][0]}" if mine else "scenario"
        s = _builtin.load_scenario(_builtin.scenario_spec(base, over) if over else base, where=where)
        out.append((s, _builtin.scenario_spec(base, over)))
    return out
