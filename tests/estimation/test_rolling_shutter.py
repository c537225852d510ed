"""The rolling-shutter correction (vislog.estimation.rolling_shutter) on exact projections.

Truth: a camera 3 m over the pad passing at 5 m/s (and turning at 1 rad/s) with a 30 us line
delay; each pad point's observation is solved exactly for the row it is read at
(``v = proj_v(pose(v tau))``, a contraction iterated to 1e-12 px), and its image velocity is the
derivative there. The correction is first order: it must bring every point to its projection
at row 0's time up to the second-order term ``t_v^2 |d2u/dt2| / 2`` (computed per point, at most
a tenth of a pixel here), where the uncorrected points are off by pixels.
"""

from __future__ import annotations

import numpy as np

from vislog.estimation.rolling_shutter import rolling_shutter_corrected
from vislog.estimation.stacking import FrameStack
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import exp_so3

TAU = 30e-6
CAM = CameraModel.pinhole(500.0, 640, 480)


def _pose(t: float) -> tuple[np.ndarray, np.ndarray]:
    p = np.array([0.0, 5.0 * t, -3.0])
    R = R_B_C_DOWN @ exp_so3(np.array([0.0, 0.0, 1.0]) * t)  # yawing about the optical axis
    return p, R


def _project(X: np.ndarray, t: float) -> np.ndarray:
    p, R = _pose(t)
    Xc = R.T @ (X - p)
    return CAM.pixel_from_normalized(Xc[:2] / Xc[2])


def test_each_point_moves_to_its_projection_at_row_zeros_time() -> None:
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1.2, 1.2, 40), rng.uniform(-1.5, 1.5, 40), np.zeros(40)])
    obs, vel, truth, second = [], [], [], []
    for X in pts:
        uv = _project(X, 0.0)
        for _ in range(50):  # the row read at time v tau sees the pose at that time
            uv = _project(X, uv[1] * TAU)
        t_v, h = uv[1] * TAU, 1e-6
        obs.append(uv)
        vel.append((_project(X, t_v + h) - _project(X, t_v - h)) / (2 * h))
        truth.append(_project(X, 0.0))
        g = 1e-4
        acc = (_project(X, t_v + g) - 2 * _project(X, t_v) + _project(X, t_v - g)) / g**2
        second.append(0.5 * t_v**2 * np.linalg.norm(acc))
    uv_obs = np.array(obs)[None]
    stack = FrameStack(
        frame=np.array([0]), t_ns=np.array([0]), uv_px=uv_obs, ref_index=np.arange(40)[None],
        duv_pxps=np.array(vel)[None], mask=np.ones((1, 40), bool), duplicate=np.array([False]),
    )  # fmt: skip
    # what the tracker measures: the observed points' motion from frame to frame, stretched by
    # the readout for points that drift across rows
    measured = stack.duv_pxps * (1 + stack.duv_pxps[..., 1:2] * TAU)
    stack = FrameStack(
        **{**{f: getattr(stack, f) for f in stack.__dataclass_fields__}, "duv_pxps": measured}
    )
    before = np.linalg.norm(uv_obs[0] - np.array(truth), axis=1)
    out = rolling_shutter_corrected(stack, TAU)
    after = np.linalg.norm(out.uv_px[0] - np.array(truth), axis=1)
    assert before.max() > 5.0  # pixels off without the correction
    assert np.all(after <= 1.05 * np.array(second) + 1e-4)  # second order in the readout only
    # the stretch divided back, to second order: (dv tau)^2 ~ 6e-5 relative
    assert np.allclose(out.duv_pxps, np.array(vel)[None], rtol=0, atol=1e-4 * np.abs(vel).max())
    assert rolling_shutter_corrected(stack, 0.0) is stack
