"""Parameter uncertainty and global sensitivity over the cohort, on Dask (docs/uncertainty.md):
``inputs`` (the declared distributions), ``sampling`` (the seeded draws), ``model`` (a draw
through the full analysis), ``execute`` (Dask batches, checkpoints, progress), ``sensitivity``
(SALib: Morris, Sobol), ``tables`` (summaries, the re-fitted regressions, the findings),
``run`` (the whole run). The command ``trunkstab uncertainty`` is ``pipeline/cli/uncertainty.py``,
the DVC stage ``stages/uncertainty.py``."""
