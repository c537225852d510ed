"""What the embedded campaign cluster's fork server loads before it forks the workers.

:func:`vislog.campaign.engine.connect` starts multiprocessing's fork server with this module
(:data:`vislog.campaign.engine.WORKER_PRELOAD`): importing it imports what a chunk job
(:func:`vislog.campaign.chunks.run_chunk`) imports, the simulator, the one-frame estimator,
OpenCV's camera source, numba, and loads the compiled RK4's machine code
(:func:`vislog.sim._rk4_compiled.load_cached`). The workers are forked from that process, so
each starts with them loaded instead of loading them itself (about 0.8 s of CPU a worker).
Importing this module anywhere else only costs that time once.
"""

from __future__ import annotations

import vislog.campaign.chunks
import vislog.campaign.jobs
import vislog.sim.ensemble
import vislog.sim.flight_stats
import vislog.sim.landing
import vislog.sim.overrides
import vislog.video.sim_camera
from vislog.sim import _rk4_compiled

__all__: list[str] = []

_rk4_compiled.load_cached()
del vislog
