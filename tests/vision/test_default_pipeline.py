"""The default pipeline pinned on rendered frames at known poses: level, tilted, partial, rotated, and no pad."""

from __future__ import annotations

import math
import pickle

import cv2
import numpy as np
import pytest

from drivers.simulator.render import CameraEffects, Lighting, Occluder
from estimation.frames import body_to_pad
from estimation.hsv import segment, to_hsv
from estimation.pipeline import build_pipeline
from estimation.pose import project_pad_points
from tests.vision.conftest import jpeg, nearest_pose, yaw_error_deg


def check(result, x, y, z, yaw_deg, tol_m, tol_yaw_deg=0.5):
    est = result.estimate
    assert est is not None, result.note
    assert abs(est.x - x) < tol_m and abs(est.y - y) < tol_m and abs(est.z - z) < tol_m, (est.x, est.y, est.z)
    assert est.yaw is not None, "yaw must be available"
    assert abs(yaw_error_deg(est.yaw, yaw_deg)) < tol_yaw_deg
    cov = est.covariance
    assert cov.shape == (4, 4) and np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    return est


def check_ambiguous(result, x, y, z, yaw_deg, tol_m, tol_yaw_deg=0.5):
    """The frame shows the yaw modulo 180° only: no pad-frame x, y or yaw, and both half-turns, one of them the truth."""
    est = result.estimate
    assert est is not None, result.note
    assert est.kind == "ambiguous" and est.x is None and est.y is None and est.yaw is None
    assert abs(est.z - z) < tol_m
    assert len(est.hypotheses) == 2
    assert abs(abs(yaw_error_deg(est.hypotheses[0].yaw, math.degrees(est.hypotheses[1].yaw))) - 180.0) < 1e-6
    right = min(est.hypotheses, key=lambda h: abs(yaw_error_deg(h.yaw, yaw_deg)))
    wrong = est.hypotheses[1] if right is est.hypotheses[0] else est.hypotheses[0]
    check(type(result)(right, result.per_method, result.features, result.pipeline, result.method), x, y, z, yaw_deg, tol_m, tol_yaw_deg)
    assert abs(abs(yaw_error_deg(wrong.yaw, yaw_deg)) - 180.0) < tol_yaw_deg
    return est


@pytest.mark.parametrize("z", [0.5, 1.0, 2.0, 5.0, 10.0])
def test_level_hover_every_height(render, navdata_tilt_pipeline, z):
    image, attitude = render(0.0, 0.0, z, yaw_deg=30.0, seed=int(z * 10))
    est = check(navdata_tilt_pipeline.process(image, attitude, 1.0), 0.0, 0.0, z, 30.0, max(0.003, 0.002 * z), 1.0)
    assert est.timestamp == 1.0
    assert "ellipse" in est.methods


@pytest.mark.parametrize("roll, pitch, z", [(10.0, 0.0, 1.0), (-10.0, 5.0, 3.0), (0.0, -10.0, 2.0), (7.0, 10.0, 5.0)])
def test_tilt_is_compensated_from_the_attitude(render, navdata_tilt_pipeline, settings, camera, roll, pitch, z):
    # Put the pad in view despite the tilt: the body is offset the way the tilt looks.
    x, y = -z * math.tan(math.radians(pitch)) * 0.8, z * math.tan(math.radians(roll)) * 0.8
    image, attitude = render(x, y, z, roll, pitch, yaw_deg=-40.0, seed=3)
    check(navdata_tilt_pipeline.process(image, attitude, 0.0), x, y, z, -40.0, max(0.004, 0.002 * z), 1.0)
    # The same frame read as if level is wrong by about z·tan(tilt): the tilt compensation is what fixes it.
    level = build_pipeline("default", settings.vision, settings.pad, camera).process(image, (0.0, 0.0), 0.0).estimate
    assert level is not None
    # Read as level, the pad's place relative to the body (which every kind of estimate reports) is wrong.
    c, s = math.cos(math.radians(-40.0)), math.sin(math.radians(-40.0))
    true_relative = (-(c * x + s * y), s * x - c * y)
    rel = level.relative_position_body
    assert math.hypot(rel[0] - true_relative[0], rel[1] - true_relative[1]) > 0.3 * z * math.tan(math.radians(max(abs(roll), abs(pitch))))


@pytest.mark.parametrize("yaw_deg", [-170.0, -100.0, 95.0, 178.0])
@pytest.mark.parametrize("z", [2.0, 6.0])
def test_full_circle_yaw(render, default_pipeline, yaw_deg, z):
    image, attitude = render(0.1, -0.1, z, 2.0, -1.0, yaw_deg=yaw_deg, seed=5)
    check(default_pipeline.process(image, attitude, 0.0), 0.1, -0.1, z, yaw_deg, max(0.004, 0.002 * z), 1.0)


def test_partial_view_at_0_3_m(render, default_pipeline):
    # Body behind the pad centre so the camera (0.15 m forward) looks at the H; the disc rim is out of view.
    # The arrow is out of view: the H alone shows the yaw modulo 180°, so both half-turns are reported.
    image, attitude = render(-0.15, 0.02, 0.3, yaw_deg=12.0, seed=7)
    est = check_ambiguous(default_pipeline.process(image, attitude, 0.0), -0.15, 0.02, 0.3, 12.0, 0.004, 0.5)
    assert est.methods == ("corners",)


def test_partial_view_tilted_at_0_3_m(render, default_pipeline):
    image, attitude = render(-0.17, 0.0, 0.3, 5.0, -4.0, yaw_deg=-8.0, seed=8)
    check_ambiguous(default_pipeline.process(image, attitude, 0.0), -0.17, 0.0, 0.3, -8.0, 0.006, 2.0)


@pytest.mark.parametrize("where", [(4.0, 2.5, 2.0), (-5.0, -3.0, 6.0), (30.0, 0.0, 5.0)])
def test_no_pad_in_view_reports_nothing(render, default_pipeline, where):
    image, attitude = render(*where, seed=11)
    result = default_pipeline.process(image, attitude, 0.0)
    assert result.estimate is None
    assert all(v is None for v in result.per_method.values())


def test_a_plain_green_disc_is_not_the_pad(render, default_pipeline, settings):
    image, attitude = render(0.0, 0.0, 2.0, seed=12)
    green = settings.pad.colours.green.to_bgr()
    # Paint the ring, arrow and H over with the disc's own green: a green circle is not our pad.
    centre_v = 180 + 374.67 * 0.15 / (2.0 - 0.045)
    cv2.circle(image, (320, int(round(centre_v))), int(374.67 * 0.32 / 1.955), green, -1)
    assert default_pipeline.process(image, attitude, 0.0).estimate is None


def test_empty_and_uniform_frames_report_nothing(default_pipeline):
    for image in (np.zeros((360, 640, 3), np.uint8), np.full((360, 640, 3), (0, 102, 0), np.uint8)):
        assert default_pipeline.process(image, (0.0, 0.0), 0.0).estimate is None


def test_estimate_is_consistent_with_its_covariance(render, rim_tilt_pipeline, navdata_tilt_pipeline, settings):
    image, attitude = render(0.05, 0.03, 3.0, 1.0, 2.0, yaw_deg=60.0, seed=13)
    est = rim_tilt_pipeline.process(image, attitude, 0.0).estimate
    err = np.array([est.x - 0.05, est.y - 0.03, est.z - 3.0])
    assert np.all(np.abs(err) < 5 * est.std[:3])
    # A tilt error moves the pad's apparent place by about z·σ_tilt: x/y's std carries the navdata's σ, or the
    # smaller one of its fusion with the rim's reading of the tilt, which is never below the rim's floor.
    navdata_only = navdata_tilt_pipeline.process(image, attitude, 0.0).estimate
    assert np.all(navdata_only.std[:2] > 0.9 * 3.0 * math.radians(settings.vision.default.attitude_sigma_deg))
    floor_shift = 3.0 * math.radians(settings.vision.default.rim_tilt.sigma_floor_deg) / math.sqrt(2)
    assert np.all(est.std[:2] > floor_shift) and np.all(est.std[:2] < navdata_only.std[:2])


def test_lighting_change_is_survived_and_learned(render, default_pipeline, settings):
    dark, attitude = render(0.0, 0.0, 2.0, yaw_deg=10.0, seed=14, lighting=Lighting(exposure=0.3, ambient=1.0))
    profile = settings.vision.hsv_profiles["sim"]
    # The thesis' fixed box loses most of the disc at this exposure...
    assert (segment(to_hsv(dark), profile.green) > 0).sum() < 2000
    # ...the default pipeline finds it again (the dim frame is brought to daylight brightness first) and
    # re-learns its green box from what it sees.
    for k in range(5):
        result = default_pipeline.process(dark, attitude, 0.05 * k)
        check(result, 0.0, 0.0, 2.0, 10.0, 0.006, 1.0)
    assert default_pipeline.learned.green != profile.green


def test_results_pickle_for_the_worker_process(render, default_pipeline):
    image, attitude = render(0.0, 0.0, 1.0, seed=15)
    result = default_pipeline.process(image, attitude, 2.5)
    again = pickle.loads(pickle.dumps(result))
    assert again.estimate.x == result.estimate.x and again.estimate.methods == result.estimate.methods
    pickle.loads(pickle.dumps(default_pipeline))


def test_annotation_draws_the_features(render, default_pipeline):
    from estimation.annotate import annotate

    image, attitude = render(0.0, 0.0, 1.0, yaw_deg=20.0, seed=16)
    result = default_pipeline.process(image, attitude, 0.0)
    drawn = annotate(image, result)
    assert drawn.shape == image.shape and drawn is not image
    assert np.count_nonzero(np.any(drawn != image, axis=2)) > 500
    # blue edge points where the disc rim is
    edge = result.features.edge_points[0]
    patch = drawn[int(edge[1]) - 1 : int(edge[1]) + 2, int(edge[0]) - 1 : int(edge[0]) + 2].reshape(-1, 3)
    assert any(tuple(p) == (255, 0, 0) for p in patch)


def test_border_inside_is_one_for_the_disc_itself_and_low_for_a_smaller_circle():
    from estimation.pipeline import border_inside

    params = np.array([0.5, 0.1, -0.2])  # scale, centre on the level plane; the disc's radius 0.39 m → 0.195
    angles = np.linspace(-0.5, 0.5, 20)
    border = params[1:] + 0.195 * np.column_stack((np.cos(angles), np.sin(angles)))  # on the rim: inside within tolerance
    assert border_inside(border, params, 0.39, 1e-3) == 1.0
    assert border_inside(border, params * (0.8, 1.0, 1.0), 0.39, 1e-3) == 0.0
    assert border_inside(np.zeros((0, 2)), params, 0.39, 1e-3) == 1.0


@pytest.mark.parametrize("corner", [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)])
def test_a_sliver_of_disc_in_a_corner_is_not_a_confident_height(render, default_pipeline, camera, corner):
    """At 10 m a few pixels of disc cut by a corner of the view fitted 30 m with σ 3.7 m: a short arc fits
    circles of many sizes. Reported or not, the height must be right within its σ."""
    z = 9.8
    for shift in (0.2, 0.3, 0.5, 0.7):
        # The pad centre shift × its radius beyond the corner of the view (along the diagonal), seen level from z.
        beyond = shift * 0.39 / z / math.sqrt(2.0)
        u = camera.cx + corner[0] * (camera.width / 2 + beyond * camera.fx)
        v = camera.cy + corner[1] * (camera.height / 2 + beyond * camera.fy)
        ray_c = np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0])
        ray_b = camera.r_bc @ ray_c
        lever = camera.offset_vector
        centre = -ray_b * ((z + lever[2]) / -ray_b[2])
        body = centre - lever
        image, attitude = render(body[0], body[1], z, seed=3)
        default_pipeline.reset()
        est = default_pipeline.process(jpeg(image, 70), attitude, 0.0).estimate
        if est is not None:
            assert abs(est.z - z) < 3.0 * math.sqrt(est.covariance[2, 2]), (shift, est.z, math.sqrt(est.covariance[2, 2]))


def test_a_rim_fitted_to_part_of_the_green_that_leaves_green_outside_it_is_not_the_disc(default_pipeline, settings):
    """In dusk noise the rim's outside read white or orange for most of the green's outline, and the points left
    (edges round the H) fitted a circle a third of the disc's size: 10.7 m off at 0.96 m; a rope cut a far disc in
    two and its smaller piece was fitted. A disc holds all the green around it, so a fit that leaves green just
    outside it is not one. Here a disc's left half borders the deck, and the green runs on to the right inside a
    white frame: only the half-circle is rim, and it fits well."""
    image = np.full((360, 640, 3), 120, np.uint8)
    cv2.rectangle(image, (290, 80), (530, 280), (255, 255, 255), -1)
    cv2.rectangle(image, (300, 90), (520, 270), (0, 100, 0), -1)
    cv2.circle(image, (300, 180), 60, (0, 100, 0), -1, cv2.LINE_AA)
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    green = segment(to_hsv(image), settings.vision.hsv_profiles["sim"].green)
    assert default_pipeline._find_disc(image, gray, green, 0.0, 0.0) is None
    # The same half-circle with deck all round it is the disc.
    alone = np.full((360, 640, 3), 120, np.uint8)
    cv2.circle(alone, (300, 180), 60, (0, 100, 0), -1, cv2.LINE_AA)
    disc = default_pipeline._find_disc(alone, cv2.cvtColor(alone, cv2.COLOR_BGR2GRAY), segment(to_hsv(alone), settings.vision.hsv_profiles["sim"].green), 0.0, 0.0)
    assert disc is not None and disc.radius_px == pytest.approx(60.0, abs=1.5)


def test_a_fix_whose_height_sigma_is_a_large_share_of_its_height_is_not_reported(render, settings, camera):
    """A short arc under glare fitted a circle with σz 1.4 m at 0.68 m, and a covariance 4 mm across in one
    direction that the errors did not follow: a fix that knows so little says nothing, and why."""
    image, attitude = render(0.2, 0.1, 3.0, yaw_deg=40.0, seed=2)
    reported = build_pipeline("default", settings.vision, settings.pad, camera).process(image, attitude, 0.0).estimate
    assert reported is not None and math.sqrt(reported.covariance[2, 2]) < settings.vision.default.max_height_sigma_rel * reported.z
    strict = settings.vision.model_copy(update={"default": settings.vision.default.model_copy(update={"max_height_sigma_rel": 1e-4})})
    result = build_pipeline("default", strict, settings.pad, camera).process(image, attitude, 0.0)
    assert result.estimate is None and "too little rim to size the pad" in result.note


def test_corners_that_disagree_with_a_complete_rim_do_not_outvote_it(render, settings, camera):
    """A hard shadow edge across the H at 3 m cuts its outline into corners that agree with each other on a pad
    up to 10 % too close. Four of them used to outvote the rim, whole in view and fitted within a pixel: in half
    of these noise draws the rim was dropped, and one fix claimed 2.9 m for 3.16 m at 7σ (calibration seed 5
    had four such frames at 3.1–3.3 m)."""
    shadow = ((18.934, 23.270), (42.286, 4.437), (4.621, -42.267), (-18.732, -23.434))
    lighting = Lighting(sun_elevation_rad=1.0075, sun_azimuth_rad=2.625, ambient=0.347, shadows_l=(shadow,))
    x, y, z = -0.134, -0.813, 3.161
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    for seed in range(12):
        image, attitude = render(x, y, z, roll_deg=5.957, pitch_deg=-1.846, yaw_deg=160.517, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=2.7))
        image = jpeg(image, 65)
        navdata = (attitude[0] - 0.0081, attitude[1] - 0.0034)  # the navdata's tilt error in that frame (rad)
        pipeline.reset()
        est = pipeline.process(image, navdata, 0.0).estimate
        assert est is not None and "ellipse" in est.methods, (seed, est)
        assert abs(est.z - z) < 3.0 * math.sqrt(est.covariance[2, 2]), (seed, est.z, math.sqrt(est.covariance[2, 2]))


def test_a_rope_along_part_of_the_outline_does_not_hide_the_rim(render, settings, camera):
    """A pale rope cutting off a sliver of the disc gives the green's outline a straight edge. Its points pulled the
    first circle off the arc, and one cut from 3σ to the final outlier limit then kept under half of the outline:
    no disc, and the H's corners alone claimed a height 2–3σ off (calibration seed 2). Tightening in steps keeps
    the rim in every one of these noise draws."""
    rope = Occluder(((2.6536, 1.4317), (2.6593, 1.4178), (-2.8797, -0.8885), (-2.8855, -0.8747)), (200, 200, 190))
    x, y, z = 0.1243, -1.1617, 1.6498
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    for seed in range(12):
        image, attitude = render(x, y, z, roll_deg=-4.276, pitch_deg=1.926, yaw_deg=-168.074, seed=seed,
                                 lighting=Lighting(sun_elevation_rad=0.7544, sun_azimuth_rad=0.8542), effects=CameraEffects(noise_sigma=2.6), occluders=(rope,))
        image = jpeg(image, 62)
        pipeline.reset()
        est = pipeline.process(image, attitude, 0.0).estimate
        assert est is not None and "ellipse" in est.methods, (seed, est)
        assert abs(est.z - z) < 3.0 * math.sqrt(est.covariance[2, 2]), (seed, est.z, math.sqrt(est.covariance[2, 2]))


def test_a_yaw_fused_into_a_correlated_fit_keeps_its_covariance_positive():
    """Few corners tie the fit's yaw to its centre; the whole-pattern yaw fused in must shrink those cross terms
    with the yaw's variance (shrinking the variance alone once gave the pose a negative x variance) and move the
    centre with the yaw it corrects."""
    from estimation.pipeline import _fuse_yaw
    from estimation.pose import Similarity

    std = np.array([0.01, 0.5, 0.02, 0.02])
    correlation = np.eye(4)
    correlation[1, 2] = correlation[2, 1] = 0.95
    sim = Similarity(0.5, 0.3, 0.1, 0.0, correlation * np.outer(std, std), 0.0)
    fused = _fuse_yaw(sim, 0.1, 0.02)
    assert np.linalg.eigvalsh(fused.covariance)[0] > 0
    assert fused.covariance[1, 1] < 0.02**2
    assert abs(fused.yaw - 0.1) < 0.01
    assert fused.tx < sim.tx - 0.005  # the centre moves with the yaw through their correlation
    assert fused.covariance[2, 2] < sim.covariance[2, 2]


@pytest.mark.parametrize("x, y, z, yaw_deg", [(-0.35, 0.0, 0.8, 0.0), (-0.3, 0.05, 0.7, 10.0)])
def test_a_pale_rope_where_the_twin_puts_the_arrow_is_not_the_arrow(render, default_pipeline, x, y, z, yaw_deg):
    """The arrow out of view, a pale rope across the pad just where the half-turned hypothesis puts it: as bright as
    orange, but as blue as it is bright. Read as the arrow it gave a confident pose half a turn off; the frame shows
    the yaw modulo 180° only, so both hypotheses are reported."""
    place = -0.27  # the twin's arrow: the arrow's part clear of the ring, half a turn round
    rope = Occluder(((place - 0.006, -2.0), (place + 0.006, -2.0), (place + 0.006, 2.0), (place - 0.006, 2.0)), (200, 200, 200))
    for seed in range(3):
        image, attitude = render(x, y, z, yaw_deg=yaw_deg, seed=seed, occluders=(rope,))
        check_ambiguous(default_pipeline.process(image, attitude), x, y, z, yaw_deg, tol_m=0.03, tol_yaw_deg=2.0)
        default_pipeline.reset()


@pytest.mark.parametrize("rope_bgr", [(20, 120, 190), (30, 130, 200)])
def test_a_tan_rope_where_the_twin_puts_the_arrow_is_not_the_arrow(render, default_pipeline, rope_bgr):
    """A tan rope is as bright and as orange as the arrow, so colour cannot tell them apart: the rope runs on past
    the arrow's place, the arrow stands alone in green. Taken for the arrow, this frame gave a pose half a turn off."""
    place = -0.274  # the centroid of the arrow's part clear of the ring, half a turn round
    rope = Occluder(((place - 0.0075, -2.0), (place + 0.0075, -2.0), (place + 0.0075, 2.0), (place - 0.0075, 2.0)), rope_bgr)
    image, attitude = render(-0.5, 0.0, 1.1, seed=1, occluders=(rope,))
    check_ambiguous(default_pipeline.process(image, attitude), -0.5, 0.0, 1.1, 0.0, tol_m=0.03, tol_yaw_deg=2.0)


def test_a_yaw_from_a_weak_correlation_alone_is_not_reported(render, settings, camera):
    """High up the yaw comes from the pattern's correlation alone (no H corners); a sliver of the pad in view, or
    blur, once matched 0.35 at 140° off, 50σ: a correlation peaking under ``yaw_only_min_peak`` leaves the frame
    relative (the rim's position, no yaw)."""
    image, attitude = render(0.3, -0.2, 7.0, yaw_deg=30.0, seed=1)
    found = build_pipeline("default", settings.vision, settings.pad, camera).process(image, attitude, 0.0).estimate
    assert found.kind == "pose" and "corners" not in found.methods
    assert abs(math.degrees(math.remainder(found.yaw - math.radians(30.0), 2 * math.pi))) < 5.0
    strict = settings.vision.model_copy(update={"default": settings.vision.default.model_copy(update={"yaw_only_min_peak": 1.0})})
    weak = build_pipeline("default", strict, settings.pad, camera).process(image, attitude, 0.0).estimate
    assert weak is not None and weak.kind == "relative" and weak.yaw is None


def test_the_legs_ends_are_found_where_they_are_close_above_the_pad(render, settings, camera):
    """0.4 m up the H's legs are 37 px wide, and the hypothesis from its four inner corners can put their ends a
    few pixels off. A 3-px refinement window started there stopped short, 3.3 px inside the H (5 of these 16 noise
    draws), and the fix rested on those: in the calibration, 0.3–0.8 m up, 12 of 216 corners-only fixes were
    beyond 3σ in height. A wide first window now finds each corner and the small one places it."""
    x, y, z, roll, pitch, yaw = -0.1515, -0.0903, 0.4051, -6.317, 7.231, 29.578
    model = np.vstack((settings.pad.h_inner_corners, settings.pad.h_outer_corners))
    truth = project_pad_points(model, camera, np.array([x, y, z]), body_to_pad(*(math.radians(a) for a in (roll, pitch, yaw))))
    lighting = Lighting(sun_elevation_rad=1.211, sun_azimuth_rad=-2.427, ambient=0.55)
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    for seed in range(16):
        image, attitude = render(x, y, z, roll, pitch, yaw, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=2.03, noise_bank=1))
        image = jpeg(image, 74)
        navdata = (attitude[0] - 0.0047, attitude[1] - 0.0024)  # the navdata's tilt error in that frame (rad)
        pipeline.reset()
        result = pipeline.process(image, navdata, 0.0)
        assert result.estimate is not None and result.estimate.methods == ("corners",), (seed, result.note)
        found = result.features.corner_points
        off = np.min(np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2), axis=1)
        assert len(found) >= 8 and off.max() < 0.75, (seed, off.round(2))


def test_an_over_exposed_ring_is_told_from_the_green_by_its_red(render, settings, camera):
    """Over-exposed (glare, a bright gamma) the green washes towards white and the orange ring to yellow: the ring
    is as bright as the green beside it, and the pose was refused as "the ring is not where the pose puts it" (9 of
    the 56 frames of the 0.8–6 m band, calibration seed 4). It is still far redder than the green."""
    lighting = Lighting(sun_elevation_rad=1.567, sun_azimuth_rad=-1.0215, exposure=1.608, ambient=0.55, glare=134.8, glare_radius_px=58.1, gamma=0.689)
    x, y, z = -0.2276, 0.1826, 1.8283
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    for seed in range(8):
        image, attitude = render(x, y, z, roll_deg=2.349, pitch_deg=2.612, yaw_deg=115.746, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=1.5))
        image = jpeg(image, 83)
        navdata = (attitude[0] + 0.0038, attitude[1] - 0.0044)  # the navdata's tilt error in that frame (rad)
        pipeline.reset()
        result = pipeline.process(image, navdata, 0.0)
        est = result.estimate
        assert est is not None and est.kind == "pose", (seed, result.note)
        sd = np.sqrt(np.diag(est.covariance))
        assert abs(est.x - x) < 3 * sd[0] and abs(est.y - y) < 3 * sd[1] and abs(est.z - z) < 3 * sd[2], (seed, est)
        assert abs(yaw_error_deg(est.yaw, 115.746)) < 3 * math.degrees(sd[3]), (seed, est.yaw)


def test_red_bled_from_the_ring_does_not_confirm_a_rim_fitted_too_large(render, settings, camera):
    """A foot on the rim and a tan rope across it, the disc at the view's edge: the arc left fits a circle 10 % too
    large (0.96 m for 1.06 m), and the ring's predicted place falls beside the ring. Its brightness says so; its red
    alone passed, from colour the compression bled a few pixels out of the orange. A red step is evidence only
    when it is over half the way from the green's red to full red."""
    rope = Occluder(((-1.5987, 2.5388), (-1.5861, 2.5469), (1.6667, -2.4949), (1.6541, -2.5030)), (40, 120, 170))
    foot = Occluder(((0.0584, -0.4243), (0.1155, -0.4364), (0.2690, -0.2787), (0.2848, -0.2251), (0.2409, -0.1842), (0.1885, -0.2038), (0.0423, -0.3682)), (25, 25, 30))
    x, y, z = 0.7859, -0.4640, 1.0591
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    image, attitude = render(x, y, z, roll_deg=-1.823, pitch_deg=11.22, yaw_deg=45.66, seed=4, lighting=Lighting(sun_elevation_rad=1.3178, sun_azimuth_rad=1.1918),
                             effects=CameraEffects(noise_sigma=1.58, noise_bank=4), occluders=(rope, foot))
    image = jpeg(image, 77)
    result = pipeline.process(image, (attitude[0] - 0.0103, attitude[1] + 0.0068), 0.0)
    est = result.estimate
    if est is not None:
        cov = est.relative_covariance if est.kind == "relative" else est.covariance
        height = -est.relative_position_body[2] if est.kind == "relative" else est.z
        assert abs(height - z) < 3 * math.sqrt(cov[2, 2]), (height, math.sqrt(cov[2, 2]))


def test_a_yaw_from_one_corner_and_the_rim_carries_the_rims_error_or_is_not_reported(render, settings, camera):
    """0.42 m up, a colour cast, the arrow out of view: the rim (part of it) and one H corner are all there is.
    The corner turns the pattern about the rim's centre, so the centre's error turns it too; without that the
    fix claimed a yaw σ of 0.5° and was 2.7° off (calibration seed 5). Unconfirmed by the arrow, one corner is no
    check of the correlation's yaw (the H has eight leg ends alike): then only the position is reported."""
    x, y, z, yaw = -0.2785, 0.2634, 0.4185, -32.667
    lighting = Lighting(sun_elevation_rad=1.0907, sun_azimuth_rad=-2.7007, tint_bgr=(0.7946, 0.9050, 1.1087))
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    one_corner = 0
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    for seed in range(8):
        image, attitude = render(x, y, z, roll_deg=8.437, pitch_deg=-8.263, yaw_deg=yaw, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=1.17, noise_bank=4))
        image = jpeg(image, 84)
        pipeline.reset()
        result = pipeline.process(image, (attitude[0] + 0.0142, attitude[1] - 0.0106), 0.0)  # that frame's navdata tilt error
        est = result.estimate
        assert est is not None, (seed, result.note)
        single = len(result.features.corner_points) == 1
        one_corner += single
        if est.kind == "relative":
            err = np.asarray(est.relative_position_body) - np.array([-(c * x + s * y), s * x - c * y, -z])
            assert np.all(np.abs(err) < 3.0 * np.sqrt(np.diag(est.relative_covariance))), (seed, err)
            continue
        assert not single or "arrow" in est.methods, (seed, est.methods)
        pose = nearest_pose(est, yaw)
        assert abs(yaw_error_deg(pose.yaw, yaw)) < 3 * math.degrees(math.sqrt(pose.covariance[3, 3])), (seed, yaw_error_deg(pose.yaw, yaw), math.degrees(math.sqrt(pose.covariance[3, 3])))
    assert one_corner >= 4


def test_corners_that_size_or_turn_the_pad_unlike_the_rim_and_arrow_are_left_out(default_pipeline):
    """Methods that disagree beyond their σ are not fused: in motion blur six or seven corners matched a pattern
    4.7–8.2° off (4.3–4.5σ) or 7 % small, where the rim and the arrow's correlation were right. The H alone fixes
    the yaw modulo a half-turn, so corners half a turn from the arrow agree with it."""
    from estimation.pose import Similarity
    from estimation.yaw import YawMeasurement

    cov = np.diag([1e-6, math.radians(0.5) ** 2, 1e-6, 1e-6])
    rim = Similarity(0.5, 0.0, 0.1, 0.2, cov, 1.0)
    arrow = YawMeasurement(0.3, math.radians(0.8), 0.8, 0.3, 0.3 + math.pi, True)
    radius_px = 0.5 * default_pipeline.pad.disc_radius * default_pipeline.focal

    def corners(scale, yaw):
        return Similarity(scale, yaw, 0.1, 0.2, cov, 1.0)

    disagree = default_pipeline._corners_disagree
    assert not disagree(corners(0.5, 0.3), rim, arrow, radius_px, 0.5)
    assert not disagree(corners(0.5, 0.3 + math.pi + math.radians(1.0)), rim, arrow, radius_px, 0.5)
    assert disagree(corners(0.5 * 0.93, 0.3), rim, arrow, radius_px, 0.5)
    assert disagree(corners(0.5, 0.3 + math.radians(8.0)), rim, arrow, radius_px, 0.5)
    assert not disagree(corners(0.5, 0.3 + math.radians(8.0)), rim, None, radius_px, 0.5)  # no arrow: nothing to turn against


@pytest.mark.parametrize(
    ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "navdata_error", "kwargs", "quality"),
    [
        # A pale rope across a disc the view's corner cuts (calibration seed 4): corners alone sized it 12 % small.
        (0.7139, 1.6638, 3.2051, -7.351, 5.221, 102.656, (0.0014, 0.0069),
         dict(effects=CameraEffects(noise_sigma=2.94), occluders=(Occluder(((-2.1043, 2.1501), (-2.0944, 2.1614), (2.4129, -1.7990), (2.4029, -1.8102)), (200, 200, 190)),)), 65),
        # 3.8-px motion blur (seed 2): corners alone turned it 5.8°.
        (-0.8586, 0.1970, 3.1231, -2.705, 6.717, -11.209, (-0.0028, 0.0128), dict(effects=CameraEffects(noise_sigma=1.14, blur_px=(-3.406, -1.576))), 91),
    ],
)
def test_the_h_alone_is_not_trusted_where_its_legs_are_narrower_than_the_corner_window(render, settings, camera, x, y, z, roll_deg, pitch_deg, yaw_deg, navdata_error, kwargs, quality):
    """Without the rim nothing checks the H's corners, and 3.1–3.2 m up its legs are 4.7 px wide, under cornerSubPix's
    7-px window: the window settles beside them, and the corners fit a pattern that agrees with itself. Such a frame
    reports the rim's fix, or nothing; whatever it reports is within 3σ."""
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    leg_px = settings.pad.h_leg_width_y * camera.fx / z
    assert leg_px < 2 * settings.vision.default.corner_window_px
    for seed in range(8):
        image, attitude = render(x, y, z, roll_deg=roll_deg, pitch_deg=pitch_deg, yaw_deg=yaw_deg, seed=seed, **kwargs)
        pipeline.reset()
        est = pipeline.process(jpeg(image, quality), (attitude[0] + navdata_error[0], attitude[1] + navdata_error[1]), 0.0).estimate
        if est is None:
            continue
        assert "ellipse" in est.methods, (seed, est.methods)
        if est.kind == "relative":
            continue
        pose = nearest_pose(est, yaw_deg)
        assert abs(pose.z - z) < 3.0 * math.sqrt(pose.covariance[2, 2]), (seed, pose.z, math.sqrt(pose.covariance[2, 2]))


def test_a_rim_on_the_colour_edge_alone_carries_the_colour_edges_larger_shared_error(default_pipeline, settings):
    """Colour is carried at half resolution, so where the brightness step does not confirm the rim (here the green is
    as bright as the deck) the rim rests on the colour edge alone and its shared error is the colour edge's: 27 of
    the 28 heights beyond 2.5σ in the calibration probes (seeds 2–5) were such fixes. A sharp brightness step shares
    less than one that blur widened."""
    profile = settings.vision.hsv_profiles["sim"].green
    prm = settings.vision.default
    assert prm.colour_edge_bias_px > prm.edge_bias_px > prm.sharp_rim_edge_bias_px
    found = {}
    for name, green_bgr, deck, blur_px in (("darker", (0, 100, 0), 120, 0), ("darker, blurred", (0, 100, 0), 120, 5), ("as bright", (0, 140, 0), 82, 0)):
        image = np.full((360, 640, 3), deck, np.uint8)
        cv2.circle(image, (320, 180), 40, green_bgr, -1, cv2.LINE_AA)
        if blur_px:
            image = cv2.blur(image, (blur_px, blur_px))
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        disc = default_pipeline._find_disc(image, gray, segment(to_hsv(image), profile), 0.0, 0.0)
        assert disc is not None and disc.radius_px == pytest.approx(40.0, abs=1.0), name
        found[name] = disc
    assert found["darker"].ramp_px <= prm.sharp_rim_max_ramp_px < found["darker, blurred"].ramp_px
    assert found["darker"].edge_bias_px == prm.sharp_rim_edge_bias_px
    assert found["darker, blurred"].edge_bias_px == prm.edge_bias_px
    assert found["as bright"].edge_bias_px == prm.colour_edge_bias_px
    sim = {name: default_pipeline._circle_similarity(disc) for name, disc in found.items()}
    assert sim["as bright"].covariance[0, 0] > sim["darker"].covariance[0, 0]


def _yaws_of_noise_draws(render, pipeline, pose_deg, navdata_error, quality, **kwargs) -> list[tuple[float, float, tuple[str, ...]]]:  # noqa: ANN001
    """(yaw error °, yaw σ °, methods) of each of 8 noise draws' fixes that report a yaw (the nearer half-turn of an
    ambiguous one), one scene seen through JPEG with the navdata tilt off by ``navdata_error``."""
    x, y, z, roll_deg, pitch_deg, yaw_deg = pose_deg
    yaws = []
    for seed in range(8):
        image, attitude = render(x, y, z, roll_deg=roll_deg, pitch_deg=pitch_deg, yaw_deg=yaw_deg, seed=seed, **kwargs)
        pipeline.reset()
        est = pipeline.process(jpeg(image, quality), (attitude[0] + navdata_error[0], attitude[1] + navdata_error[1]), 0.0).estimate
        if est is None or est.kind == "relative":
            continue
        pose = nearest_pose(est, yaw_deg)
        yaws.append((abs(yaw_error_deg(pose.yaw, yaw_deg)), math.degrees(math.sqrt(pose.covariance[3, 3])), est.methods))
    return yaws


@pytest.mark.parametrize(
    ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "navdata_error", "kwargs", "quality"),
    [
        # 7.9-px motion blur, 0.49 m up, part of the disc out of view (calibration seed 5): 2.2° off, σ 0.54°.
        (0.3580, 0.0485, 0.4879, -7.969, -7.48, 177.877, (0.0044, -0.0008), dict(effects=CameraEffects(noise_sigma=2.92, blur_px=(-7.167, -3.421))), 61),
        # A pale rope, 0.38 m up (seed 4): 2.1° off, σ 0.51°.
        (0.2563, -0.2404, 0.3798, 3.804, -6.812, 147.342, (-0.0001, 0.0192),
         dict(effects=CameraEffects(noise_sigma=1.83), occluders=(Occluder(((-2.8063, 1.0814), (-2.7999, 1.0950), (2.6334, -1.4505), (2.6270, -1.4641)), (200, 200, 190)),)), 70),
    ],
)
def test_a_yaw_from_the_arrow_about_a_partial_rims_centre_carries_the_centres_error(render, settings, camera, x, y, z, roll_deg, pitch_deg, yaw_deg, navdata_error, kwargs, quality):
    """The pattern is correlated about the rim's centre, so close above the pad, where a partial arc places that centre
    a few pixels off, the centre's error turns the yaw the correlation reads: such a yaw is within 3σ."""
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    yaws = _yaws_of_noise_draws(render, pipeline, (x, y, z, roll_deg, pitch_deg, yaw_deg), navdata_error, quality, **kwargs)
    assert all(error < 3.0 * sigma for error, sigma, _ in yaws), yaws
    assert len(yaws) >= 4


@pytest.mark.parametrize(
    ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "navdata_error", "sun", "noise", "quality"),
    [
        # Daylight, 4.2–4.6 m up, the whole pad in view (calibration seed 2): the arrow's yaws were 0.02–0.23° off
        # where their σ claimed 3.1–3.4°.
        (0.2708, -1.4849, 4.1676, 1.787, 2.815, 2.359, (-0.0004, -0.0028), (0.7275, -1.2808), 2.57, 62),
        (0.9363, 1.7325, 4.3767, -3.176, -8.593, 160.684, (0.0056, -0.0005), (1.0060, -2.2260), 1.19, 90),
        (-0.4845, 0.5045, 4.5967, 2.561, 11.16, 164.655, (0.0032, -0.004), (1.3048, -1.7158), 1.78, 74),
    ],
)
def test_a_yaw_from_the_arrow_about_a_whole_rim_is_as_sure_as_it_is_right(render, settings, camera, x, y, z, roll_deg, pitch_deg, yaw_deg, navdata_error, sun, noise, quality):
    """A whole rim centres the pattern where it is, so the correlation's yaw carries its own σ (and the floor), not a
    centre error: within 3σ, and σ under 1.2° (not the 3° that would make the filter ignore a good yaw)."""
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    lighting = Lighting(sun_elevation_rad=sun[0], sun_azimuth_rad=sun[1])
    yaws = _yaws_of_noise_draws(render, pipeline, (x, y, z, roll_deg, pitch_deg, yaw_deg), navdata_error, quality, lighting=lighting, effects=CameraEffects(noise_sigma=noise))
    assert len(yaws) == 8
    assert all(error < 3.0 * sigma for error, sigma, _ in yaws), yaws
    assert float(np.median([sigma for _, sigma, _ in yaws])) < 1.2, yaws


@pytest.mark.parametrize(
    ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg", "navdata_error", "kwargs", "quality"),
    [
        # A tan rope across the pad and a foot, 3.6 m up (calibration seed 2): peak 0.52, 4.5° off, the match's σ 1.2°.
        (0.9776, 1.0202, 3.5871, 4.819, 1.372, -66.875, (-0.0055, -0.0089),
         dict(effects=CameraEffects(noise_sigma=2.71), occluders=(
             Occluder(((2.6280, 1.4487), (2.6356, 1.4357), (-2.5480, -1.5860), (-2.5555, -1.5731)), (40, 120, 170)),
             Occluder(((-0.4284, 0.0804), (-0.3704, 0.0867), (-0.2740, 0.2845), (-0.2758, 0.3404), (-0.3303, 0.3655), (-0.3739, 0.3305), (-0.4613, 0.1285)), (25, 25, 30)))), 91),
        # Dusk, dark, 3.2 m up (seed 3): peak 0.46, 5.6° off, σ 0.9°.
        (0.0459, -2.0733, 3.2245, 0.491, 6.229, -143.36, (0.0057, 0.0011),
         dict(lighting=Lighting(sun_elevation_rad=0.8955, sun_azimuth_rad=2.4275, exposure=0.2258, gamma=1.6605), effects=CameraEffects(noise_sigma=3.51)), 85),
    ],
)
def test_a_weak_match_of_the_pattern_carries_its_mismatch_in_the_yaws_sigma(render, settings, camera, x, y, z, roll_deg, pitch_deg, yaw_deg, navdata_error, kwargs, quality):
    """A correlation that matched only half the pattern (a rope, a foot, dusk noise) is pulled by what does not match,
    which its noise does not show: its σ grows as its peak falls, and its yaws are within 3σ."""
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    yaws = _yaws_of_noise_draws(render, pipeline, (x, y, z, roll_deg, pitch_deg, yaw_deg), navdata_error, quality, **kwargs)
    assert all(error < 3.0 * sigma for error, sigma, _ in yaws), yaws
    assert len(yaws) >= 3


def test_a_blur_widens_a_corner_yaws_sigma_and_a_sharp_frame_keeps_it_narrow(render, settings, camera):
    """Corners a blur drags along its direction turn the H (calibration seed 2, 6-px motion blur 2.1 m up: 2.6° off),
    while a shared shift or growth of the H does not. So a corner yaw's shared turn grows with how much the blur
    widens the rim's step: the blurred frame's yaws are within 3σ, and the same scene sharp claims half a degree, not
    the degree a fixed shared error would give it."""
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    pose = (-0.2715, 0.3162, 2.0927, 3.859, -8.076, -75.483)
    lighting = Lighting(sun_elevation_rad=1.1282, sun_azimuth_rad=0.4709)
    blurred = _yaws_of_noise_draws(render, pipeline, pose, (-0.0029, 0.0042), 71, lighting=lighting, effects=CameraEffects(noise_sigma=2.84, blur_px=(5.965, -3.796)))
    sharp = _yaws_of_noise_draws(render, pipeline, pose, (-0.0029, 0.0042), 71, lighting=lighting, effects=CameraEffects(noise_sigma=2.84))
    assert len(blurred) >= 6 and len(sharp) == 8
    assert all(error < 3.0 * sigma for error, sigma, _ in blurred + sharp), (blurred, sharp)
    assert all("corners" in methods for _, _, methods in sharp)
    assert float(np.median([sigma for _, sigma, _ in sharp])) < 0.6, sharp
    assert float(np.median([sigma for _, sigma, _ in blurred])) > 1.5 * float(np.median([sigma for _, sigma, _ in sharp])), (blurred, sharp)
