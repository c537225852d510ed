"""A scenario from its TOML mapping plus command-line overrides (``vislog simulate``, campaigns).

``vislog simulate`` and ``vislog campaign`` build every flight through
:func:`scenario_with_overrides`, so a campaign run and ``vislog simulate --seed K`` with the same
settings fly the same scenario with the same image-velocity noise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from vislog.errors import ConfigError
from vislog.sim.scenario import Scenario, scenario_from_mapping


def scenario_with_overrides(
    data: Mapping[str, Any] | None,
    *,
    source: str = "scenario",
    seed: int | None = None,
    noise_px: float | None = None,
    flow_noise: float | None = None,
    duration: float | None = None,
    camera_hz: float | None = None,
) -> tuple[Scenario, float]:
    """The scenario of ``data`` (TOML keys; ``None``: the defaults) with overrides applied.

    Parameters
    ----------
    data : mapping or None
        Top-level scenario TOML keys (:data:`vislog.sim.scenario.SCENARIO_KEYS`).
    source : str
        Name used in error messages (the TOML file).
    seed, noise_px, flow_noise, duration, camera_hz : optional
        Overrides (``None`` keeps the scenario's value): seed, pixel noise (px),
        image-velocity noise (px/s), time limit (s), camera rate (Hz).

    Returns
    -------
    scenario : Scenario
        The scenario with the overrides.
    flow : float
        Image-velocity noise std, px/s: ``flow_noise``, else the mapping's
        ``flow_noise_pxps``, else the (overridden) ``noise_px`` value in px/s
        (:mod:`vislog.sim.camera_sim` explains this default).

    Raises
    ------
    ConfigError
        On an unknown key or an invalid value.
    """
    keys = set(data or {})
    scenario = Scenario() if data is None else scenario_from_mapping(dict(data), source=source)
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = int(seed)
    if noise_px is not None:
        overrides["noise_px"] = float(noise_px)
    if duration is not None:
        overrides["duration_s"] = float(duration)
    if camera_hz is not None:
        overrides["camera_hz"] = float(camera_hz)
    if flow_noise is not None:
        flow = float(flow_noise)
    elif "flow_noise_pxps" in keys:
        flow = float(scenario.flow_noise_pxps)
    else:
        flow = float(overrides.get("noise_px", scenario.noise_px))
    overrides["flow_noise_pxps"] = flow
    try:
        scenario = dataclasses.replace(scenario, **overrides)
    except ValueError as exc:
        raise ConfigError(f"scenario: {exc}") from None
    return scenario, flow
