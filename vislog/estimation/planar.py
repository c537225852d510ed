"""Former name of :mod:`vislog.estimation.pipeline` (the per-log pipeline), kept for imports.

``vislog.estimation.planar`` was never the planar estimator (that is
:mod:`vislog.estimation.discrete` and :mod:`vislog.estimation.differential`); it is the per-log
pipeline, now :mod:`vislog.estimation.pipeline`. This module re-exports it unchanged.
"""

from vislog.estimation.pipeline import *  # noqa: F403
from vislog.estimation.pipeline import __all__  # noqa: F401
