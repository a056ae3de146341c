"""Simulation harness, scenarios, reports and the command-line interface.

The closed loop is :mod:`sims.runner` (its record: :mod:`sims.log`); its
blocks are packages: :mod:`sims.plants` (the vehicles' dynamics),
:mod:`sims.environment` (wind, sensors), :mod:`sims.network` (what each
follower receives), :mod:`sims.evaluation` (metrics, verdict) and
:mod:`sims.output` (folders, files, figures, reports, the run log).
Scenarios are :mod:`sims.scenario` (random ones :mod:`sims.missions`);
studies of many runs are :mod:`sims.compare`, :mod:`sims.qpbench` and
:mod:`sims.campaign`; the ``formctl`` command is :mod:`sims.cli`.
"""
