"""The agile outputs of a campaign whose scenarios differ by a swept scenario parameter
(``--sweep speed_mps=1,2,3`` over ``agile-circle``, ``agile-lemniscate``): the tracking error
against the parameter, and the highest value each controller flies.

**Sweeps.** The scenarios made from one built-in (their label's name, :func:`parameter_sweeps`)
that fly the same vehicle and differ in one parameter form a sweep: its points are the
parameter's values, in increasing order.

**Tracking error.** Per run, ``tracking_rms_m`` of metrics.json (the RMS distance to the
reference after the settling time; the worst vehicle's where there are several); per point, its
mean over the seeds of the completed runs with the 95 % Student-t interval
(:func:`mjquad.campaign.stats.mean_interval`).

**The highest value flown** (:func:`highest_flown`): the largest swept value v such that at v
*and at every swept value below it* every seed of the controller succeeded
(:func:`mjquad.flight.metrics.success`: completed, no collision, tracked within the scenario's
tolerance after the settling time). Every seed, not a rate: with the campaign's n seeds all
succeeding, the Wilson score interval's lower bound of the success probability is n/(n + z²)
(57 % for 5 seeds, 43 % for 3; the table gives it), so the claim is "flew every seed", and how
strong that is shows in the bound. The values below are required too, so that a lucky pass above
a failure does not count: a controller that fails at 2 m/s and passes at 3 m/s is credited with
1 m/s, and its first failure (2 m/s) is given beside it.

Files: ``agile.csv`` (one row per sweep point and controller), ``agile.md`` (the same as
readable tables and the highest values), ``plots/error_vs_speed.png`` (:mod:`mjquad.campaign.plots`).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

from mjquad.campaign.aggregate import Aggregate, Row, metric_unit
from mjquad.campaign.document import Code, Column, Document, Paragraph, Section, Table, number_text, rate_text
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.stats import NO_INTERVAL, T_METHOD, Interval, mean_interval, wilson_interval
from mjquad.scenario import Scenario
from mjquad.scenario.builtin import parameters as scenario_parameters
from mjquad.scenario.builtin import scenario_spec, split_scenario_spec

__all__ = [
    "AGILE_METRIC",
    "SweepPoint",
    "ParameterSweep",
    "parameter_sweeps",
    "parameter_title",
    "PointResult",
    "point_results",
    "highest_flown",
    "agile_table",
    "highest_table",
    "agile_document",
]

#: The per-run metric the agile outputs are made of (metrics.json, per vehicle).
AGILE_METRIC = "tracking_rms_m"


@dataclasses.dataclass(frozen=True)
class SweepPoint:
    """One scenario of a sweep and its value of the swept parameter."""

    scenario: Scenario
    value: float


@dataclasses.dataclass(frozen=True)
class ParameterSweep:
    """Scenarios of one built-in (``label``: its spec without the swept key) and one vehicle
    that differ only in ``key``; ``points`` in increasing value.
    """

    label: str
    vehicle: str
    key: str
    points: tuple[SweepPoint, ...]


def parameter_sweeps(spec: CampaignSpec) -> list[ParameterSweep]:
    """The campaign's sweeps of a scenario parameter (empty when no two of its scenarios differ
    by one), in the order the scenarios come.
    """
    groups: dict[tuple[str, str], list[tuple[Scenario, dict[str, float]]]] = {}
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        parsed = split_scenario_spec(label)
        if parsed is None or not s.parameters:
            continue
        groups.setdefault((parsed[0], vehicle), []).append((s, dict(s.parameters)))
    out = []
    for (base, vehicle), members in groups.items():
        keys = list(members[0][1])
        ordered = {p.name for p in scenario_parameters(base) if p.ordered}
        for key in keys:
            if key not in ordered or len({p[key] for _, p in members}) < 2:
                continue  # an unordered parameter (a layout seed) is pooled instead: mjquad.campaign.cluttered
            by_rest: dict[tuple, list[tuple[Scenario, dict[str, float]]]] = {}
            for s, p in members:
                by_rest.setdefault(tuple((k, p[k]) for k in keys if k != key), []).append((s, p))
            for rest, ms in by_rest.items():
                values = [p[key] for _, p in ms]
                if len(set(values)) < 2 or len(set(values)) != len(values):
                    continue
                pts = tuple(sorted((SweepPoint(s, p[key]) for s, p in ms), key=lambda x: x.value))
                fixed = {k: v for k, v in rest if len({p[k] for _, p in members}) > 1}
                out.append(ParameterSweep(scenario_spec(base, fixed), vehicle, key, pts))
    return out


def parameter_title(key: str) -> str:
    """An axis title from a parameter's name and unit: ``speed_mps`` → ``speed [m/s]``."""
    unit = metric_unit(key)
    name = key.rsplit("_", 1)[0] if unit and "_" in key else key
    return f"{name.replace('_', ' ')} [{unit}]" if unit else key.replace("_", " ")


def _run_metric(values: dict[str, float]) -> float | None:
    """A completed run's :data:`AGILE_METRIC`: the worst vehicle's."""
    xs = [v for k, v in values.items() if k.rsplit(".", 1)[-1] == AGILE_METRIC and k.count(".") <= 1
          and not k.startswith("formation.")]
    return max(xs) if xs else None


@dataclasses.dataclass(frozen=True)
class PointResult:
    """One controller at one sweep point: the tracking error's mean and interval over the
    completed seeds (None when none completed with the metric), and the success count.
    """

    controller: str
    value: float
    rms: Interval | None
    n: int
    succeeded: int
    runs: int

    @property
    def all_succeeded(self) -> bool:
        return self.runs > 0 and self.succeeded == self.runs


def point_results(sweep: ParameterSweep, rows: Sequence[Row], agg: Aggregate) -> dict[str, list[PointResult]]:
    """Per controller (spec order), its :class:`PointResult` at each point of ``sweep``."""
    out: dict[str, list[PointResult]] = {}
    controllers = list(dict.fromkeys(c.controller for c in agg.cells))
    for c in controllers:
        res = []
        for p in sweep.points:
            xs = [x for r in rows if r.scenario == p.scenario.name and r.controller == c and (x := _run_metric(r.values)) is not None]
            cell = agg.cell(p.scenario.name, c)
            res.append(PointResult(c, p.value, mean_interval(xs) if xs else None, len(xs), cell.succeeded, cell.runs))
        out[c] = res
    return out


def highest_flown(results: Sequence[PointResult]) -> tuple[PointResult | None, PointResult | None]:
    """(the highest point flown: every seed succeeded there and at every lower point, None when
    not even the lowest; the first point at which some seed failed, None when none did).
    """
    best = None
    for r in results:
        if not r.all_succeeded:
            return best, r
        best = r
    return best, None


def _ci_cells(iv: Interval | None) -> tuple:
    if iv is None:
        return (None, None, None, None)
    return (iv.estimate, iv.low, iv.high, iv.method)


def agile_table(sweeps: Sequence[ParameterSweep], rows: Sequence[Row], agg: Aggregate) -> Table:
    """agile.csv: per sweep, controller and point, the tracking error's mean and 95 % interval
    and the success count with its Wilson interval.
    """
    cols = (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("controller", "controller", kind="code"), Column("parameter", "parameter"), Column("value", "value", kind="num"),
            Column("n", "n", kind="int"), Column(f"{AGILE_METRIC}_mean", "tracking RMS", "m", kind="num"),
            Column("ci_low", "CI low", "m", kind="num"), Column("ci_high", "CI high", "m", kind="num"), Column("ci_method", "CI method"),
            Column("succeeded", "succeeded", kind="int"), Column("runs", "runs", kind="int"),
            Column("success_ci_low", "success CI low", kind="num"), Column("success_ci_high", "success CI high", kind="num"))
    body = []
    for sw in sweeps:
        for c, res in point_results(sw, rows, agg).items():
            for r in res:
                w = wilson_interval(r.succeeded, r.runs)
                body.append((sw.label, sw.vehicle, c, sw.key, r.value, r.n, *_ci_cells(r.rms), r.succeeded, r.runs, w.low, w.high))
    return Table(cols, tuple(body))


def highest_table(sweeps: Sequence[ParameterSweep], rows: Sequence[Row], agg: Aggregate) -> Table:
    """Per sweep and controller: the highest value flown (:func:`highest_flown`), the Wilson
    lower bound of the success probability there, and the first value at which a seed failed.
    """
    cols = (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("controller", "controller", kind="code"), Column("parameter", "parameter"),
            Column("highest", "highest value flown (every seed, and every lower value)", kind="num"),
            Column("wilson_low", "its success rate, 95 % Wilson CI", "%", kind="text"),
            Column("first_failure", "first value with a failed seed", kind="num"))
    body = []
    for sw in sweeps:
        for c, res in point_results(sw, rows, agg).items():
            best, fail = highest_flown(res)
            body.append((sw.label, sw.vehicle, c, sw.key, best.value if best else None,
                         rate_text(best.succeeded, best.runs) if best else None, fail.value if fail else None))
    return Table(cols, tuple(body))


def _point_text(r: PointResult) -> str:
    if r.rms is None:
        return f"— ({r.succeeded}/{r.runs})"
    iv = r.rms
    ci = f" [{number_text(iv.low)}, {number_text(iv.high)}]" if iv.low is not None and not iv.zero_width else ""
    return f"{number_text(iv.estimate)}{ci} ({r.succeeded}/{r.runs})"


def agile_document(sweeps: Sequence[ParameterSweep], rows: Sequence[Row], agg: Aggregate, *,
                   outside: Sequence[tuple[str, str]] = ()) -> Document:
    """agile.md: per sweep, the tracking error per value and controller, then the highest
    values flown, and the points not flown because they are beyond their vehicle's envelope
    (``outside``: (scenario name, why), :attr:`~mjquad.campaign.spec.CampaignSpec.outside_envelope`).
    """
    sections = []
    for sw in sweeps:
        res = point_results(sw, rows, agg)
        cols = (Column("value", parameter_title(sw.key), kind="num"),) + tuple(Column(c, c) for c in res)
        body = tuple((p.value, *(_point_text(res[c][i]) for c in res)) for i, p in enumerate(sw.points))
        tol = {p.scenario.reach_tolerance_m for p in sw.points}
        note: Paragraph = ("Tracking tolerance: ", ", ".join(f"{t:g} m" for t in sorted(tol)), ".")
        sections.append(Section((Code(sw.label), ", vehicle ", Code(sw.vehicle), f": {AGILE_METRIC} [m] against {sw.key}"),
                                (note,), (Table(cols, body),)))
    sections.append(Section(("Highest value flown",), ((
        "The largest swept value at which every seed succeeded, and every seed at every lower swept value too (— when not "
        "even the lowest); beside it the success rate there with its 95 % Wilson score interval (all seeds succeeded: the "
        "lower bound is n/(n + z²), how strong the claim is), and the first swept value at which some seed failed "
        "(— when none did).",),), (highest_table(sweeps, rows, agg),)))
    if outside:
        sections.append(Section(("Not flown: beyond the vehicle's envelope",), tuple(
            (Code(name), ": ", why) for name, why in outside), ()))
    intro: tuple[Paragraph, ...] = ((
        f"Per run, {AGILE_METRIC} of metrics.json: the RMS distance to the reference after the settling time [m] (the "
        f"worst vehicle's). Per value: the mean over the seeds of the completed runs, in brackets its {T_METHOD} (no "
        f"interval for one run: {NO_INTERVAL}), and (succeeded/seeds). A run succeeds when it completed, collided with "
        "nothing and tracked within the scenario's tolerance after the settling time.",),)
    return Document("Tracking error against the swept scenario parameter", intro, tuple(sections))
