"""Accuracy of ``vislog estimate BAG`` on the benchmark's recording, against its truth.

Used by ``python benchmarks/bench_recording.py --frames 3000 --accuracy [--before DIR]``. The
recording is rendered from known poses (``bench_recording._poses``: camera ``p_w_c``, ``R_w_c``
in the pad frame, NED), so

- the **tracking error** of each observation is its distance (px) to the true projection of its
  reference feature: the feature's reference pixel back-projected from the reference camera
  (``Reference.p_w_c0``, ``R_w_c0``) onto the pad plane ``z = 0``, projected with the frame's true
  pose (:func:`vislog.sim.camera_sim.project_points`);
- the **pose error** of each frame is ``|p_w_b - p_w_c|`` (m; the body is at the camera) and the
  angle (deg) between ``R_w_b`` and the true ``R_w_c R_B_C^T``; the velocity error is against
  the finite difference of the true positions (body frame).

Each package (this checkout's ``vislog``, and that of ``--before DIR``) runs in a fresh interpreter
(``PYTHONPATH``) with the same code: :func:`vislog.video.pipeline.track_frames` over
:class:`~vislog.video.recording_frames.RecordingFrames`, then
:func:`vislog.estimation.pipeline.estimate_tracks`, i.e. the tracks and poses of ``vislog estimate
BAG``. The tracker is deterministic, so a rerun gives the same numbers; the spread quoted is that
over the recording's ten consecutive segments (the per-segment medians), against which a change
between the two packages is judged.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np


def measure(bag: Path, reference: Path, frames: int, segments: int = 10) -> dict:
    """Track and estimate the bag in this process; errors against the truth (module docstring)."""
    from _track_truth import track_errors_px
    from bench_recording import _poses

    from vislog.estimation.pipeline import estimate_tracks
    from vislog.geometry.frames import R_B_C_DOWN
    from vislog.geometry.so3 import angle_between_rotations
    from vislog.io.config.reference import load_reference
    from vislog.io.recording import open_recording, require_camera
    from vislog.video.pipeline import track_frames
    from vislog.video.recording_frames import RecordingFrames

    with open_recording(bag) as rec:
        cam = require_camera(rec)
        res = track_frames(RecordingFrames(rec), cam, load_reference(reference),
                           reference_where=str(reference))  # fmt: skip
    est = estimate_tracks(res.tracks, cam, res.reference)
    p_w_c, R_w_c = _poses(frames)
    tr = res.tracks
    err = track_errors_px(tr, res.reference, cam, p_w_c, R_w_c)
    fr = tr.frame[tr.feature_id >= 0]
    ok = est.pose_ok
    f_ok = est.frame[ok]
    dp = np.linalg.norm(est.p_w_b[ok] - p_w_c[f_ok], axis=1)
    R_true = R_w_c @ R_B_C_DOWN.T
    da = np.degrees(angle_between_rotations(est.R_w_b[ok], R_true[f_ok]))
    v_w = np.gradient(p_w_c, 1.0 / 30.0, axis=0)  # true velocity, pad frame (m/s)
    v_b = np.einsum("fji,fj->fi", R_true, v_w)
    vok = est.ok
    dv = np.linalg.norm(est.v_b[vok] - v_b[est.frame[vok]], axis=1)
    seg = np.minimum(fr * segments // frames, segments - 1)
    seg_med = [float(np.median(err[seg == s])) for s in range(segments)]
    seg_p = np.minimum(f_ok * segments // frames, segments - 1)
    seg_rms = [float(np.sqrt(np.mean(dp[seg_p == s] ** 2))) for s in range(segments)]
    return {
        "frames": int(res.frame.size), "tracked": int((res.status == "ok").sum()),
        "detections": int(res.detected.sum()), "observations": int(err.size),
        "tracks_per_frame": float(err.size / max(int((res.status == "ok").sum()), 1)),
        "track_err_px": {"median": float(np.median(err)), "p95": float(np.percentile(err, 95)),
                         "p99": float(np.percentile(err, 99)), "max": float(err.max())},
        "track_err_segment_median_px": seg_med,
        "pose_ok": int(ok.sum()),
        "pos_err_m": {"rms": float(np.sqrt(np.mean(dp**2))), "max": float(dp.max())},
        "pos_err_segment_rms_m": seg_rms,
        "att_err_deg": {"rms": float(np.sqrt(np.mean(da**2))), "max": float(da.max())},
        "vel_err_mps": {"median": float(np.median(dv)), "rms": float(np.sqrt(np.mean(dv**2)))},
    }  # fmt: skip


def run_child(bag: Path, reference: Path, frames: int, src: Path) -> dict:
    """:func:`measure` in a fresh interpreter on the ``vislog`` package of ``src`` (run from
    this folder: ``python -c`` puts the working directory first on ``sys.path``, and a checkout's
    root would shadow ``src``)."""
    here = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{here}"}
    code = ("import json, sys; from pathlib import Path; import _recording_accuracy as a; "
            "print(json.dumps(a.measure(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))))")  # fmt: skip
    p = subprocess.run([sys.executable, "-c", code, str(bag), str(reference), str(frames)],
                       capture_output=True, text=True, env=env, check=True, cwd=here)  # fmt: skip
    return json.loads(p.stdout.strip().splitlines()[-1])


def print_accuracy(name: str, r: dict) -> None:
    t, s = r["track_err_px"], r["track_err_segment_median_px"]
    print(f"  {name}: {r['tracked']}/{r['frames']} frames tracked, {r['detections']} detections, "
          f"{r['tracks_per_frame']:.1f} tracks a frame; tracking error vs truth median "
          f"{t['median']:.4f} px (segments {min(s):.4f}-{max(s):.4f}), p95 {t['p95']:.4f}, "
          f"p99 {t['p99']:.4f}, max {t['max']:.3f}; pose ok {r['pose_ok']}, position RMS "
          f"{1e3 * r['pos_err_m']['rms']:.2f} mm (segments "
          f"{1e3 * min(r['pos_err_segment_rms_m']):.2f}-{1e3 * max(r['pos_err_segment_rms_m']):.2f})"
          f", max {1e3 * r['pos_err_m']['max']:.2f} mm; attitude RMS {r['att_err_deg']['rms']:.4f}"
          f" deg, max {r['att_err_deg']['max']:.4f}; velocity median "
          f"{1e3 * r['vel_err_mps']['median']:.1f} mm/s, RMS {1e3 * r['vel_err_mps']['rms']:.1f}")  # fmt: skip
