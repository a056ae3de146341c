"""Campaigns: a study of many runs (a grid x random samples x seeds) on Dask, resumable.

``formctl campaign FILE --out DIR [--workers N | --scheduler ADDR]`` reads a
campaign file (``docs/campaign.md``), resolves every run (the base scenario
with the grid's, the samples' and the seed's values; each run named by a hash
of its resolved scenario and the code version), flies the runs not yet
finished on a local process cluster or an existing ``dask.distributed`` one,
and writes ``results.parquet``, ``results.csv`` (one row per run) and
``report.md`` / ``report.html``.

One module per job:

* :mod:`~sims.campaign.spec`: the campaign file (:func:`load_campaign`);
* :mod:`~sims.campaign.runs`: the resolved runs and their ids (:func:`resolve`);
* :mod:`~sims.campaign.version`: the code version in the ids;
* :mod:`~sims.campaign.task`: one run on a worker (:func:`fly`);
* :mod:`~sims.campaign.execute`: Dask (:class:`Engine`, :func:`~sims.campaign.execute.execute`);
* :mod:`~sims.campaign.results`: stored runs and the result tables;
* :mod:`~sims.campaign.report`: the report;
* :mod:`~sims.campaign.run`: all of it (:func:`run_campaign`).

Dask and pyarrow are imported only when a campaign runs (``pip install
'formctl[campaign]'``); ``import sims`` does not need them.

Examples
--------
>>> spec = CampaignSpec.from_dict(
...     {"scenario": "hover", "seeds": [0, 1], "grid": {"network.loss": [0.0, 0.2]}}
... )
>>> spec.n_runs, spec.axes
(4, ('network.loss',))
>>> [(r.params, r.seed) for r in resolve(spec).runs][:2]
[({'network.loss': 0.0}, 0), ({'network.loss': 0.0}, 1)]
"""

# Not the function execute: sims.campaign.execute stays the module.
from .execute import Engine, MissingDependencyError, SchedulerError
from .run import CampaignOutcome, run_campaign
from .runs import Resolved, Run, resolve, run_id
from .spec import DISTRIBUTIONS, CampaignError, CampaignSpec, Distribution, load_campaign
from .task import RunTask, fly
from .version import code_version

__all__ = [
    "DISTRIBUTIONS",
    "CampaignError",
    "CampaignOutcome",
    "CampaignSpec",
    "Distribution",
    "Engine",
    "MissingDependencyError",
    "Resolved",
    "Run",
    "RunTask",
    "SchedulerError",
    "code_version",
    "fly",
    "load_campaign",
    "resolve",
    "run_campaign",
    "run_id",
]
