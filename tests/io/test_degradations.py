"""The renderer's camera effects (vislog.io.outputs.degradations, CameraRenderer.render_frame)
against closed forms: the EMVA 1288 noise variance, the uniform disk's second moment, the
cos^4 falloff, the exposure and gamma curve, pillow's JPEG at the same quality, the blur length
``f V T / h`` of a known lateral motion, and the rolling shutter's slant ``f V tau / h`` px per row.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from vislog.errors import ConfigError
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.io.outputs.degradations import (
    Degradations,
    constant_twist,
    disk_kernel,
    parse_degradations,
    sensor_image,
)
from vislog.io.outputs.simulation import CameraRenderer
from vislog.sim.pad import Pad

F_PX = 320 / np.tan(np.radians(30))  # 60 degrees across 640 px


def _camera() -> CameraModel:
    return CameraModel(K=[[F_PX, 0, 319.5], [0, F_PX, 239.5], [0, 0, 1]], width=640, height=480)


def _sensor(L: np.ndarray, deg: Degradations, seed: int = 0) -> np.ndarray:
    return sensor_image(L, deg, np.random.default_rng(seed), f_px=F_PX, c_px=(319.5, 239.5))


def test_shot_and_read_noise_variance_is_emva_1288s() -> None:
    L = np.full((480, 640), 0.4)
    deg = Degradations(full_well_e=1000.0, read_noise_dn=2.0)
    img = _sensor(L, deg).astype(np.float64)
    expected = 255.0**2 * 0.4 / 1000.0 + 2.0**2 + 1.0 / 12.0  # 30.09 grey levels^2
    # 307,200 samples: the variance's relative standard error is sqrt(2 / N) = 0.26 %
    assert img.var() == pytest.approx(expected, rel=0.02)
    assert img.mean() == pytest.approx(0.4 * 255, abs=0.1)
    # the same seed gives the same image; another seed another one
    assert np.array_equal(_sensor(L, deg, 5), _sensor(L, deg, 5))
    assert not np.array_equal(_sensor(L, deg, 5), _sensor(L, deg, 6))


@pytest.mark.parametrize("r", [1.5, 3.0, 6.5, 20.0])
def test_defocus_disk_is_uniform_with_the_second_moment_of_a_disk(r: float) -> None:
    k = disk_kernel(r).astype(np.float64)
    n = k.shape[0] // 2
    y, x = np.mgrid[-n : n + 1, -n : n + 1]
    assert k.sum() == pytest.approx(1.0)
    # a uniform disk's E[x^2 + y^2] = r^2 / 2, up to the pixel grid (each pixel's mass sits at
    # its centre: a few tenths of a px^2, whatever the radius)
    assert abs(float((k * (x**2 + y**2)).sum()) - r**2 / 2) <= 1 / 3
    assert np.all(k[x**2 + y**2 > (r + 1) ** 2] == 0)
    # in the image: a bright point spreads into a spot of area pi r^2 (to within its rim)
    L = np.zeros((61, 61))
    L[30, 30] = 0.8 / k.max()
    out = sensor_image(
        L, Degradations(defocus_px=r), np.random.default_rng(0), f_px=F_PX, c_px=(30, 30)
    )
    assert abs(np.count_nonzero(out >= 102) - np.pi * r**2) <= 2 * np.pi * r
    assert out.max() == 204  # uniform inside: 0.8 of white


def test_vignetting_is_the_cos4_falloff() -> None:
    L = np.full((480, 640), 1.0)
    img = _sensor(L, Degradations(vignetting=1.0, exposure_ev=-1.0)).astype(np.float64)
    v, u = np.mgrid[0:480, 0:640]
    theta = np.arctan(np.hypot(u - 319.5, v - 239.5) / F_PX)
    assert np.abs(img - 255 * 0.5 * np.cos(theta) ** 4).max() <= 0.5 + 1e-3
    half = _sensor(L, Degradations(vignetting=0.5, exposure_ev=-1.0)).astype(np.float64)
    assert np.abs(half - 255 * 0.5 * (1 - 0.5 * (1 - np.cos(theta) ** 4))).max() <= 0.5 + 1e-3


@pytest.mark.parametrize(("ev", "gamma"), [(-2.0, 1.0), (1.0, 2.2), (0.5, 1.8)])
def test_exposure_and_gamma_curve(ev: float, gamma: float) -> None:
    L = np.tile(np.linspace(0, 1, 640), (4, 1))
    img = _sensor(L, Degradations(exposure_ev=ev, gamma=gamma)).astype(np.float64)
    expected = 255 * np.clip(L * 2.0**ev, 0, 1) ** (1 / gamma)
    assert np.abs(img - expected).max() <= 0.5 + 1e-3  # rounding only
    if ev > 0:  # over-exposed: the bright end saturates at white
        assert (img[:, L[0] * 2**ev >= 1] == 255).all()


@pytest.mark.parametrize("q", [30, 70, 95])
def test_jpeg_quality_is_ijg_quality_as_pillow_writes_it(q: int) -> None:
    rng = np.random.default_rng(1)
    L = np.clip(np.cumsum(rng.normal(0, 0.02, (480, 640)), axis=1) % 1.0, 0, 1)
    plain = _sensor(L, Degradations())
    ours = _sensor(L, Degradations(jpeg_quality=q)).astype(np.int64)
    buf = io.BytesIO()
    Image.fromarray(plain).save(buf, format="JPEG", quality=q)
    theirs = np.asarray(Image.open(buf)).astype(np.int64)
    assert np.abs(ours - theirs).max() <= 1  # the same quantisation tables; IDCT rounding only
    assert np.abs(ours - plain).mean() > 0.1  # JPEG did something


def test_unknown_or_bad_effect_is_one_line_naming_it() -> None:
    assert parse_degradations("exposure_s=0.01, jpeg_quality=70") == Degradations(
        exposure_s=0.01, jpeg_quality=70
    )
    for text, word in (
        ("blurr=2", "blurr"),
        ("gamma=-1", "gamma"),
        ("jpeg_quality=101", "jpeg_quality"),
        ("read_noise_dn=x", "read_noise_dn"),
    ):
        with pytest.raises(ConfigError, match=word):
            parse_degradations(text)


def _edge_renderer() -> CameraRenderer:
    """The pad plane, black west of y = 0 and white east of it."""
    tex = np.zeros((1024, 1024), dtype=np.uint8)
    tex[:, 512:] = 255
    pad = Pad(feature_ids=[0], points_w=[[0.0, 0.0, 0.0]], marker_half_m=[0.0])
    return CameraRenderer(_camera(), pad, texture_px=1024, texture=tex)


def _edge_u(row: np.ndarray) -> float:
    """Sub-pixel column where a dark-to-bright row crosses half grey (linear interpolation)."""
    prof = row.astype(np.float64)
    k = int(np.argmax(prof >= 127.5))
    return k - 1 + (127.5 - prof[k - 1]) / (prof[k] - prof[k - 1])


def _profile_variance(img: np.ndarray) -> float:
    """Variance of the edge's derivative profile along the rows (px^2), row-averaged."""
    d = np.diff(img[100:380].astype(np.float64), axis=1).mean(axis=0)
    d = np.clip(d, 0, None)
    u = np.arange(d.size)
    m = (d * u).sum() / d.sum()
    return float((d * (u - m) ** 2).sum() / d.sum())


def test_motion_blur_length_is_f_v_t_over_h() -> None:
    r = _edge_renderer()
    h, V, T = 2.0, 2.0, 0.02  # 2 m up, 2 m/s east, 20 ms: f V T / h = 11.1 px
    p = np.array([0.0, 0.0, -h])
    rng = np.random.default_rng(0)
    sharp = r.render_frame(
        constant_twist(p, R_B_C_DOWN, np.zeros(3), np.zeros(3)), Degradations(), rng
    )
    deg = Degradations(exposure_s=T, max_blur_step_px=0.25)
    moving = constant_twist(p, R_B_C_DOWN, np.array([0.0, V, 0.0]), np.zeros(3))
    n = r._blur_samples(moving, deg)
    length = F_PX * V * T / h
    assert n == int(np.ceil(length / 0.25))
    blurred = r.render_frame(moving, deg, rng)
    # a box of length L adds L^2 / 12 (1 - 1 / n^2) to the profile's variance (n samples)
    added = _profile_variance(blurred) - _profile_variance(sharp)
    assert np.sqrt(12 * added / (1 - 1 / n**2)) == pytest.approx(length, rel=0.03)
    # the blur is symmetric about the stamp's pose: the edge stays where it was
    assert abs(_edge_u(blurred[240]) - _edge_u(sharp[240])) < 0.1


def test_rolling_shutter_slants_the_edge_by_f_v_tau_over_h_per_row() -> None:
    r = _edge_renderer()
    h, V, tau = 2.0, 5.0, 30e-6  # 5 m/s east, 30 us per row
    pose = constant_twist(
        np.array([0.0, 0.0, -h]), R_B_C_DOWN, np.array([0.0, V, 0.0]), np.zeros(3)
    )
    img = r.render_frame(pose, Degradations(line_delay_s=tau), np.random.default_rng(0))
    rows = np.arange(0, 480, 8)
    slope = np.polyfit(rows, [_edge_u(img[v]) for v in rows], 1)[0]
    # the camera moves east: a point on the pad moves to -u, later rows see it farther left
    assert slope == pytest.approx(-F_PX * V * tau / h, rel=0.02)
