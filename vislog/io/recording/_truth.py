"""Truth poses from a recording, in the pad frame: REP-103/105 ENU/FLU -> NED/FRD.

The rule is the one :mod:`vislog.io.logs.mcap` applies to ``geometry_msgs/msg/PoseStamped`` in a
ROS 2 MCAP log (its helpers are imported, not copied): a world frame id named ``map``, ``odom``,
``world``, ``earth``, ``enu`` or ``*_enu`` is ENU with an FLU body and is converted,
``p_ned = R_NED_ENU p_enu`` and ``R_ned_frd = R_NED_ENU R_enu_flu R_FRD_FLU``; ``*ned`` is the
pad frame already; any other name is taken as NED/FRD unconverted, with a note. Body twists
(``nav_msgs/Odometry``, in ``child_frame_id``) of an ENU pose are FLU and become FRD:
``v_frd = R_FRD_FLU v_flu``, the same for the angular rate.
"""

from __future__ import annotations

import numpy as np

from vislog.data import Trajectory
from vislog.geometry.frames import R_FRD_FLU

# Private helpers of the MCAP reader (imported so both readers convert identically).
from vislog.io.logs.mcap.decode import build_trajectory, enu_frame, ned_frame, to_ned

__all__ = ["trajectory_from_samples"]

Sample = tuple[int, str, list[float], list[float], list[float] | None, list[float] | None]


def trajectory_from_samples(samples: list[Sample], topic: str, notes: list[str]) -> Trajectory:
    """A :class:`~vislog.data.Trajectory` in NED/FRD from ``(t_ns, frame, p, q, v, w)`` samples.

    Parameters
    ----------
    samples : list of tuple
        As :func:`vislog.io.recording._messages.truth_samples` yields them, in any order.
    topic : str
        The truth topic, for the notes.
    notes : list of str
        Appended: the conversion applied (for stderr), dropped duplicate stamps.

    Returns
    -------
    Trajectory
        Sorted by ``t_ns`` (the messages' ``header.stamp``/``timestamp``), one pose per stamp;
        ``v_b``/``omega_b`` only when the messages carry a twist.
    """
    t = np.array([s[0] for s in samples], dtype=np.int64)
    frames = [s[1] for s in samples]
    p = np.array([s[2] for s in samples], dtype=np.float64).reshape(-1, 3)
    q = np.array([s[3] for s in samples], dtype=np.float64).reshape(-1, 4)
    has_twist = bool(samples) and all(s[4] is not None for s in samples)
    v = np.array([s[4] for s in samples], dtype=np.float64).reshape(-1, 3) if has_twist else None
    w = np.array([s[5] for s in samples], dtype=np.float64).reshape(-1, 3) if has_twist else None
    enu = np.array([enu_frame(f) for f in frames], dtype=bool)
    if np.any(enu):
        p[enu], q[enu] = to_ned(p[enu], q[enu])
        if v is not None and w is not None:
            v[enu] = v[enu] @ R_FRD_FLU.T
            w[enu] = w[enu] @ R_FRD_FLU.T
        notes.append(
            f"{topic}: frame_id {frames[int(np.argmax(enu))]!r} taken as ENU with an FLU body "
            "(REP-103/105); converted to NED/FRD" + ("; twist FLU -> FRD" if v is not None else "")
        )
    other = sorted({f for f, e in zip(frames, enu, strict=True) if not e and not ned_frame(f)})
    if other:
        notes.append(
            f"{topic}: frame_id {other[0]!r} is neither ENU nor NED by name; taken as NED "
            "(pad frame) with an FRD body, unconverted"
        )
    order = np.argsort(t, kind="stable")
    keep = order[np.concatenate([[True], np.diff(t[order]) != 0])] if t.size else order
    if keep.size < t.size:
        notes.append(f"{topic}: {t.size - keep.size} truth messages repeat a stamp; first kept")
    twists = (t[keep], v[keep], w[keep]) if v is not None and w is not None else None
    return build_trajectory((t[keep], p[keep], q[keep]), twists)
