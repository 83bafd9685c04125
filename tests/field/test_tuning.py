"""Colour tuning: a profile suggested from one click on hazy pictures restores detection on them.

Haze (Koschmieder's airlight blend) washes the pad's colours out the way the
thesis saw outdoors; the simulator profile then finds nothing. The user's
click is simulated by projecting a point of the green disc (a person would
simply click on the green).
"""

from __future__ import annotations

import json
import shutil
import tomllib

import cv2
import numpy as np
import pytest

from daemon.cli import main
from daemon.settings import load_settings
from estimation.pipeline import DefaultPipeline
from estimation.tuning import TuningError, suggest_profile
from tests.conftest import REPO
from tests.field.scenes import HOVER_POSES, haze, pixel_of, render_pose

HAZE = 0.55
GREEN_POINT = (0.0, 0.33)  # between the ring and the disc's edge


@pytest.fixture(scope="module")
def world():
    from drivers.simulator.render import Scene

    settings = load_settings(REPO / "config.toml")
    return settings, Scene.build(settings.pad), settings.camera("sim")


@pytest.fixture(scope="module")
def hazy_pictures(world, tmp_path_factory):
    settings, scene, camera = world
    rng = np.random.default_rng(17)
    folder = tmp_path_factory.mktemp("hazy")
    paths = []
    for i, pose in enumerate(HOVER_POSES):
        path = folder / f"hazy-{i}.png"
        cv2.imwrite(str(path), haze(render_pose(scene, camera, pose, rng), HAZE))
        paths.append(path)
    return paths


@pytest.fixture
def config_copy(tmp_path):
    path = tmp_path / "config.toml"
    shutil.copy(REPO / "config.toml", path)
    return path


def test_saved_profile_restores_detection_in_haze(world, hazy_pictures, config_copy, capsys):
    settings, _, camera = world
    click = pixel_of(camera, HOVER_POSES[0], GREEN_POINT)
    # The thesis pipeline uses its thresholds as given (no adaptation), so before/after is the profile's doing.
    status = main(["--config", str(config_copy), "tune", *map(str, hazy_pictures), "--base", "sim", "--compare", "sim", "--pipeline", "thesis",
                   "--click", f"{click[0]},{click[1]}", "--save", "haze", "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    report = json.loads(captured.out)
    before, after = report["suggested"]["before"], report["suggested"]
    with capsys.disabled():
        print(f"\ntuning in haze (thesis pipeline): availability before (profile sim) {before['detected']}/{before['total']}, "
              f"after (tuned) {after['detected']}/{after['total']}")
    assert "availability before: sim" in captured.err
    assert before["detected"] <= 1, "the scenario must actually defeat the simulator profile"
    assert after["detected"] == after["total"] == len(HOVER_POSES)
    # The profile is in the configuration and, selected there, the default pipeline finds the pad where it really is.
    tuned = load_settings(config_copy)
    assert "haze" in tuned.vision.hsv_profiles and "tuned by `helideck tune`" in config_copy.read_text()
    for path, (position, _) in zip(hazy_pictures, HOVER_POSES):
        result = DefaultPipeline(tuned.pad, camera, tuned.vision.hsv_profiles["haze"], tuned.vision.default).process(cv2.imread(str(path)))
        assert result.estimate is not None
        est = np.array([result.estimate.x, result.estimate.y, result.estimate.z])
        assert np.linalg.norm(est - np.array(position)) < 0.05 * position[2] + 0.02


def test_availability_is_printed_per_profile(hazy_pictures, config_copy, capsys):
    assert main(["--config", str(config_copy), "tune", *map(str, hazy_pictures[:2])]) == 0
    err = capsys.readouterr().err
    for name in ("sim", "indoor", "outdoor"):
        assert f"profile {name}: pad found in" in err


def test_suggestion_in_normal_light_keeps_detection_and_tight_boxes(world):
    settings, scene, camera = world
    rng = np.random.default_rng(3)
    image = render_pose(scene, camera, HOVER_POSES[1], rng)
    suggestion = suggest_profile(image, pixel_of(camera, HOVER_POSES[1], GREEN_POINT), settings.pad, settings.tuning)
    profile = suggestion.profile
    # The boxes sit around SPEC's colours (green H 120°, orange H 35°), not across each other.
    assert profile.green.h[0] < 120 < profile.green.h[1] and profile.green.h[1] - profile.green.h[0] < 60
    assert profile.orange.h[0] < 35 < profile.orange.h[1] and profile.orange.h[1] < profile.green.h[0]
    assert profile.white.s[1] < profile.green.s[0]
    for pose in HOVER_POSES:
        result = DefaultPipeline(settings.pad, camera, profile, settings.vision.default).process(render_pose(scene, camera, pose, rng))
        assert result.estimate is not None


def test_click_off_the_pad_is_refused_with_advice(world, hazy_pictures, config_copy, capsys):
    settings, _, camera = world
    image = cv2.imread(str(hazy_pictures[0]))
    with pytest.raises(TuningError, match="image border|not round"):
        suggest_profile(image, (3, 3), settings.pad, settings.tuning)
    with pytest.raises(TuningError, match="between the orange ring and the disc's edge"):
        suggest_profile(image, pixel_of(camera, HOVER_POSES[0], (0.15, 0.15)), settings.pad, settings.tuning)  # inside the ring
    with pytest.raises(TuningError, match="outside"):
        suggest_profile(image, (5000, 3), settings.pad, settings.tuning)
    assert main(["--config", str(config_copy), "tune", str(hazy_pictures[0]), "--click", "3,3", "--save", "x"]) == 2
    err = capsys.readouterr().err
    assert "helideck: error:" in err and "click on the pad's green disc" in err
    assert config_copy.read_text() == (REPO / "config.toml").read_text()


@pytest.mark.parametrize("argv,fragment", [
    ([], "give pictures of the pad"),
    (["x.png", "--click", "12"], "write the pixel as X,Y"),
    (["x.png", "--save", "a"], "--save needs --click"),
    (["x.png", "--click", "1,1", "--save", "bad name!"], "profile name"),
    (["x.png", "--base", "nope"], "no such profile"),
    (["x.png", "--compare", "sim,nope"], "unknown profile(s) nope"),
    (["--drone", "127.0.0.1", "--seconds", "-1"], "--seconds"),
    (["x.png", "--click", "1,1", "--click-image", "3"], "there are 1 picture(s)"),
    (["missing.png"], "no such image file"),
])
def test_bad_arguments_get_one_clear_line(tmp_path, monkeypatch, config_copy, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)
    cv2.imwrite("x.png", np.full((36, 64, 3), 90, np.uint8))
    assert main(["--config", str(config_copy), "tune", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("helideck: error:") and fragment in err


@pytest.mark.parametrize("lighting", ["glare", "dark", "low sun"])
def test_suggestion_follows_shading_across_the_disc(world, lighting):
    """Sun glare and a low sun shade the disc unevenly: the fill must still cover it and the boxes work."""
    import math

    from drivers.simulator.render import Lighting
    from estimation.pipeline import ThesisPipeline

    settings, scene, camera = world
    light = {"glare": Lighting(glare=120.0, glare_radius_px=150.0), "dark": Lighting(exposure=0.35),
             "low sun": Lighting(sun_elevation_rad=math.radians(15.0), exposure=0.9)}[lighting]
    rng = np.random.default_rng(8)
    poses = HOVER_POSES[:3]
    images = [render_pose(scene, camera, pose, rng, lighting=light) for pose in poses]
    suggestion = suggest_profile(images[0], pixel_of(camera, poses[0], GREEN_POINT), settings.pad, settings.tuning)
    # The flood reached most of the outer green annulus (not stopped half-way by the shading).
    r = settings.pad
    annulus_m2 = math.pi * (r.disc_radius ** 2 - (r.ring_radius + r.ring_width / 2) ** 2)
    px_per_m = camera.fx / (poses[0][0][2] + 0.045)
    assert np.count_nonzero(suggestion.disc_mask) > 0.8 * annulus_m2 * px_per_m ** 2
    found = [ThesisPipeline(r, camera, suggestion.profile, settings.vision.thesis).process(image).estimate is not None for image in images]
    assert all(found), found


def test_a_save_without_a_settings_file_creates_one_holding_only_the_profile(world, hazy_pictures, tmp_path, monkeypatch, capsys):
    _, _, camera = world
    monkeypatch.chdir(tmp_path)  # no ./config.toml here, no --config: the shipped defaults alone
    monkeypatch.delenv("HELIDECK_CONFIG", raising=False)
    click = pixel_of(camera, HOVER_POSES[0], GREEN_POINT)
    status = main(["tune", str(hazy_pictures[0]), "--base", "sim", "--compare", "sim", "--click", f"{click[0]},{click[1]}", "--save", "haze"])
    assert status == 0, capsys.readouterr().err
    saved = tomllib.loads((tmp_path / "config.toml").read_text(encoding="utf-8"))
    assert list(saved) == ["vision"] and list(saved["vision"]) == ["hsv_profiles"] and list(saved["vision"]["hsv_profiles"]) == ["haze"]
    layered = load_settings(environ={}, overrides=())  # ./config.toml over the shipped defaults
    assert set(layered.vision.hsv_profiles) == {"sim", "indoor", "outdoor", "haze"}
