"""The evaluation block: what a run's log says about it, and whether it was a good run.

* :mod:`~sims.evaluation.metrics`: every number of a run
  (:func:`~sims.evaluation.metrics.compute_metrics`, ``metrics.json``);
* :mod:`~sims.evaluation.verdict`: the limits a run must hold, the ones it
  broke, and the exit code of the command line's contract;
* :mod:`~sims.evaluation.paper_check`: the paper's reproducible numbers,
  recomputed (``formctl check``).
"""
