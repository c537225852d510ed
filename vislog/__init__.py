"""vislog: vision-guided landing research tools (Shakernia, Ma, Koo, Sastry, CDC 1999).

The package is layered:

- ``vislog.geometry``, ``vislog.estimation``, ``vislog.sim``, ``vislog.evaluation``: the pure
  numpy core. They import neither cv2, mcap, pandas, matplotlib nor typer, so they load in
  milliseconds and are usable as a library.
- ``vislog.io``, ``vislog.viz``, ``vislog.video``: file formats, plots and video at the edges.
- ``vislog.cli``: the thin typer layer of the ``vislog`` command.

Conventions (frames, units, rotation order, time base) are in ``docs/conventions.md``.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
