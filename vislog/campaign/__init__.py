"""Campaigns: many closed-loop landings (seeds x conditions) and many logs, on Dask.

Pure layer: :mod:`.grid` (conditions, runs, parameter hashes, chunks), :mod:`.stats` (Wilson
intervals, per-condition summaries), :mod:`.jobs` (the work unit: a chunk of runs), :mod:`.store`
(per-chunk result files, resume, ``runs.csv``/``summary.csv``). Only :mod:`.engine` imports
``dask.distributed``, and only when a campaign or batch starts.
"""
