"""Sweeps and Monte Carlo on Dask distributed: many runs of a scenario across model error, disturbances, gains,
seeds; one row per run in ``results.parquet``, a summary and figures.

* ``spec``: the sweep file, its validation, the points and the fully resolved runs (``run_id``);
* ``execute``: the task a worker runs, the Dask cluster, writing rows as runs finish, ``run_sweep``;
* ``results``: the table (columns, atomic rewrites, reading it back for ``--resume``);
* ``report``: ``summary.md`` and the figures (heatmaps, survival map, box plots);
* ``command``: ``mobman sweep``; ``bench``: ``mobman bench --sweep``.

(``execute``, ``results`` and ``report`` import Dask, pyarrow and matplotlib; nothing here does, so that the
``mobman`` command starts fast.)
"""

from mobman_mj.sweep.spec import PLANTS, Run, Sweep, load, resolve, shipped

__all__ = ["PLANTS", "Run", "Sweep", "load", "resolve", "shipped"]
