"""Pure vision in the loop (the paper's Fig. 4): every state component from the camera.

:class:`VisionObserver` takes the pose from the discrete (reference homography) estimate and the
body velocities from the differential estimate, both by the one-frame path
:func:`vislog.estimation.estimate_frame` at every camera frame (what ``estimate_tracks`` gives
for the frame, to rounding: ``tests/sim/test_observer_one_frame.py``);
``v_w = R_w_b v_b``. Frames with too few features or an unusable estimate return ``None`` (the
closed loop keeps its last estimate).
"""

from __future__ import annotations

import numpy as np

from vislog.sim.observers.base import StateEstimate, VisionObserverBase, frame_usable
from vislog.sim.state import RigidBodyState


class VisionObserver(VisionObserverBase):
    """Pure vision in the loop (the paper's Fig. 4): every state component from the camera."""

    name = "vision"

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Simulate one frame and return the vision estimate (``None`` if unusable)."""
        m = self.camera_sim.measure(t_ns, truth)
        self.frames.append(m)
        res = self._planar(m)
        self.results.append(res)
        if not all(frame_usable(res)):
            return None
        R_w_b = np.asarray(res.R_w_b[0])
        return self._record(
            StateEstimate(
                t_ns=int(t_ns),
                p_w_b=np.asarray(res.p_w_b[0], dtype=np.float64),
                v_w=R_w_b @ np.asarray(res.v_b[0]),
                R_w_b=R_w_b,
                omega_b=np.asarray(res.omega_b[0], dtype=np.float64),
            )
        )
