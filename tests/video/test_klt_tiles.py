"""KLT on tiles (vislog.video.klt_tiles) against frames warped from the reference by known
homographies: the truth of every feature is the homography applied to its reference pixel.

The frames are the simulator's pad reference image warped by ``cv2.warpPerspective`` (bilinear),
so the truth holds to the warp's interpolation (1/32 px grid) and KLT's convergence
(``eps = 0.01`` px): bounds of 0.05 px are about three times what either adds.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.io.outputs.simulation import CameraRenderer
from vislog.sim.pad import default_pad
from vislog.video.frontend import FrontEndConfig, PadTracker, detect_reference_features
from vislog.video.klt_tiles import TileKLT, tile_side

CAM = CameraModel.pinhole(400.0, 640, 480)
CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01)


@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pad seen from 2 m above (640x480 gray), its feature ids and pixels."""
    from vislog.io.outputs.simulation import reference_png

    png = reference_png(CameraRenderer(CAM, default_pad()), Reference(distance_m=2.0))
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    ids, uv = detect_reference_features(np.asarray(img, np.uint8))
    return np.asarray(img, np.uint8), ids, uv


def _homography(angle_deg: float, scale: float, tx: float, ty: float, tilt: float = 0.0):
    """Reference -> frame: a rotation and scale about the image centre, a shift, a tilt."""
    c = np.array([319.5, 239.5])
    a = np.radians(angle_deg)
    A = scale * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    H = np.eye(3)
    H[:2, :2] = A
    H[:2, 2] = c - A @ c + [tx, ty]
    P = np.eye(3)
    P[2, :2] = [tilt, 0.0]
    T = np.array([[1.0, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1]])
    return np.linalg.inv(T) @ P @ T @ H


def _apply(H: np.ndarray, uv: np.ndarray) -> np.ndarray:
    x = uv @ H[:, :2].T + H[:, 2]
    return x[:, :2] / x[:, 2:]


def _frame(ref: np.ndarray, H: np.ndarray) -> np.ndarray:
    return np.asarray(cv2.warpPerspective(ref, H, (640, 480), flags=cv2.INTER_LINEAR), np.uint8)


@pytest.mark.parametrize("miss_px", [0.0, 1.3, 2.9])
def test_tiles_find_the_true_pixels_from_a_prediction_off_by_pixels(reference, miss_px) -> None:
    ref, _, uv0 = reference
    H_true = _homography(12.0, 0.8, 15.0, -10.0, tilt=2e-4)
    gray = _frame(ref, H_true)
    # The prediction: the true homography shifted by miss_px along a diagonal.
    H_pred = np.array([[1.0, 0, miss_px], [0, 1, -0.6 * miss_px], [0, 0, 1]]) @ H_true
    p = _apply(H_pred, uv0)
    truth = _apply(H_true, uv0)
    inside = ((truth > 30) & (truth < [610, 450])).all(axis=1)
    klt = TileKLT(21, 6, CRITERIA)
    uv, fb, ok = klt.refine(ref, H_pred, gray, p[inside], p[inside])
    assert ok.mean() > 0.9
    err = np.linalg.norm(uv[ok] - truth[inside][ok], axis=1)
    assert np.median(err) < 0.05 and err.max() < 0.1
    assert (fb[ok] < 0.1).all()


def test_a_point_found_beyond_the_margin_is_refused(reference) -> None:
    """A prediction 9 px off (the margin is 6): a found point would have read the neighbouring
    tile, so none is returned as converged unless it is right."""
    ref, _, uv0 = reference
    H_true = _homography(-5.0, 1.0, 0.0, 0.0)
    gray = _frame(ref, H_true)
    H_pred = np.array([[1.0, 0, 9.0], [0, 1, 0.0], [0, 0, 1]]) @ H_true
    p = _apply(H_pred, uv0)
    uv, _, ok = TileKLT(21, 6, CRITERIA).refine(ref, H_pred, gray, p, p)
    assert np.abs(uv[ok] - p[ok]).max(initial=0.0) <= 6.0
    # Whatever converged within the margin is not a wrong track farther than the margin allows.
    assert ok.sum() < 0.5 * ok.size


def test_tiles_at_the_frame_border(reference) -> None:
    """Features within a tile of the frame's edge: the frame tiles replicate the border."""
    ref, _, uv0 = reference
    H_true = _homography(0.0, 1.0, -8.0, -7.0)  # corner features 16-17 px from the edges
    gray = _frame(ref, H_true)
    truth = _apply(H_true, uv0)
    half = tile_side(21, 6) // 2
    near = (
        ((truth < half) | (truth > [639 - half, 479 - half])).any(axis=1)
        & ((truth > 13) & (truth < [626, 466])).all(axis=1)
    )  # fmt: skip
    assert near.sum() >= 3
    H_pred = np.array([[1.0, 0, 0.8], [0, 1, 0.5], [0, 0, 1]]) @ H_true
    p = _apply(H_pred, uv0)[near]
    uv, _, ok = TileKLT(21, 6, CRITERIA).refine(ref, H_pred, gray, p, p)
    assert ok.all()
    assert np.linalg.norm(uv - truth[near], axis=1).max() < 0.1


def _run(reference, tile_klt: bool, shifts: list[float]):
    """Track frames warped by homographies moving by ``shifts`` px a frame (x); per frame the
    largest error against the truth (px) and the tracks' count."""
    ref, ids, uv0 = reference
    tracker = PadTracker(ref, ids, uv0, CAM, FrontEndConfig(tile_klt=tile_klt))
    x, out = 0.0, []
    for k, s in enumerate(shifts):
        x += s
        H = _homography(0.3 * k, 0.7, x, 0.5 * k)
        ft = tracker.track(_frame(ref, H))
        assert ft.status == 0, k
        truth = _apply(H, uv0[np.searchsorted(ids, ft.feature_id)])
        out.append((float(np.linalg.norm(ft.uv_px - truth, axis=1).max()), ft.feature_id.size))
    return out


def test_tracker_on_tiles_matches_the_truth_and_falls_back_on_a_jump(reference, monkeypatch):
    """Steady motion is refined on tiles; a sudden 20 px jump (beyond their margin) falls back
    to the whole region with every pyramid level in the same frame, and tracks as accurately."""
    calls: list[int] = []
    orig = TileKLT.refine

    def spy(self, *args):
        res = orig(self, *args)
        calls.append(int(res[2].sum()))
        return res

    monkeypatch.setattr(TileKLT, "refine", spy)
    shifts = [0.0] + [1.5] * 8 + [21.5] + [1.5] * 6
    tiles = _run(reference, True, shifts)
    assert len(calls) >= 10  # every frame after the third but the jump's successor
    # The jump's frame: tiles found too few points (none within 6 px), the region did.
    assert min(calls) < 8
    region = _run(reference, False, shifts)
    # Both paths reach the truth to 0.15 px in the first frames (the detection's and the
    # zero-motion prediction's, refined on the region either way) and to 0.06 px after; frame by
    # frame the tiles are as close as the region to 0.02 px (KLT's eps is 0.01 px).
    for k, ((e_t, n_t), (e_r, n_r)) in enumerate(zip(tiles, region, strict=True)):
        assert e_t < 0.2 and e_t <= e_r + 0.02, k
        assert n_t >= n_r - 2, k
    assert max(e for e, _ in tiles[4:]) < 0.06


def test_a_change_of_motion_beyond_the_trust_is_refined_on_the_region(reference, monkeypatch):
    """A change of motion of 5 px (within the tiles' 6 px margin, beyond the 3 px they are
    trusted for): the tiles' result is not kept, the whole region with every level refines the
    frame, and every frame tracks as accurately as on the region alone. (In the closed loop a
    tile result of such a frame had caught false minima that MAGSAC accepted:
    ``tests/cli/test_cli_simulate_images.py``, seed 1.)"""
    region_calls: list[bool] = []
    orig = PadTracker._refine

    def spy(self, gray, H_pred, levels, tiles=False):
        region_calls.append(not tiles)
        return orig(self, gray, H_pred, levels, tiles)

    monkeypatch.setattr(PadTracker, "_refine", spy)
    shifts = [0.0] + [1.5] * 8 + [6.5] + [1.5] * 6
    tiles = _run(reference, True, shifts)
    seq = list(region_calls)
    region = _run(reference, False, shifts)
    assert seq.count(False) >= 10
    # the jump's frame: tiles first, then the region (a fallback in the same frame)
    assert any(not a and b for a, b in itertools.pairwise(seq))
    for k, ((e_t, n_t), (e_r, n_r)) in enumerate(zip(tiles, region, strict=True)):
        assert e_t < 0.2 and e_t <= e_r + 0.02, k
        assert n_t >= n_r - 2, k


def test_frame_tiles_equal_the_replicated_border_oracle() -> None:
    """The frame mosaic: each tile is the frame's ``P x P`` patch at its origin, the frame's
    border replicated (oracle: ``cv2.copyMakeBorder`` and a slice), tiles beyond ``n`` zero;
    inside tiles, tiles across each edge and a corner."""
    rng = np.random.default_rng(7)
    gray = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    P = tile_side(21, 6)
    o = np.array([[100, 50], [-7, 200], [630, 10], [300, -30], [610, 460], [-20, -20], [5, 5]])
    rows, cols = 2, 4  # one unused tile
    mosaic = TileKLT._frame_tiles(gray, o, rows, cols, P)
    pad = 64
    big = cv2.copyMakeBorder(gray, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    for k in range(rows * cols):
        r, c = divmod(k, cols)
        tile = mosaic[r * P : (r + 1) * P, c * P : (c + 1) * P]
        if k < len(o):
            x, y = o[k] + pad
            assert np.array_equal(tile, big[y : y + P, x : x + P]), k
        else:
            assert not tile.any()


def test_inverses_by_the_adjugate_equal_numpys() -> None:
    from vislog.video.frontend import _inv3
    from vislog.video.klt_tiles import _adjugate

    rng = np.random.default_rng(8)
    for _ in range(200):
        H = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
        inv = np.linalg.inv(H)
        assert np.allclose(_inv3(H), inv, rtol=1e-12, atol=1e-12)
        assert np.allclose(_adjugate(H), np.linalg.det(H) * inv, rtol=1e-10, atol=1e-12)
    assert not np.isfinite(_inv3(np.zeros((3, 3)))).all()  # singular: not finite, no raise


@pytest.mark.parametrize("n", [8, 9, 31, 44, 50])
def test_tiles_for_any_count_of_points(reference, n: int) -> None:
    """Mosaic rows filled evenly for any count: every point is refined in its own tile (the
    truth to 0.1 px from a 1 px miss)."""
    ref, _, uv0 = reference
    H_true = _homography(4.0, 0.75, 6.0, -4.0)
    gray = _frame(ref, H_true)
    truth = _apply(H_true, uv0)
    inside = np.flatnonzero(((truth > 30) & (truth < [610, 450])).all(axis=1))[:n]
    assert inside.size == n
    H_pred = np.array([[1.0, 0, 1.0], [0, 1, -0.7], [0, 0, 1]]) @ H_true
    p = _apply(H_pred, uv0)[inside]
    uv, _, ok = TileKLT(21, 6, CRITERIA).refine(ref, H_pred, gray, p, p)
    assert ok.mean() > 0.9
    assert np.linalg.norm(uv[ok] - truth[inside][ok], axis=1).max() < 0.1
