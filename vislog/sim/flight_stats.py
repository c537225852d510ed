"""Statistics of a finished closed-loop flight: estimate errors and the ``summary.json`` content.

All functions read a :class:`~vislog.sim.closed_loop.SimResult` (the recorded truth and the
estimate the controller used, camera rate) and, where they compare an observer's own outputs,
the :class:`~vislog.sim.observers.VisionSetup` that made the observer. Errors are RMS and max
over the rows with a finite estimate; positions in the pad frame ``w`` (m), velocities in ``w``
(m/s), attitude as the geodesic angle (deg), body rates (rad/s).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.sim.attitude_design import attitude_design
from vislog.sim.camera_sim import CameraSim, FrameMeasurement
from vislog.sim.closed_loop import SimResult
from vislog.sim.observers import VisionSetup
from vislog.sim.observers.base import StateEstimate
from vislog.sim.scenario import CONDITION_KEYS, Scenario
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]


def shadow_frames(camera_sim: CameraSim, result: SimResult) -> list[FrameMeasurement]:
    """Camera frames along a finished run's recorded truth (for observers without a camera).

    The samples of ``result`` are at the camera
    rate, so these are the frames a camera would have seen, though not used in the loop.
    """
    frames = []
    for i in range(len(result.t_ns)):
        truth = RigidBodyState(
            p_w_b=result.p_w_b[i],
            v_w=result.v_w[i],
            R_w_b=result.R_w_b[i],
            omega_b=result.omega_b[i],
        )
        frames.append(camera_sim.measure(int(result.t_ns[i]), truth))
    return frames


_NAN_ERRORS: dict[str, float | int] = {
    "n": 0,
    "position_rms_m": float("nan"),
    "position_max_m": float("nan"),
    "velocity_rms_mps": float("nan"),
    "attitude_rms_deg": float("nan"),
    "omega_rms_radps": float("nan"),
}


def error_stats(
    est: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    truth: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> dict[str, float | int]:
    """RMS and max errors of ``(p_w_b (N,3), v_w (N,3), R_w_b (N,3,3), omega_b (N,3))`` stacks.

    Rows with a non-finite estimate are skipped. Keys: ``n``, ``position_rms_m``,
    ``position_max_m``, ``velocity_rms_mps`` (in ``w``), ``attitude_rms_deg`` (geodesic angle),
    ``omega_rms_radps``; NaN when ``n = 0``.
    """
    p, v, R, w = (np.asarray(a, dtype=np.float64) for a in est)
    pt, vt, Rt, wt = (np.asarray(a, dtype=np.float64) for a in truth)
    ok = (
        np.all(np.isfinite(p), axis=-1)
        & np.all(np.isfinite(v), axis=-1)
        & np.all(np.isfinite(R), axis=(-1, -2))
        & np.all(np.isfinite(w), axis=-1)
    )
    n = int(np.count_nonzero(ok))
    if n == 0:
        return dict(_NAN_ERRORS)
    ep = np.linalg.norm(p[ok] - pt[ok], axis=1)
    ev = np.linalg.norm(v[ok] - vt[ok], axis=1)
    dR = np.einsum("nji,njk->nik", Rt[ok], R[ok])
    cos = np.clip((np.trace(dR, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    ea = np.degrees(np.arccos(cos))
    ew = np.linalg.norm(w[ok] - wt[ok], axis=1)

    def rms(e: FloatArray) -> float:
        return float(np.sqrt(np.mean(e * e)))

    return {
        "n": n,
        "position_rms_m": rms(ep),
        "position_max_m": float(np.max(ep)),
        "velocity_rms_mps": rms(ev),
        "attitude_rms_deg": rms(ea),
        "omega_rms_radps": rms(ew),
    }


def estimate_errors(result: SimResult, outputs: list[StateEstimate]) -> dict[str, float | int]:
    """Errors of an observer's valid outputs against the recorded truth at the same ``t_ns``.

    ``result`` is a :class:`~vislog.sim.closed_loop.SimResult`; observer and recorder share the
    camera-rate grid, and outputs at other times are skipped. See :func:`error_stats`.
    """
    t_rec = np.asarray(result.t_ns, dtype=np.int64)
    valid = [o for o in outputs if o.valid]
    if not valid or t_rec.size == 0:
        return dict(_NAN_ERRORS)
    t_out = np.array([o.t_ns for o in valid], dtype=np.int64)
    idx = np.clip(np.searchsorted(t_rec, t_out), 0, t_rec.size - 1)
    match = t_rec[idx] == t_out
    sel = [o for o, m in zip(valid, match, strict=True) if m]
    if not sel:
        return dict(_NAN_ERRORS)
    j = idx[match]
    est = (
        np.array([o.p_w_b for o in sel]),
        np.array([o.v_w for o in sel]),
        np.array([o.R_w_b for o in sel]),
        np.array([o.omega_b for o in sel]),
    )
    return error_stats(est, (result.p_w_b[j], result.v_w[j], result.R_w_b[j], result.omega_b[j]))


def used_estimate_errors(result: SimResult) -> dict[str, float | int]:
    """Errors of the estimate the controller used (``SimResult.est_*``, predicted to the tick)."""
    return error_stats(
        (result.est_p_w_b, result.est_v_w, result.est_R_w_b, result.est_omega_b),
        (result.p_w_b, result.v_w, result.R_w_b, result.omega_b),
    )


def flight_summary(
    result: SimResult, setup: VisionSetup, *, kind: str, seed: int
) -> dict[str, Any]:
    """The ``summary.json`` content of a run: touchdown, outcome, estimate errors, settings.

    ``estimate_error`` compares the observer's own outputs with the truth at the same instants
    (for ``truth``: the estimates the controller used); ``estimate_error_in_loop`` compares the
    estimate the controller actually used at each recorded instant (the last output, predicted
    to the control tick).
    """
    td = result.touchdown
    touchdown = None
    if td is not None:
        touchdown = {
            "time_s": float(td.time_s),
            "position_m": [float(v) for v in td.position_m],
            "vertical_speed_mps": float(td.vertical_speed_mps),
            "tilt_deg": float(td.tilt_deg),
            "horizontal_error_m": float(td.horizontal_error_m),
            "success": bool(td.success),
            "reason": str(td.reason),
        }
    in_loop = used_estimate_errors(result)
    own = in_loop if setup.vision is None else estimate_errors(result, setup.vision.outputs)
    cfg = setup.camera_config
    sc = result.scenario
    return {
        "touchdown": touchdown,
        "outcome": str(result.outcome),
        "success": bool(result.success),
        "observer": kind,
        "estimate_error": own,
        "estimate_error_in_loop": in_loop,
        "n_frames": len(result.t_ns),
        "n_observations": int(result.n_observations),
        "n_dropouts": int(result.n_dropouts),
        "simulation": {
            "observer": kind,
            "vision": str(sc.vision),
            "seed": int(seed),
            "noise_px": float(cfg.noise_px),
            "flow_noise_pxps": float(cfg.flow_sigma_pxps),
            "feature_dropout_prob": float(cfg.dropout_prob),
            "frame_dropout_prob": float(cfg.frame_dropout_prob),
            "camera_hz": float(cfg.rate_hz),
            "camera_f_px": float(cfg.camera.fx),
            "image_size_px": [int(cfg.camera.width), int(cfg.camera.height)],
            "pad_features": int(setup.pad.n_features),
            "duration_s": float(sc.duration_s),
            "start_offset_m": [float(v) for v in sc.start_offset_m],
            "p_d_m": [float(v) for v in sc.p_d_m],
            "psi0_rad": float(sc.psi0_rad),
            **flight_conditions(sc),
            "attitude_design": attitude_design(sc, setup.observer).as_dict(),
        },
    }


def flight_conditions(sc: Scenario) -> dict[str, Any]:
    """The scenario's flight-condition keys (``docs/simulation.md`` §9) for ``summary.json``."""
    out: dict[str, Any] = {}
    for key in CONDITION_KEYS:
        v = getattr(sc, key)
        out[key] = v if isinstance(v, bool | str) else float(v)
    return out
