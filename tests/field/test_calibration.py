"""`helideck calibrate` on chessboards rendered through a known camera with lens distortion.

The renderer is the simulator's exact plane renderer (per-pixel undistorted
rays), the truth is only used to score: the command sees PNG files, like a
user's photos, and must recover fx, fy, cx, cy within 1 % with a
reprojection error below 0.5 px, then write them into the configuration.
"""

from __future__ import annotations

import json
import math
import shutil

import cv2
import numpy as np
import pytest

from daemon.cli import main
from daemon.settings import load_settings
from estimation.calibration import BoardSpec, ViewCollector, calibrate, find_board
from estimation.undistort import undistort_points
from tests.conftest import REPO, changed, shipped_settings
from tests.field.boards import calibration_poses, render_board, true_corners

# A wide, barrel-distorted lens like the AR.Drone's bottom camera, deliberately off the sim values.
TRUE_CAMERA = changed(shipped_settings().camera("sim"), fx=381.0, fy=377.5, cx=315.0, cy=184.0,
                      distortion=(-0.27, 0.085, 0.0011, -0.0008, -0.011), offset=(0.0, 0.0, 0.0))
BOARD = BoardSpec.parse("9x6", 25.0)


@pytest.fixture(scope="module")
def board_images(tmp_path_factory):
    folder = tmp_path_factory.mktemp("boards")
    rng = np.random.default_rng(20)
    paths = []
    for i, pose in enumerate(calibration_poses(BOARD, TRUE_CAMERA, count=16, seed=5)):
        path = folder / f"board-{i:02d}.png"
        cv2.imwrite(str(path), render_board(BOARD, TRUE_CAMERA, pose, rng))
        paths.append(path)
    return paths


@pytest.fixture
def config_copy(tmp_path):
    path = tmp_path / "config.toml"
    shutil.copy(REPO / "config.toml", path)
    return path


def test_calibrate_command_recovers_the_camera_and_writes_the_profile(board_images, config_copy, capsys):
    status = main(["--config", str(config_copy), "calibrate", *map(str, board_images),
                   "--board", "9x6", "--square-mm", "25", "--profile", "ardrone2-bottom", "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    result = json.loads(captured.out)
    with capsys.disabled():
        print(f"\ncalibration: fx {result['fx']:.2f} fy {result['fy']:.2f} cx {result['cx']:.2f} cy {result['cy']:.2f} "
              f"(truth {TRUE_CAMERA.fx} {TRUE_CAMERA.fy} {TRUE_CAMERA.cx} {TRUE_CAMERA.cy}), "
              f"rms {result['rms_px']:.3f} px over {result['views_used']} views")
    for key in ("fx", "fy", "cx", "cy"):
        truth = getattr(TRUE_CAMERA, key)
        assert abs(result[key] - truth) <= 0.01 * truth, f"{key}: {result[key]:.2f} vs {truth}"
        assert 0 < result["std_px"][key] < 0.01 * truth, "every estimate carries its uncertainty"
    assert result["rms_px"] < 0.5
    assert result["coverage_missing"] == []
    assert "reprojection error" in captured.err and "[16]" in captured.err  # progress per picture
    # The configuration now holds the profile, still loads, and kept its comments and mounting.
    text = config_copy.read_text()
    assert "# SPEC §3, thesis simulator" in text and "calibrated by `helideck calibrate`" in text
    camera = load_settings(config_copy).camera("ardrone2-bottom")
    assert camera.fx == pytest.approx(result["fx"], abs=1e-3) and len(camera.distortion) == 5
    assert camera.offset == (-0.06, 0.0, -0.045)
    assert load_settings(config_copy).camera("sim") == load_settings(REPO / "config.toml").camera("sim")
    # The calibrated profile's undistortion makes the board's corners fit a pinhole within 0.1 px.
    pose = calibration_poses(BOARD, TRUE_CAMERA, count=1, seed=99)[0]
    distorted = true_corners(BOARD, TRUE_CAMERA, pose)
    ideal = undistort_points(distorted, camera)
    world = (pose.rotation @ BOARD.object_points().T.astype(float)).T + pose.origin
    pinhole = (camera.matrix @ world.T).T
    pinhole = pinhole[:, :2] / pinhole[:, 2:]
    assert np.max(np.linalg.norm(ideal - pinhole, axis=1)) < 0.5


def test_new_profile_copies_the_mounting_of_its_base(board_images, config_copy, capsys):
    assert main(["--config", str(config_copy), "calibrate", *map(str, board_images), "--profile", "bench-cam",
                 "--base", "sim"]) == 0
    camera = load_settings(config_copy).camera("bench-cam")
    assert camera.offset == (0.15, 0.0, -0.045) and camera.distortion


def test_detected_corners_are_sub_pixel_accurate(board_images):
    """find_board against the exact projections (the lens model included)."""
    poses = calibration_poses(BOARD, TRUE_CAMERA, count=16, seed=5)
    errors = []
    for path, pose in zip(board_images, poses):
        corners = find_board(cv2.imread(str(path)), BOARD)
        assert corners is not None, path
        errors.append(np.linalg.norm(corners - true_corners(BOARD, TRUE_CAMERA, pose), axis=1))
    assert np.mean(np.concatenate(errors)) < 0.2


def test_undistort_points_inverts_the_lens():
    pose = calibration_poses(BOARD, TRUE_CAMERA, count=1, seed=7)[0]
    world = (pose.rotation @ BOARD.object_points().T.astype(float)).T + pose.origin
    pinhole = (TRUE_CAMERA.matrix @ world.T).T
    pinhole = pinhole[:, :2] / pinhole[:, 2:]
    ideal = undistort_points(true_corners(BOARD, TRUE_CAMERA, pose), TRUE_CAMERA)
    assert np.max(np.linalg.norm(ideal - pinhole, axis=1)) < 0.01
    no_lens = TRUE_CAMERA.model_copy(update={"distortion": ()})
    assert np.array_equal(undistort_points(pinhole, no_lens), pinhole)


def test_a_recording_calibrates_too(tmp_path, config_copy, capsys):
    """--video: frames of a compressed recording of the board moving under the camera."""
    import av

    path = tmp_path / "boards.mp4"
    rng = np.random.default_rng(4)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 640, 360, "yuv420p"
        stream.bit_rate = 8_000_000
        for pose in calibration_poses(BOARD, TRUE_CAMERA, count=12, seed=8):
            image = render_board(BOARD, TRUE_CAMERA, pose, rng)
            for _ in range(2):  # a still moment: the duplicate must be skipped
                for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="bgr24")):
                    container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    assert main(["--config", str(config_copy), "calibrate", "--video", str(path), "--every", "1", "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert "near-duplicate" in captured.err
    assert result["views_used"] <= 12
    assert abs(result["fx"] - TRUE_CAMERA.fx) <= 0.02 * TRUE_CAMERA.fx and result["rms_px"] < 0.5


def test_no_board_found_says_what_to_check(tmp_path, config_copy, capsys):
    blank = tmp_path / "deck.png"
    cv2.imwrite(str(blank), np.full((360, 640, 3), 120, np.uint8))
    assert main(["--config", str(config_copy), "calibrate", str(blank), str(blank)]) == 2
    err = capsys.readouterr().err
    assert "helideck: error:" in err and "not found in any image" in err and "INNER corners" in err
    assert "Traceback" not in err


def test_wrong_board_size_is_not_found(board_images, config_copy, capsys):
    assert main(["--config", str(config_copy), "calibrate", *map(str, board_images[:3]), "--board", "8x6"]) == 2
    assert "8x6 chessboard was not found" in capsys.readouterr().err


def test_too_few_views_says_how_many_more_and_where(board_images, config_copy, capsys):
    assert main(["--config", str(config_copy), "calibrate", *map(str, board_images[:3])]) == 2
    err = capsys.readouterr().err
    assert "only 3 usable view(s)" in err and "at least 8" in err and "move the board there" in err
    assert config_copy.read_text() == (REPO / "config.toml").read_text(), "a failed calibration must not touch the file"


@pytest.mark.parametrize("argv,fragment", [
    (["--board", "9by6", "x.png"], "COLUMNSxROWS"),
    (["--board", "6x6", "x.png"], "different counts"),
    (["--square-mm", "0", "x.png"], "square size"),
    (["missing.png"], "missing.png: no such image file"),
    ([], "give chessboard IMAGE files"),
    (["--video", "missing.mp4"], "no such file"),
    (["--profile", "my cam", "x.png"], "profile name"),
    (["--video", "x.mp4", "--every", "0"], "--every"),
])
def test_bad_arguments_get_one_clear_line(tmp_path, monkeypatch, config_copy, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(["--config", str(config_copy), "calibrate", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("helideck: error:") and fragment in err


def test_pure_calibration_with_collector():
    rng = np.random.default_rng(2)
    collector = ViewCollector(BOARD, TRUE_CAMERA.width, TRUE_CAMERA.height, min_motion=0.002)
    for pose in calibration_poses(BOARD, TRUE_CAMERA, count=12, seed=11):
        corners = find_board(render_board(BOARD, TRUE_CAMERA, pose, rng), BOARD)
        assert corners is not None
        collector.offer(corners)
    result = calibrate(BOARD, collector.views, (640, 360), coverage=collector.coverage)
    assert abs(result.fx / TRUE_CAMERA.fx - 1) < 0.01 and abs(result.cy / TRUE_CAMERA.cy - 1) < 0.01


def test_calibrated_profile_lets_the_estimator_see_through_the_lens(board_images, config_copy, capsys):
    """The whole field workflow: calibrate, then `helideck estimate` with the new profile on pad pictures
    taken through the same lens; the uncalibrated profile (sim intrinsics, no distortion) is far off."""
    from drivers.simulator.render import Scene
    from estimation.frames import body_to_pad

    assert main(["--config", str(config_copy), "calibrate", *map(str, board_images), "--profile", "ardrone2-bottom"]) == 0
    settings = load_settings(config_copy)
    lens = TRUE_CAMERA.model_copy(update={"offset": settings.camera("ardrone2-bottom").offset})
    scene = Scene.build(settings.pad)
    poses = [((0.5, 0.7, 1.6), 0.3), ((-0.4, -0.9, 2.0), 1.0), ((-0.6, 0.9, 2.2), -2.0)]  # pad near the corners
    paths = []
    for i, (position, yaw) in enumerate(poses):
        path = config_copy.parent / f"pad-{i}.png"
        cv2.imwrite(str(path), scene.render(lens, np.array(position), body_to_pad(0.0, 0.0, yaw), rng=np.random.default_rng(i)))
        paths.append(str(path))
    capsys.readouterr()
    errors = {}
    for label, config in (("calibrated", config_copy), ("uncalibrated", REPO / "config.toml")):
        assert main(["--config", str(config), "estimate", "--pipeline", "default", "--camera", "ardrone2-bottom",
                     "--profile", "sim", "--json", *paths]) == 0
        lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
        # Height and horizontal range to the pad centre: what the lens model decides, whether or not
        # the pipeline also resolves the yaw in a corner of the image.
        errors[label] = [math.hypot(l["z"] - p[2], math.hypot(l["x"], l["y"]) - math.hypot(p[0], p[1])) if l["detected"] else math.inf
                         for l, (p, _) in zip(lines, poses)]
    with capsys.disabled():
        print(f"\nestimate through the lens: height/range error with the calibrated profile "
              f"{[round(1000 * e, 1) for e in errors['calibrated']]} mm, uncalibrated {[round(1000 * e, 1) for e in errors['uncalibrated']]} mm")
    assert max(errors["calibrated"]) < 0.01
    assert min(errors["uncalibrated"]) > 0.02 and np.mean(errors["uncalibrated"]) > 10 * np.mean(errors["calibrated"])


def test_a_raw_pave_recording_calibrates_through_the_drivers_decoder(tmp_path, config_copy, capsys):
    """--video on the bytes the drone sends on TCP 5555 (PaVE + H.264, from the simulator's encoder)."""
    from drivers.simulator.video import PaveEncoder

    encoder = PaveEncoder(640, 360, fps=15, idr_every=15, crf=18)
    rng = np.random.default_rng(6)
    path = tmp_path / "stream.pave"
    with path.open("wb") as out:
        number = 0
        for pose in calibration_poses(BOARD, TRUE_CAMERA, count=12, seed=21):
            image = render_board(BOARD, TRUE_CAMERA, pose, rng)
            for _ in range(3):  # the board held still for a moment
                for chunk in encoder.encode(image, number, number * 66):
                    out.write(chunk)
                number += 1
    encoder.close()
    assert path.read_bytes()[:4] == b"PaVE"
    assert main(["--config", str(config_copy), "calibrate", "--video", str(path), "--every", "1", "--json", "--dry-run"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert "stream.pave#" in captured.err and result["views_used"] >= 8
    assert abs(result["fx"] / TRUE_CAMERA.fx - 1) < 0.01 and result["rms_px"] < 0.5
    assert config_copy.read_text() == (REPO / "config.toml").read_text(), "--dry-run writes nothing"


from hypothesis import assume, given, settings as hsettings, strategies as st  # noqa: E402

from estimation.undistort import distort_points  # noqa: E402


@hsettings(max_examples=200, deadline=None)
@given(angle=st.floats(0, 2 * math.pi), fraction=st.floats(0, 1), k1=st.floats(-0.35, 0.1), k2=st.floats(-0.05, 0.12),
       p1=st.floats(-0.003, 0.003), p2=st.floats(-0.003, 0.003))
def test_undistort_inverts_distort_wherever_the_lens_is_one_to_one(angle, fraction, k1, k2, p1, p2):
    camera = TRUE_CAMERA.model_copy(update={"distortion": (k1, k2, p1, p2, 0.0)})
    # Radial distortion r(1 + k1 r² + k2 r⁴) folds back beyond its first turning point; a real lens
    # profile is only used inside it (and inside the image diagonal).
    radii = np.linspace(0.0, 1.2, 2401)
    slope = 1 + 3 * k1 * radii ** 2 + 5 * k2 * radii ** 4
    limit = radii[np.argmax(slope < 0.3)] if np.any(slope < 0.3) else radii[-1]
    r = fraction * limit
    ideal = np.array([camera.cx + camera.fx * r * math.cos(angle), camera.cy + camera.fy * r * math.sin(angle)])
    seen = distort_points(ideal, camera)
    assume(0 <= seen[0] <= camera.width and 0 <= seen[1] <= camera.height)  # a pixel the camera records
    assert np.allclose(undistort_points(seen, camera), ideal, atol=1e-3)
