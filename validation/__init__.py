"""Validation campaigns: rodsim against the stiff-filament theory, case by case.

* :mod:`validation.campaign` - campaign TOML files (``validation/campaigns/``) -> cases;
* :mod:`validation.store` - per-case atomic JSON records keyed by inputs + code version;
* :mod:`validation.worker` - one case (simulation + theory) in a worker process;
* :mod:`validation.runner` - parallel execution (process pool or Dask), resume;
* :mod:`validation.analysis` - relative errors, alpha*, slopes, breakdown points;
* :mod:`validation.report` - cases.csv, plots, report.md;
* :mod:`validation.cli` - the ``campaign`` subcommand (``cli_register``, ``cmd_campaign``).
"""

__all__ = ["campaign", "store", "worker", "runner", "analysis", "report", "cli"]
