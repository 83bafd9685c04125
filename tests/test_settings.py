"""The configuration loads once into typed settings; bad values name the key."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from daemon.errors import ConfigError
from daemon.settings import load_settings, parse_settings
from tests.conftest import REPO


def _config() -> dict:
    return tomllib.loads((REPO / "config.toml").read_text())


def test_repository_config_loads(settings):
    assert settings.pad.disc_radius == pytest.approx(0.390)
    assert settings.pad.arrow_distance == pytest.approx(0.300)
    inner = settings.pad.h_inner_corners
    # SPEC §2: D_LONG (along y) and D_SHORT (along x) between inner corners.
    assert inner[0, 1] - inner[1, 1] == pytest.approx(0.120)
    assert inner[0, 0] - inner[3, 0] == pytest.approx(0.040)
    cam = settings.camera("sim")
    assert cam.fx == pytest.approx(374.67)
    # Image up = body forward: y_C (image down) is body backwards.
    assert np.allclose(cam.r_bc @ [0, 1, 0], [-1, 0, 0])


def test_bad_value_names_the_key():
    data = _config()
    data["pad"]["disc_radius"] = -1
    with pytest.raises(ConfigError, match=r"pad\.disc_radius"):
        parse_settings(data)


def test_unknown_key_is_rejected():
    data = _config()
    data["pad"]["disk_radius"] = 0.4
    with pytest.raises(ConfigError, match=r"pad\.disk_radius"):
        parse_settings(data)


def test_unknown_camera_profile():
    with pytest.raises(ConfigError, match="unknown camera profile 'nope'"):
        load_settings(REPO / "config.toml").camera("nope")


def test_malformed_toml(tmp_path):
    bad = tmp_path / "config.toml"
    bad.write_text("[pad\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_settings(bad)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_settings(tmp_path / "absent.toml")
