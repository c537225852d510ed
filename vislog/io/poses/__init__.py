"""Pose and velocity tables: the estimates and the ground truth that ``vislog report`` compares.

- :mod:`vislog.io.poses.files`: estimate and truth poses read from tables (CSV, Parquet, JSON
  Lines), TUM files and MCAP logs; the report's per-frame tables and TUM files written.
- :mod:`vislog.io.poses.smoothed`: the per-frame ``raw_*`` columns of a ``--smooth`` table.
- :mod:`vislog.io.poses.uncertainty`: the 1σ (``*_std_*``) columns of an estimate table.
"""
