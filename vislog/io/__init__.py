"""File formats of vislog: MCAP logs, CSV tracks, calibration and reference files, tables.

Submodules (import them directly; this package imports nothing heavy):

- :mod:`vislog.io.inputs`: the one input boundary (what an input is, opening it, reading it).
- :mod:`vislog.io.atomic`: the one atomic writer of output files, ``-`` for stdout.
- :mod:`vislog.io.tables`: CSV / Parquet / JSON Lines column tables (pyarrow).
- :mod:`vislog.io.tracks_csv`: feature tracks in long-format CSV.
- :mod:`vislog.io.calibration`: ROS, OpenCV, Kalibr and Foxglove camera calibrations.
- :mod:`vislog.io.reference`: the reference-image description (``reference.yaml``).
- :mod:`vislog.io.mcap`: MCAP logs (write, lenient read, summary); ``vislog.io.mcap_log`` is
  its old name.
- :mod:`vislog.io.schemas`: topic names and JSON schemas of the MCAP layout.
- :mod:`vislog.io.pose_files`: estimate and truth poses in tables, TUM and MCAP files
  (``vislog.io.trajectory`` is its old name).
- :mod:`vislog.io.sim_outputs`: the simulator's output files.

The formats are documented in ``docs/log-format.md``.
"""
