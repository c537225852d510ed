"""File formats of vislog, one folder per kind of input, and the writers of its products.

The boundary, shared by every reader and writer (import the submodules directly; this package
imports nothing heavy):

- :mod:`vislog.io.inputs`: what kind an input is (sniffed), and opening it (path, ``-``, pipe).
- :mod:`vislog.io.atomic`: the one atomic writer of output files, ``-`` for stdout.
- :mod:`vislog.io.tables`: CSV / Parquet / JSON Lines column tables (pyarrow), read and written.

What is read, by kind:

- :mod:`vislog.io.logs`: feature-track logs, vislog's MCAP (:mod:`vislog.io.logs.mcap`) and
  tracks CSV (:mod:`vislog.io.logs.tracks_csv`), read by :func:`vislog.io.logs.read.read_input`;
  both are written too (``vislog export``, ``simulate``, ``track``).
- :mod:`vislog.io.recording`: flight recordings with camera images (ROS 1 bags, rosbag2, Foxglove
  MCAP), their image messages (:mod:`vislog.io.recording.images`), and photos and image
  sequences (:mod:`vislog.io.recording.image_sequence`: EuRoC, TUM, globs); read only.
- :mod:`vislog.io.config`: the camera calibration and the pad reference (YAML), read and written.
- :mod:`vislog.io.poses`: estimate and truth pose tables and TUM files, read and written.

What is only written:

- :mod:`vislog.io.outputs`: a simulated landing's files and its rendered video (with the camera
  effects of :mod:`vislog.io.outputs.degradations`), a ROS 2 bag of estimates.

Old paths kept as aliases: ``vislog.io.mcap_log`` (:mod:`vislog.io.logs.mcap`) and
``vislog.io.trajectory`` (:mod:`vislog.io.poses.files`). The formats are documented in
``docs/log-format.md``, the folders in ``docs/architecture.md``.
"""
