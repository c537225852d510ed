"""The one-frame path (estimate_frame) against the batched pipeline (estimate_tracks), frame by frame.

The batched pipeline is the oracle: every column of the output table (poses, velocities,
statuses, diagnostics, 1-sigma columns) must agree to 1e-9 on thousands of random frames, and
degenerate frames must get the same statuses.
"""

from __future__ import annotations

import numpy as np
import pytest

from vislog.data import Reference, TrackLog
from vislog.estimation import estimate_frame
from vislog.estimation.pipeline import estimate_tracks
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3
from vislog.testing import pad_grid

CAMERA = CameraModel.pinhole(400.0, 640, 480)
PAD = pad_grid(5, 1.0)  # 25 points on the pad (w, z = 0)
REFERENCE_UV = CAMERA.project(np.column_stack([PAD[:, 1], -PAD[:, 0], np.full(25, 2.0)]))
REFERENCE = Reference(distance_m=2.0, feature_ids=np.arange(25), uv_px=REFERENCE_UV)
METHODS = [
    {},
    {"refine": False},
    {"velocity_method": "planar"},
    {"velocity_method": "planar", "covariances": False},
    {"refine": False, "velocity_method": "planar", "noise_px": 1.0, "flow_noise_pxps": 2.0},
]


def _random_frame(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random pose 1-6 m above the pad, random velocities, 1 px / 2 px/s noise; 6-25 of the
    points that are in front of the camera and in the image.

    (Four or five points determine the homography exactly or nearly so: there rounding alone
    decides knife-edge results, a pose 1e13 m away or its sign; the degenerate cases below
    cover the small counts' statuses.)
    """
    while True:
        p_w_c = np.array([*rng.uniform(-1.5, 1.5, 2), -rng.uniform(1.0, 6.0)])
        R_w_c = exp_so3(rng.normal(0, 0.25, 3)) @ REFERENCE.R_b_c
        v_w, omega_c = rng.normal(0, 1.0, 3), rng.normal(0, 0.5, 3)
        X = (PAD - p_w_c) @ R_w_c  # pad points in c (rows)
        Xdot = -(np.cross(omega_c, X) + (R_w_c.T @ v_w))  # eq. (2)
        x = X[:, :2] / X[:, 2:]
        xdot = (Xdot[:, :2] - x * Xdot[:, 2:]) / X[:, 2:]
        uv = CAMERA.pixel_from_normalized(x) + rng.normal(0, 1.0, (25, 2))
        duv = xdot * 400.0 + rng.normal(0, 2.0, (25, 2))
        seen = np.flatnonzero((X[:, 2] > 0.2) & CAMERA.in_image(uv))
        if seen.size >= 6:
            break
    keep = np.sort(rng.choice(seen, size=int(rng.integers(6, seen.size + 1)), replace=False))
    return uv[keep], duv[keep], keep


def _tracks(frames: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> TrackLog:
    def cat(i: int, col: int | None = None) -> np.ndarray:
        return np.concatenate([f[i] if col is None else f[i][:, col] for f in frames])

    counts = [len(f[2]) for f in frames]
    frame = np.repeat(np.arange(len(frames)), counts)
    return TrackLog(
        t_ns=frame * 33_000_000, frame=frame, feature_id=cat(2),
        u_px=cat(0, 0), v_px=cat(0, 1), du_pxps=cat(1, 0), dv_pxps=cat(1, 1),
    )  # fmt: skip


#: Columns computed from the image velocities (their conditioning is ``velocity_cond``).
VELOCITY_COLUMNS = {
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps", "velocity_score",
    "velocity_runner_up_score", "vx_std_mps", "vy_std_mps", "vz_std_mps", "wx_std_radps",
    "wy_std_radps", "wz_std_radps",
}  # fmt: skip


def _tolerance(k: str, batched: dict[str, np.ndarray], j: int) -> float:
    """1e-9, widened where the frame's own conditioning amplifies rounding beyond it.

    Two correct orders of the same sums differ by about eps · κ: where a frame's condition
    number κ exceeds 1e6 (``velocity_cond`` below 1e-6: nearly degenerate flow), rounding
    alone moves the velocities by more than 1e-9, so there the bound is 1e-9 · (1e-6 / cond).
    """
    tol = 1e-9
    cond = float(batched["velocity_cond"][j])
    if k in VELOCITY_COLUMNS and 0 < cond < 1e-6:
        tol *= 1e-6 / cond
    return tol


def _assert_same(frames: list[tuple[np.ndarray, ...]], **kw: object) -> None:
    batched = estimate_tracks(_tracks(frames), CAMERA, REFERENCE, workers=1, **kw).columns()  # type: ignore[arg-type]
    for j, (uv, duv, ids) in enumerate(frames):
        one = estimate_frame(
            uv,
            ids,
            CAMERA,
            REFERENCE,
            duv_pxps=duv,
            t_ns=j * 33_000_000,
            frame=j,
            **kw,  # type: ignore[arg-type]
        ).columns()
        assert list(one) == list(batched)
        for k, col in one.items():
            ref = batched[k][j : j + 1]
            if col.dtype.kind == "f":
                tol = _tolerance(k, batched, j)
                np.testing.assert_allclose(col, ref, rtol=tol, atol=tol, err_msg=f"{k}, frame {j}")
            else:
                assert col.tolist() == ref.tolist(), (k, j, col, ref)


@pytest.mark.parametrize("kw", METHODS)
def test_random_frames_agree_with_the_batched_path(kw: dict[str, object]) -> None:
    rng = np.random.default_rng(7)
    frames = [_random_frame(rng) for _ in range(600)]
    _assert_same(frames, **kw)


def _degenerate_frames() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(3)
    uv, duv, ids = _random_frame(rng)
    while len(ids) < 12:
        uv, duv, ids = _random_frame(rng)
    line = np.flatnonzero(np.isclose(PAD[:, 0], PAD[0, 0]))  # five pad points on one line
    full_uv, full_duv, _ = (np.full((25, 2), np.nan),) * 3
    full_uv = REFERENCE_UV + np.array([3.0, -2.0])
    full_duv = np.zeros((25, 2)) + np.array([5.0, 1.0])
    at_infinity = uv.copy()
    at_infinity[0] = np.inf
    no_vel = duv.copy()
    no_vel[:] = np.nan
    return [
        (uv[:3], duv[:3], ids[:3]),  # three points
        (full_uv[line], full_duv[line], line),  # collinear
        (at_infinity, duv, ids),  # a point at infinity (dropped; the rest estimate)
        (at_infinity[:4], duv[:4], ids[:4]),  # ... leaving three points
        (uv, no_vel, ids),  # no image velocities
        (REFERENCE_UV.copy(), np.zeros((25, 2)), np.arange(25)),  # at the reference, no motion
        (uv, duv, np.where(ids == ids[1], ids[0], ids)),  # a duplicate id
        (uv, duv, ids + 1000),  # no id in the reference
    ]


@pytest.mark.parametrize("kw", METHODS)
def test_degenerate_frames_get_the_batched_statuses(kw: dict[str, object]) -> None:
    frames = _degenerate_frames()
    _assert_same(frames, **kw)
    one = [estimate_frame(f[0], f[2], CAMERA, REFERENCE, duv_pxps=f[1], **kw) for f in frames]  # type: ignore[arg-type]
    codes = [(str(e.pose_status[0]), str(e.velocity_status[0])) for e in one]
    # The cases above really are the degenerate ones they claim to be.
    assert codes[0][0] == codes[3][0] == "too_few_points"
    assert codes[1][0] == "degenerate"
    assert codes[2][0] == "ok"
    assert codes[4][1] == "no_velocities"
    assert codes[6] == ("duplicate_ids", "duplicate_ids")
    assert codes[7][0] == "too_few_points"
    # Nothing seen (a frame a track log cannot hold): a row with too few points.
    empty = estimate_frame(np.zeros((0, 2)), np.zeros(0, int), CAMERA, REFERENCE, **kw)  # type: ignore[arg-type]
    assert str(empty.pose_status[0]) == "too_few_points" and np.isnan(empty.p_w_b).all()


def test_robust_and_eight_point_run_the_batched_estimator_on_the_frame() -> None:
    rng = np.random.default_rng(11)
    frames = [_random_frame(rng) for _ in range(20)]
    frames = [f for f in frames if len(f[2]) >= 10]
    _assert_same(frames, velocity_method="eight-point")
    for uv, duv, ids in frames[:3]:
        one = estimate_frame(uv, ids, CAMERA, REFERENCE, duv_pxps=duv, robust=True)
        alone = estimate_tracks(_tracks([(uv, duv, ids)]), CAMERA, REFERENCE, robust=True)
        np.testing.assert_array_equal(one.p_w_b, alone.p_w_b)


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="velocity_method"):
        estimate_frame(REFERENCE_UV, np.arange(25), CAMERA, REFERENCE, velocity_method="x")
    with pytest.raises(ValueError, match="feature_id"):
        estimate_frame(REFERENCE_UV, np.arange(24), CAMERA, REFERENCE)


def test_one_square_frames_are_the_batched_path_s_alone() -> None:
    """Four points of one square seen from far (8-15 m): the batched path weighs the mirror pose
    (vislog.estimation.square_flip) and may take it or say ambiguous_pose; the one-frame path
    gives exactly what the batched path gives for the frame alone (it has no previous frame)."""
    rng = np.random.default_rng(5)
    square = np.array([0, 1, 5, 6])  # one cell of the 5 x 5 grid
    rules = set()
    for _ in range(40):
        p_w_c = np.array([*rng.uniform(-0.5, 0.5, 2), -rng.uniform(8.0, 15.0)])
        R_w_c = exp_so3(rng.normal(0, 0.05, 3)) @ REFERENCE.R_b_c
        X = (PAD[square] - p_w_c) @ R_w_c
        uv = CAMERA.pixel_from_normalized(X[:, :2] / X[:, 2:]) + rng.normal(0, 0.3, (4, 2))
        duv = rng.normal(0, 2.0, (4, 2))
        one = estimate_frame(uv, square, CAMERA, REFERENCE, duv_pxps=duv)
        alone = estimate_tracks(_tracks([(uv, duv, square)]), CAMERA, REFERENCE, workers=1)
        a, b = one.columns(), alone.columns()
        assert list(a) == list(b)
        for k in a:
            if a[k].dtype.kind == "f":
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)
            else:
                assert a[k].tolist() == b[k].tolist(), k
        rules.add(int(one.diagnostics["pose_flip_rule"][0]))
    # The frames exercise the mirror: some are decided by a rule or left ambiguous.
    assert rules - {0}, rules


def test_the_table_of_many_one_frame_results_is_their_tables_joined() -> None:
    """concat_columns (the closed loop's log table) equals joining each result's own table,
    with frames of the batched path (one square: an extra diagnostic) and failed frames among
    them, covariances on and off."""
    from vislog.estimation.estimates import concat_columns

    rng = np.random.default_rng(11)
    square = np.array([0, 1, 5, 6])
    for kw in ({}, {"velocity_method": "planar", "covariances": False}):
        parts = []
        for j in range(12):
            if j % 4 == 3:  # one square, or too few points
                ids = square if j % 8 == 3 else square[:3]
                uv = REFERENCE_UV[ids] + rng.normal(0, 0.5, (len(ids), 2))
                duv = rng.normal(0, 2.0, (len(ids), 2))
            else:
                uv, duv, ids = _random_frame(rng)
            parts.append(estimate_frame(uv, ids, CAMERA, REFERENCE, duv_pxps=duv, frame=j, **kw))  # type: ignore[arg-type]
        tables = [p.columns() for p in parts]
        joined = concat_columns(parts)
        assert list(joined) == list(tables[0])
        for k, col in joined.items():
            expected = np.concatenate([t[k] for t in tables])
            assert col.dtype == expected.dtype, k
            assert np.array_equal(col, expected, equal_nan=col.dtype.kind == "f"), k


def _bits(est: object) -> bytes:
    """Every number of a one-frame result (its table row), as bytes."""
    cols = est.columns()  # type: ignore[attr-defined]
    return b"".join(np.ascontiguousarray(cols[k]).tobytes() for k in sorted(cols))


def test_per_flight_caches_follow_the_reference_camera_and_ids() -> None:
    """The one-frame path keeps per-reference, per-camera and per-id-set constants (rows, the
    reference side, the pinhole's constants) and per-size refinement buffers across calls: a
    second reference with the same ids, a second camera, a frame with other ids and the same
    frame again give, bit for bit, what each gives first in a fresh interpreter state (caches
    cleared)."""
    from vislog.estimation import _one_refine as orf
    from vislog.estimation import frame as fr

    rng = np.random.default_rng(5)
    frames = [_random_frame(rng) for _ in range(3)]
    shifted = Reference(distance_m=2.5, feature_ids=np.arange(25), uv_px=REFERENCE_UV + 3.0)
    camera2 = CameraModel.pinhole(420.0, 640, 480)
    cases = [(uv, duv, ids, cam, ref) for uv, duv, ids in frames
             for cam in (CAMERA, camera2) for ref in (REFERENCE, shifted)]  # fmt: skip
    kw = {"velocity_method": "planar", "covariances": False}

    def clear() -> None:
        for cache in (fr._ROWS, fr._SIDES, fr._CAMERAS, fr._LOOKUPS, fr._PLANES, fr._MOUNTS):
            cache.clear()
        getattr(orf._WORKS, "by_n", {}).clear()

    fresh = []
    for uv, duv, ids, cam, ref in cases:
        clear()
        fresh.append(_bits(estimate_frame(uv, ids, cam, ref, duv_pxps=duv, **kw)))
    clear()
    for _ in range(2):  # warm caches, in an order that alternates every key
        for (uv, duv, ids, cam, ref), want in zip(cases, fresh, strict=True):
            assert _bits(estimate_frame(uv, ids, cam, ref, duv_pxps=duv, **kw)) == want
    assert len(set(fresh)) == len(fresh)  # every case is its own result


def test_quaternion_branch_is_the_first_largest_diagonal() -> None:
    """The result row's quaternion picks Shepperd's branch as ``max(range(4), key=(diag[i],
    -i))`` did (ties to the first, NaN never chosen over a number before it), and equals
    ``quat_wxyz_from_matrix`` on rotations."""
    from vislog.estimation.frame import _quat
    from vislog.geometry.so3 import quat_wxyz_from_matrix

    def old(R: list[list[float]]) -> list[float]:
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R
        tr = m00 + m11 + m22
        cands = (
            (1 + tr, m21 - m12, m02 - m20, m10 - m01),
            (m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20),
            (m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21),
            (m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22),
        )
        diag = (tr, m00, m11, m22)
        q = cands[max(range(4), key=lambda i: (diag[i], -i))]
        s = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        out = [float(e / s) for e in q]
        return [-e for e in out] if out[0] < 0 else out

    rng = np.random.default_rng(9)
    mats = [exp_so3(rng.normal(0, 2.0, 3)) for _ in range(300)]
    mats += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    mats += [np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]]), np.eye(3)]  # ties
    for R in mats:
        got = _quat(R.tolist())
        assert got == old(R.tolist())
        assert np.allclose(got, quat_wxyz_from_matrix(R), atol=1e-12)
    nan = np.eye(3)
    nan[1, 1] = np.nan
    for R in (nan, nan.T * 0.5, np.full((3, 3), np.nan)):
        assert np.array_equal(_quat(R.tolist()), old(R.tolist()), equal_nan=True)
