"""Scenario defaults (Fig. 4) and TOML loading with clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vislog.errors import ConfigError
from vislog.sim.scenario import SCENARIO_KEYS, Scenario, load_scenario


def test_defaults_are_fig4() -> None:
    sc = Scenario()
    np.testing.assert_array_equal(sc.p_d_m, (0.0, 0.0, -2.0))
    np.testing.assert_array_equal(sc.start_p_w_b, (2.0, 1.0, -7.0))
    assert sc.psi0_rad == 0.4 and sc.psi_d_rad == 0.0
    assert (sc.approach_s, sc.hover_until_s, sc.descent_rate_mps) == (12.0, 18.0, 0.4)
    assert (sc.physics_hz, sc.control_hz, sc.camera_hz) == (1000.0, 100.0, 30.0)
    assert sc.noise_px == 2.0
    assert sc.physics_dt_ns == 1_000_000 and sc.control_every == 10


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_load_good_file(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        """
        # a shorter landing from closer
        p_d_m = [0.5, -0.5, -3]
        start_offset_m = [1.0, 0.0, -2.0]
        psi0_rad = -0.2
        approach_s = 6.0
        hover_until_s = 8
        duration_s = 20.0
        camera_hz = 25
        noise_px = 1.0
        dropout_prob = 0.1
        seed = 42
        """,
    )
    sc = load_scenario(path)
    assert sc.p_d_m == (0.5, -0.5, -3.0)
    np.testing.assert_allclose(sc.start_p_w_b, (1.5, -0.5, -5.0))
    assert sc.hover_until_s == 8.0 and isinstance(sc.hover_until_s, float)
    assert (sc.camera_hz, sc.noise_px, sc.dropout_prob, sc.seed) == (25.0, 1.0, 0.1, 42)
    assert sc.control_hz == 100.0  # untouched keys keep their defaults
    assert load_scenario(_write(tmp_path, "")) == Scenario()


def test_unknown_key_is_named(tmp_path: Path) -> None:
    path = _write(tmp_path, "duration_s = 10.0\nnoise_pix = 2.0\n")
    with pytest.raises(ConfigError, match=r"unknown key 'noise_pix'") as exc:
        load_scenario(path)
    assert str(path) in str(exc.value)
    assert "noise_px" in str(exc.value)  # the allowed keys are listed


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("duration_s = -1.0", "duration_s"),
        ("duration_s = 'long'", "duration_s"),
        ("p_d_m = [0, 0]", "p_d_m"),
        ("start_offset_m = [0, 'a', 1]", "start_offset_m"),
        ("dropout_prob = 1.5", "dropout_prob"),
        ("seed = 1.5", "seed"),
        ("control_hz = 300", "control_hz"),
        ("hover_until_s = 5", "hover_until_s"),
        ("trajectory_order = 6", "trajectory_order"),
        ("noise_px = true", "noise_px"),
        ("physics_hz = 3000", "physics_hz"),
    ],
)
def test_bad_value_names_the_key(tmp_path: Path, text: str, key: str) -> None:
    path = _write(tmp_path, text + "\n")
    with pytest.raises(ConfigError, match=rf"key '{key}'") as exc:
        load_scenario(path)
    assert str(path) in str(exc.value)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "duration_s = = 3\n"))


def test_every_key_is_loadable() -> None:
    assert "pad_motion" not in SCENARIO_KEYS
    assert set(SCENARIO_KEYS) >= {"noise_px", "flow_noise_pxps", "dropout_prob", "seed"}
