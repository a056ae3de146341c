"""The output block: what a run leaves behind, and where.

* :mod:`~sims.output.outdir`: output folders that never lose a run
  (:class:`~sims.output.outdir.OutputFolder`: checked first, written aside,
  renamed into place);
* :mod:`~sims.output.outputs`: a run's files (``metrics.json``,
  ``timeseries.csv``, ``summary.md``, the figures);
* :mod:`~sims.output.figures`: the figures of a run (Matplotlib, no pyplot);
* :mod:`~sims.output.report`: the report renderer (one document, Markdown and
  HTML), shared by the run summary, the comparison, the benchmark and the
  campaign;
* :mod:`~sims.output.runlog`: the run log (``run.log``) and the console.
"""
