"""Stage 8: sweeps, Monte Carlo and tuning of one spec on Dask distributed (``taskdsl sweep``, ``taskdsl tune``).

One compiled controller serves every run that changes only runtime parameters (set by their
manifest names) and scene values; keys that change the generated code compile once per
variant. :mod:`~taskdsl.sweep.plan` fixes the runs, :mod:`~taskdsl.sweep.worker` runs one,
:mod:`~taskdsl.sweep.execute` runs them serially or on Dask, :mod:`~taskdsl.sweep.results`
writes the journal and tables, :mod:`~taskdsl.sweep.metrics` is the adapter to compare's
measures, :mod:`~taskdsl.sweep.tune` the Optuna study.
"""
