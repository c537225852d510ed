"""Fixed frames of vislog (``docs/conventions.md``).

- ``w``: pad frame, NED: origin at the pad centre, x north/forward, y east/right, z down; the pad
  surface is ``z = 0`` and a level pad's normal is ``n_w = (0, 0, 1)`` (camera toward pad).
- ``b``: body frame, FRD (x forward, y right, z down).
- ``c``: camera optical frame (x right, y down, z along the optical axis).
- ``c0``: the camera frame where the stored reference image of the pad was taken.
"""

from __future__ import annotations

import numpy as np

#: Default camera mount: looking straight down, image top toward the nose:
#: ``x_c = y_b``, ``y_c = -x_b``, ``z_c = z_b``; columns are the camera axes in ``b``.
R_B_C_DOWN = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

#: The paper's own mount (camera frame = body frame).
R_B_C_PAPER = np.eye(3)

#: Normal of a level pad in ``w`` (NED), pointing from the camera toward the pad.
N_W_LEVEL = np.array([0.0, 0.0, 1.0])

#: ENU <-> NED (an involution): ``p_ned = R_NED_ENU @ p_enu``.
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

#: FLU <-> FRD body axes (an involution): ``q_frd = R_FRD_FLU @ q_flu``.
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])
