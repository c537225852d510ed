"""Feature-track logs, read and written: vislog's MCAP logs and long-format tracks CSV.

- :mod:`vislog.io.logs.read`: :func:`~vislog.io.logs.read.read_input`, a log in either format.
- :mod:`vislog.io.logs.mcap`: MCAP logs (lenient reading, writing, the ``vislog info`` summary;
  the channel schemas in :mod:`vislog.io.logs.mcap.schemas`).
- :mod:`vislog.io.logs.tracks_csv`: feature tracks as long-format CSV (read and written).
"""
