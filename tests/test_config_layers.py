"""Layered settings: shipped defaults ← the user's file ← HELIDECK_* variables ← --set, each value's source known."""

from __future__ import annotations

import pytest

from daemon.errors import ConfigError
from daemon.settings import load_settings, resolve_settings, settings_from_text
from tests.conftest import shipped_settings

DEFAULTS = shipped_settings()


def _file(tmp_path, text: str, name: str = "user.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_file_with_one_key_is_a_whole_configuration(tmp_path):
    path = _file(tmp_path, "[control]\nrate_hz = 40\n")
    resolved = resolve_settings(path, environ={}, overrides=())
    assert resolved.settings.control.rate_hz == 40.0
    assert resolved.settings.control.x == DEFAULTS.control.x and resolved.settings.pad == DEFAULTS.pad
    assert resolved.sources[("control", "rate_hz")] == str(path)
    assert resolved.sources[("control", "stick_speed")] == "default"
    assert resolved.layers == ("default", str(path))


def test_tables_merge_key_by_key_down_to_inline_tables(tmp_path):
    path = _file(tmp_path, "[control.autonomous]\nx = { ki = 0.5 }\n\n[cameras.sim]\nfx = 400.0\n")
    settings = load_settings(path, environ={}, overrides=())
    assert settings.control.autonomous.x.ki == 0.5
    assert settings.control.autonomous.x.kp == DEFAULTS.control.autonomous.x.kp
    assert settings.camera("sim").fx == 400.0 and settings.camera("sim").offset == DEFAULTS.camera("sim").offset


def test_a_user_file_may_add_named_profiles(tmp_path):
    profile = "\n".join(f"{colour} = {{ h = [0, 360], s = [0, 100], v = [0, 100] }}" for colour in ("green", "orange", "white"))
    camera = "\n".join(line for line in (
        "width = 320", "height = 180", "fx = 187.0", "fy = 187.0", "cx = 160.0", "cy = 90.0", "offset = [0.0, 0.0, 0.0]",
        "distortion = []", "rotation_columns = [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]"))
    path = _file(tmp_path, f"[vision]\nprofile = \"deck\"\n\n[vision.hsv_profiles.deck]\n{profile}\n\n[cameras.small]\n{camera}\n")
    settings = load_settings(path, environ={}, overrides=())
    assert settings.vision.profile == "deck" and set(settings.vision.hsv_profiles) == {"sim", "indoor", "outdoor", "deck"}
    assert settings.camera("small").width == 320 and "sim" in settings.cameras


def test_an_incomplete_new_profile_names_what_it_lacks(tmp_path):
    path = _file(tmp_path, "[cameras.small]\nwidth = 320\n")
    with pytest.raises(ConfigError, match=rf"{path}: key 'cameras\.small\.height': Field required"):
        load_settings(path, environ={}, overrides=())


def test_a_misspelt_key_is_one_line_naming_the_nearest_valid_key(tmp_path):
    path = _file(tmp_path, "[pad]\ndisk_radius = 0.4\n")
    with pytest.raises(ConfigError) as caught:
        load_settings(path, environ={}, overrides=())
    assert str(caught.value) == f"{path}: key 'pad.disk_radius': unknown key; did you mean 'pad.disc_radius'?"


def test_a_key_in_the_wrong_table_points_to_the_right_one(tmp_path):
    path = _file(tmp_path, "[control]\nbattery_land_percent = 12\n")
    with pytest.raises(ConfigError, match=r"'control\.battery_land_percent': unknown key; did you mean 'safety\.battery_land_percent'\?"):
        load_settings(path, environ={}, overrides=())


def test_an_unknown_key_with_no_near_match_lists_its_table(tmp_path):
    path = _file(tmp_path, "[sim.video]\nbitrate = 4\n")
    with pytest.raises(ConfigError, match=r"'sim\.video\.bitrate': unknown key; \[sim\.video\] has: fps, idr_interval_s"):
        load_settings(path, environ={}, overrides=())


def test_each_unknown_key_gets_its_own_line(tmp_path):
    path = _file(tmp_path, "[pad]\ndisk_radius = 0.4\n\n[contrl]\nrate_hz = 40\n")
    with pytest.raises(ConfigError) as caught:
        load_settings(path, environ={}, overrides=())
    lines = str(caught.value).splitlines()
    assert len(lines) == 2 and "'pad.disk_radius'" in lines[0] and "did you mean 'control'?" in lines[1]


def test_a_bad_value_names_its_key_and_the_file_it_came_from(tmp_path):
    path = _file(tmp_path, "[pad]\ndisc_radius = -1\n")
    with pytest.raises(ConfigError, match=rf"^{path}: key 'pad\.disc_radius': Input should be greater than 0$"):
        load_settings(path, environ={}, overrides=())


def test_a_table_rule_broken_by_a_user_value_blames_that_layer(tmp_path):
    path = _file(tmp_path, "[safety]\nnavdata_land_s = 0.1\n")
    with pytest.raises(ConfigError, match=rf"^{path}: key 'safety': .*navdata_land_s must be longer"):
        load_settings(path, environ={}, overrides=())


def test_environment_variables_override_the_file(tmp_path):
    path = _file(tmp_path, "[control]\nrate_hz = 40\n")
    environ = {"HELIDECK_CONTROL__RATE_HZ": "50", "HELIDECK_CONTROL__SETPOINT_MAX": "[4.0, 4.0, 8.0]",
               "HELIDECK_WEB__HOST": "0.0.0.0", "HELIDECK_DAEMON__VISION_WORKER__ANNOTATE": "false",
               "HELIDECK_CONFIG": "ignored-when-a-path-is-given", "HELIDECK_SHARED": "/not/a/setting"}
    resolved = resolve_settings(path, environ=environ, overrides=())
    settings = resolved.settings
    assert settings.control.rate_hz == 50.0 and settings.control.setpoint_max == (4.0, 4.0, 8.0)
    assert settings.web.host == "0.0.0.0" and settings.daemon.vision_worker.annotate is False
    assert resolved.sources[("control", "rate_hz")] == "HELIDECK_CONTROL__RATE_HZ"


def test_text_settings_from_the_environment_are_taken_as_written():
    token = "1234567890123456"  # TOML would read an integer
    settings = load_settings(environ={"HELIDECK_WEB__TOKEN": token, "HELIDECK_RECORDER__DIRECTORY": "/var/log/helideck"}, overrides=())
    assert settings.web.token == token and settings.recorder.directory == "/var/log/helideck"


def test_a_misspelt_environment_variable_is_named():
    with pytest.raises(ConfigError, match=r"^HELIDECK_CONTROL__RATE_HX: key 'control\.rate_hx': unknown key; did you mean 'control\.rate_hz'\?$"):
        load_settings(environ={"HELIDECK_CONTROL__RATE_HX": "40"}, overrides=())


def test_a_bad_environment_value_names_the_variable():
    with pytest.raises(ConfigError, match=r"^HELIDECK_CONTROL__RATE_HZ: key 'control\.rate_hz': Input should be a valid number"):
        load_settings(environ={"HELIDECK_CONTROL__RATE_HZ": "fast"}, overrides=())


def test_the_command_line_overrides_everything(tmp_path):
    path = _file(tmp_path, "[control]\nrate_hz = 40\n")
    resolved = resolve_settings(path, environ={"HELIDECK_CONTROL__RATE_HZ": "50"},
                                overrides=["control.rate_hz=60", "vision.profile=indoor", "control.rate_hz=70"])
    assert resolved.settings.control.rate_hz == 70.0 and resolved.settings.vision.profile == "indoor"
    assert resolved.sources[("control", "rate_hz")] == "command line"


@pytest.mark.parametrize("assignment, message", [
    ("control.rate_hz", r"--set 'control\.rate_hz': write KEY=VALUE"),
    ("control..rate_hz=4", r"'control\.\.rate_hz' is not a key"),
    ("control.rate_hz=-4", r"^command line: key 'control\.rate_hz': Input should be greater than 0$"),
])
def test_a_bad_command_line_assignment_is_named(assignment, message):
    with pytest.raises(ConfigError, match=message):
        load_settings(environ={}, overrides=[assignment])


def test_the_user_file_is_found_by_variable_or_in_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_settings(environ={}, overrides=()).layers == ("default",)  # no ./config.toml: defaults alone
    _file(tmp_path, "[control]\nrate_hz = 41\n", "config.toml")
    assert load_settings(environ={}, overrides=()).control.rate_hz == 41.0
    other = _file(tmp_path, "[control]\nrate_hz = 42\n", "other.toml")
    assert load_settings(environ={"HELIDECK_CONFIG": str(other)}, overrides=()).control.rate_hz == 42.0
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_settings(environ={"HELIDECK_CONFIG": str(tmp_path / "absent.toml")}, overrides=())


def test_a_saved_file_is_checked_over_the_defaults():
    assert settings_from_text("[vision]\nprofile = \"indoor\"\n", "saved.toml").vision.profile == "indoor"
    with pytest.raises(ConfigError, match=r"^saved\.toml: key 'vision'.*profile 'nope' is not among hsv_profiles"):
        settings_from_text("[vision]\nprofile = \"nope\"\n", "saved.toml")
