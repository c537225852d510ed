"""Exact synthetic planar scenes for the estimator tests (independent of vislog's estimators)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vislog.geometry.so3 import exp_so3


@dataclass
class DiscreteScene:
    R: np.ndarray  # R_c0_c
    p: np.ndarray  # p_c0_c
    n: np.ndarray  # normal in current camera
    d: float  # distance of current camera
    n_c0: np.ndarray
    d0: float
    x: np.ndarray  # (N, 2) current normalized
    x0: np.ndarray  # (N, 2) reference normalized


def random_unit_toward(rng: np.random.Generator, axis: np.ndarray, spread: float) -> np.ndarray:
    v = axis + rng.normal(0.0, spread, 3)
    return v / np.linalg.norm(v)


def discrete_scene(
    rng: np.random.Generator, n_points: int, *, rot_scale: float = 0.4
) -> DiscreteScene | None:
    """A random camera pair looking at a random plane; None if the draw is not physical."""
    n_c0 = random_unit_toward(rng, np.array([0.0, 0.0, 1.0]), 0.3)
    d0 = float(rng.uniform(1.0, 10.0))
    R = exp_so3(rng.normal(0.0, rot_scale, 3))
    p = rng.normal(0.0, 0.4 * d0, 3)
    n = R.T @ n_c0
    d = d0 - float(n_c0 @ p)
    if d <= 0.2 * d0 or np.linalg.norm(p) < 0.05 * d0:
        return None
    x = rng.uniform(-0.8, 0.8, (n_points, 2))
    xh = np.column_stack([x, np.ones(n_points)])
    s = xh @ n
    if np.any(s <= 0.05):
        return None
    X = d * xh / s[:, None]
    X0 = X @ R.T + p
    if np.any(X0[:, 2] <= 0.05 * d0):
        return None
    x0 = X0[:, :2] / X0[:, 2:3]
    if np.any(np.abs(x0) > 3.0):
        return None
    return DiscreteScene(R=R, p=p, n=n, d=d, n_c0=n_c0, d0=d0, x=x, x0=x0)


@dataclass
class VelocityScene:
    omega: np.ndarray
    v: np.ndarray
    n: np.ndarray
    d: float
    x: np.ndarray
    xdot: np.ndarray


def velocity_scene(rng: np.random.Generator, n_points: int) -> VelocityScene | None:
    n = random_unit_toward(rng, np.array([0.0, 0.0, 1.0]), 0.4)
    d = float(rng.uniform(0.5, 10.0))
    omega = rng.normal(0.0, 0.7, 3)
    v = rng.normal(0.0, 1.0, 3) * d
    if np.linalg.norm(v) / d < 0.05:
        return None
    x = rng.uniform(-0.8, 0.8, (n_points, 2))
    xh = np.column_stack([x, np.ones(n_points)])
    s = xh @ n
    if np.any(s <= 0.05):
        return None
    Z = d / s
    X = xh * Z[:, None]
    Xd = -(np.cross(omega, X) + v)
    xdot = (Xd[:, :2] - x * Xd[:, 2:3]) / Z[:, None]
    return VelocityScene(omega=omega, v=v, n=n, d=d, x=x, xdot=xdot)


def min_triangle_area(x: np.ndarray) -> float:
    """Smallest area of any triangle of the first (up to) 6 points (a collinearity guard)."""
    from itertools import combinations

    pts = x[: min(len(x), 6)]
    best = np.inf
    for i, j, k in combinations(range(len(pts)), 3):
        a, b, c = pts[i], pts[j], pts[k]
        best = min(best, 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])))
    return float(best)
