"""Campaigns: controllers × scenarios × seeds on identical physics (``mjquad compare``).

**Identical physics.** Every run of a cell (one scenario, one seed) is built from the same
:class:`~mjquad.scenario.Scenario` object, so every controller of the cell flies the same
compiled model (``scene.xml``), from the same initial state, against the same reference
schedule, through the same disturbance realisation (drawn from the seed inside the
:class:`~mjquad.simulation.simulator.Simulator`, independently of the controller). After the runs, the campaign
checks this from the saved run directories (:mod:`mjquad.campaign.physics`) and states the
result in ``table.md``.

**Directory layout** (``--out DIR``)::

    DIR/campaign.json                             what was asked (scenarios as data, controllers, seeds, figures)
    DIR/runs/<scenario>/<controller>/seed<N>/     one run directory each, as `mjquad run` writes it (no video)
    DIR/table.csv, table.md                       every metric per scenario × vehicle × controller: mean, 95 % CI, std, success rate
                                                  (Wilson CI), the paired difference from the baseline
    DIR/runs.csv                                  one row per run: exit status, success, message
    DIR/timing.csv, timing.md                     wall-clock numbers (solve-time percentiles, run time, throughput)
    DIR/plots/<scenario>_xy.png, _error.png       all controllers overlaid
    DIR/agile.csv, agile.md, plots/error_vs_speed.png   a sweep of a scenario parameter: tracking error against it
    DIR/cluttered.csv, cluttered.md                     variants by a layout seed: each controller pooled over them
    DIR/video/<scenario>_seed<N>.mp4              the controllers side by side, tiled in one frame
    DIR/report.html                               all of it in one self-contained page

Every file the campaign writes goes to a temporary name first and is renamed into place
(:mod:`mjquad.files`), so an interrupt or a full disk leaves the old file or the new one, never
half of one; what a killed earlier process left is removed by the next campaign in the
directory.

The modules, one job each:

- :mod:`~mjquad.campaign.spec`: what is flown (:class:`CampaignSpec`, :class:`Job`, seeds, ``--vehicles``);
- :mod:`~mjquad.campaign.worker`: one run in a worker process; :mod:`~mjquad.campaign.executors`: the
  local process pool and Ray;
- :mod:`~mjquad.campaign.rundir`: run bookkeeping and the resume rule (:func:`run_state`);
- :mod:`~mjquad.campaign.aggregate`: one row per run, success, statistics over seeds, paired differences;
- :mod:`~mjquad.campaign.stats`: the confidence intervals (Student t, Wilson) and paired differences;
- :mod:`~mjquad.campaign.document`: tables and documents as data, rendered to CSV and Markdown;
- :mod:`~mjquad.campaign.tables`, :mod:`~mjquad.campaign.timing_tables`, :mod:`~mjquad.campaign.headline`:
  the results, wall-clock and headline tables built from the runs;
- :mod:`~mjquad.campaign.agile`: a sweep of a scenario parameter: the tracking error against it, the
  highest value each controller flies; :mod:`~mjquad.campaign.cluttered`: variants by a layout seed
  (the forest), each controller's success, time to goal, clearance and compute pooled over them;
- :mod:`~mjquad.campaign.physics`: the identical-physics check; :mod:`~mjquad.campaign.plots`,
  :mod:`~mjquad.campaign.video`, :mod:`~mjquad.campaign.report` (HTML, from a jinja2 template);
- :mod:`~mjquad.campaign.runner`: :func:`run_campaign`; :mod:`~mjquad.campaign.command`: ``mjquad compare``
  from plain options.
"""

from mjquad.campaign.command import CompareOptions, compare
from mjquad.campaign.report import rebuild_report
from mjquad.campaign.rundir import is_finished, run_state
from mjquad.campaign.runner import CampaignResult, run_campaign
from mjquad.campaign.spec import (
    CampaignSpec,
    ControllerEntry,
    Job,
    parse_seeds,
    run_dir,
)

__all__ = [
    "CampaignResult",
    "CampaignSpec",
    "CompareOptions",
    "ControllerEntry",
    "Job",
    "compare",
    "is_finished",
    "parse_seeds",
    "rebuild_report",
    "run_campaign",
    "run_dir",
    "run_state",
]
