"""Dusk and glare: a dim frame is brought to daylight brightness before segmentation, and what it then
reports is within its σ; an arrow that samples neither bright nor green never lets a correlation vote
pick the half-turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.simulator.render import CameraEffects, Lighting
from estimation.agreement import ArrowSeen, PartContrast, half_turn_evidence
from estimation.hsv import segment, to_hsv
from estimation.illumination import bright_level, normalise_brightness
from estimation.pipeline import build_pipeline
from estimation.pose import Similarity
from estimation.yaw import YawMeasurement
from tests.vision.conftest import jpeg, nearest_pose, yaw_error_deg


def _dim(settings):
    prm = settings.vision.default
    return lambda image: normalise_brightness(image, prm.dim_percentile, prm.dim_below_dn, prm.dim_target_dn, prm.dim_max_gain, prm.dim_noisy_gain)


def test_daylight_frame_is_left_as_it_is(render, settings):
    image, _ = render(0.0, 0.0, 2.0, seed=1)
    out = _dim(settings)(image)
    assert out.gain == 1.0 and not out.noisy and out.image_bgr is image


def test_dusk_frame_is_scaled_to_the_target_brightness(render, settings):
    prm = settings.vision.default
    image, _ = render(0.0, 0.0, 2.0, seed=2, lighting=Lighting(exposure=0.25, gamma=1.5), effects=CameraEffects(noise_sigma=3.0))
    assert bright_level(image, prm.dim_percentile) < prm.dim_below_dn
    out = _dim(settings)(image)
    assert out.gain > prm.dim_noisy_gain and out.noisy
    # the gain's rounding and the 3×3 filter move the percentile a little: within 10 %
    assert bright_level(out.image_bgr, prm.dim_percentile) == pytest.approx(min(prm.dim_target_dn, 255.0), rel=0.1)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_dusk_dark_pad_is_found_within_its_sigma(render, default_pipeline, settings, seed):
    lighting = Lighting(exposure=0.25, gamma=1.5)
    image, attitude = render(0.1, -0.05, 2.0, yaw_deg=25.0, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=3.0))
    # The configured box alone finds next to nothing of the disc in this light...
    assert (segment(to_hsv(image), settings.vision.hsv_profiles["sim"].green) > 0).sum() < 200
    est = default_pipeline.process(image, attitude, 0.0).estimate
    assert est is not None and est.kind == "pose"
    err = np.array([est.x - 0.1, est.y + 0.05, est.z - 2.0])
    assert np.all(np.abs(err) < 3.0 * est.std[:3]), (err, est.std[:3])
    assert abs(math.degrees(math.remainder(est.yaw - math.radians(25.0), 2 * math.pi))) < 5.0


def test_a_noisy_frame_rests_on_a_rim_of_enough_points(render, settings, camera):
    """In dusk noise a rim of a few points can outline any blob (one round the H's half-size passed every other
    check, 13σ off): below ``dim_noisy_min_rim_points`` a noisy frame reports nothing, and says why."""
    image, attitude = render(0.1, -0.05, 2.0, yaw_deg=25.0, seed=3, lighting=Lighting(exposure=0.25, gamma=1.5), effects=CameraEffects(noise_sigma=3.0))
    vision = settings.vision.model_copy(update={"default": settings.vision.default.model_copy(update={"dim_noisy_min_rim_points": 100_000})})
    result = build_pipeline("default", vision, settings.pad, camera).process(image, attitude, 0.0)
    assert result.estimate is None and result.note.startswith("dim frame: rim of ")
    assert build_pipeline("default", settings.vision, settings.pad, camera).process(image, attitude, 0.0).estimate is not None


@pytest.mark.parametrize("z", [1.5, 4.0])
def test_an_over_exposed_pad_is_found_within_its_sigma(render, default_pipeline, z):
    """Over-exposure washes the green to 90–100 % value and lifts the deck to the H's brightness: the pad was
    not found at all ("no green disc in view") until the second look took any value and the rim's outside was
    judged against the deck's own level."""
    lighting = Lighting(sun_elevation_rad=math.radians(60.0), exposure=1.8, gamma=0.55)
    image, attitude = render(0.1, -0.05, z, yaw_deg=25.0, seed=1, lighting=lighting, effects=CameraEffects(noise_sigma=2.0))
    est = default_pipeline.process(image, attitude, 0.0).estimate
    assert est is not None and est.kind == "pose"
    err = np.array([est.x - 0.1, est.y + 0.05, est.z - z])
    assert np.all(np.abs(err) < 3.0 * est.std[:3]), (err, est.std[:3])
    assert abs(math.degrees(math.remainder(est.yaw - math.radians(25.0), 2 * math.pi))) < 2.0


@pytest.mark.parametrize("lighting", [Lighting(exposure=0.25, gamma=1.5), Lighting(sun_elevation_rad=math.radians(60.0), exposure=1.8, gamma=0.55)], ids=["dusk", "over-exposed"])
def test_dusk_and_over_exposed_sea_and_deck_give_nothing(scene, camera, settings, default_pipeline, lighting):
    from estimation.frames import body_to_pad

    rng = np.random.default_rng(7)
    deck = scene.deck
    for xy, z in (((deck.length / 2 + 10.0, 3.0), 4.0), ((-0.3 * deck.length, 0.3 * deck.width), 1.5), ((0.0, settings.pad.disc_radius + 2.5), 1.5)):
        image = scene.render(camera, np.array([xy[0], xy[1], z]), body_to_pad(0.0, 0.0, 0.3), lighting=lighting, effects=CameraEffects(noise_sigma=3.0), rng=rng)
        assert default_pipeline.process(image, (0.0, 0.0), 0.0).estimate is None


def test_inconclusive_arrow_leaves_the_half_turn_open(default_pipeline):
    """Glare on the green beside the arrow: its place samples neither bright nor green, so a correlation
    vote (which glare can tip) must not decide; the same vote decides when the arrow is too small to sample."""
    sim = Similarity(0.5, 0.3, 0.0, 0.0, np.eye(4) * 1e-6, 1.0)
    vote = YawMeasurement(0.3, 0.01, 0.8, 0.3, 0.3 + math.pi, True)  # a clear vote: margin above half_turn_vote_margin
    common = dict(ring=5.0, h=5.0, arrow_in_view=True, twin_in_view=False, green_level=100.0, green_spread=10.0, ring_ratio=0.8, h_ratio=1.0)
    inconclusive = PartContrast(arrow=0.27, twin=None, **common)  # between "absent" (< 0.16) and "found" (> 0.4)
    assert default_pipeline._decide_half_turn(sim, inconclusive, vote, 0.0)[1] is None
    too_small = PartContrast(arrow=None, twin=None, **common)
    assert default_pipeline._decide_half_turn(sim, too_small, vote, 0.0)[1] == "arrow"


def test_the_gain_fades_in_without_a_jump(settings):
    """A frame just under the dim threshold gets almost no gain, one well under it the full gain: the same dusk
    scene once jumped from gain 1 to 2.2 between two frames as the H grew in view, and colours learnt on one
    side of the step lost the pad on the other."""
    prm = settings.vision.default

    def gain(level):
        frame = np.full((90, 160, 3), int(level), np.uint8)
        return normalise_brightness(frame, prm.dim_percentile, prm.dim_below_dn, prm.dim_target_dn, prm.dim_max_gain, prm.dim_noisy_gain, prm.dim_fade).gain

    below = prm.dim_below_dn
    levels = np.arange(20, int(below) + 3)
    gains = [gain(level) for level in levels]
    assert all(a >= b for a, b in zip(gains, gains[1:])), "brighter frames never get more gain"
    steps = [a / b for a, b in zip(gains, gains[1:])]
    assert max(steps) < 1.1, f"the gain jumps by {max(steps):.2f}× between neighbouring levels"
    assert gain(below - 1) < 1.05
    bottom = int(below * (1.0 - prm.dim_fade)) - 1
    assert gain(bottom) == pytest.approx(min(prm.dim_max_gain, prm.dim_target_dn / bottom), rel=0.01)


def test_colours_learnt_in_another_light_still_find_the_pad(render, default_pipeline, settings):
    """Learnt boxes that drifted away from this frame's green (as on brightened dusk frames) still take a
    second look with the configured relaxed box, so what the configured box finds is never lost."""
    from estimation.hsv import HsvRange

    image, attitude = render(0.05, 0.0, 2.0, yaw_deg=10.0, seed=4)
    assert default_pipeline.process(image, attitude, 0.0).estimate is not None
    learnt = default_pipeline.learned.model_copy(update={"green": HsvRange(h=(105.0, 135.0), s=(85.0, 100.0), v=(75.0, 100.0))})
    default_pipeline.reset()
    default_pipeline.learned = learnt
    est = default_pipeline.process(image, attitude, 0.0).estimate
    assert est is not None and abs(est.z - 2.0) < 0.02


def test_one_sided_arrow_evidence_must_be_stronger_and_white_is_not_orange():
    """The twin's place out of view, half the ring's contrast is not enough (motion blur smeared the ring or
    the H that far); with both places judged it is. Five times the ring's contrast is white or glare."""
    common = dict(ring=5.0, h=5.0, arrow_in_view=True, twin_in_view=True, green_level=100.0, green_spread=10.0, ring_ratio=0.8, h_ratio=1.6)
    assert half_turn_evidence(PartContrast(arrow=0.45, twin=0.0, **common), 3.0) == (ArrowSeen.FOUND, ArrowSeen.ABSENT)
    assert half_turn_evidence(PartContrast(arrow=0.45, twin=None, **common), 3.0)[0] is ArrowSeen.UNSEEN
    assert half_turn_evidence(PartContrast(arrow=0.6, twin=None, **common), 3.0)[0] is ArrowSeen.FOUND
    assert half_turn_evidence(PartContrast(arrow=4.0, twin=0.0, **common), 3.0)[0] is ArrowSeen.UNCLEAR


def test_something_bright_unlike_the_arrow_at_one_place_keeps_the_other_from_deciding(default_pipeline):
    """A place bright as orange but crossed by a line (a rope), far too bright (sun on a shadowed pad's other
    half), or blue, is unclear: the arrow may be hidden under it, so the other place's brightness does not
    decide the half-turn alone. A shadow edge across the pad once turned the pose half a turn this way."""
    sim = Similarity(0.5, 0.3, 0.0, 0.0, np.eye(4) * 1e-6, 1.0)
    common = dict(ring=5.0, h=5.0, arrow_in_view=True, twin_in_view=True, green_level=100.0, green_spread=10.0, ring_ratio=0.8, h_ratio=1.6)
    clear = PartContrast(arrow=0.8, twin=0.0, **common)
    assert default_pipeline._decide_half_turn(sim, clear, None, 0.0)[1] == "arrow"
    for twin in (dict(twin=0.8, twin_crossed=True), dict(twin=3.0), dict(twin=0.8, twin_blue=1.2)):
        contrast = PartContrast(arrow=0.8, arrow_crossed=False, **twin, **common)
        assert half_turn_evidence(contrast, 3.0) == (ArrowSeen.FOUND, ArrowSeen.UNCLEAR)
        assert default_pipeline._decide_half_turn(sim, contrast, None, 0.0)[1] is None
    # A line across the one bright place: unclear with the other place unseen, found with it plainly green.
    assert half_turn_evidence(PartContrast(arrow=0.8, twin=None, arrow_crossed=True, **common), 3.0)[0] is ArrowSeen.UNCLEAR
    assert half_turn_evidence(PartContrast(arrow=0.8, twin=0.0, arrow_crossed=True, **common), 3.0) == (ArrowSeen.FOUND, ArrowSeen.ABSENT)


def test_a_brightened_frames_height_sigma_covers_its_shared_edge_error(render, settings, camera):
    """At dusk (exposure 0.26, gamma 1.5) the frame is brightened about tenfold: its quantisation and noise grow
    with it, and every edge of the frame is found off in the same way by more than in daylight. With daylight's
    shared edge error these 2.2 m fixes claimed σ(z) ≈ 2.4 cm and were 3.0–3.5σ high (calibration seed 5)."""
    lighting = Lighting(sun_elevation_rad=0.847, sun_azimuth_rad=-2.219, exposure=0.2637, gamma=1.498)
    x, y, z = -0.9663, -0.6472, 2.1904
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    normalised = []
    for seed in range(12):
        image, attitude = render(x, y, z, roll_deg=4.104, pitch_deg=3.94, yaw_deg=-49.079, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=2.62, noise_bank=4))
        image = jpeg(image, 84)
        pipeline.reset()
        est = pipeline.process(image, (attitude[0] - 0.0056, attitude[1] + 0.0032), 0.0).estimate  # that frame's navdata tilt error
        if est is not None and est.kind == "pose":
            normalised.append((est.z - z) / math.sqrt(est.covariance[2, 2]))
    assert len(normalised) >= 4, normalised
    assert max(abs(v) for v in normalised) < 3.0, np.round(normalised, 2)


@pytest.mark.parametrize("z", [1.3, 2.5, 4.0])
def test_a_darker_dusk_pad_is_found_within_its_sigma(render, settings, camera, z):
    """Darker still (exposure 0.22, gamma 1.6, 4 DN of noise, JPEG): the raw green is a few DN, its compressed
    colour comes in blocks and its hue scatters over 100–140°. Before the boxes opened with the gain and the
    rim was searched again on the brightness, all 12 frames like these were lost (11 found now), and calibration
    found the pad in 41 % of its dusk_dark frames 0.8–6 m up."""
    lighting = Lighting(sun_elevation_rad=math.radians(55.0), exposure=0.22, gamma=1.6)
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    found = []
    for seed, (x, y, yaw_deg) in enumerate(((0.1, -0.05, 25.0), (-0.3, 0.2, 140.0), (0.25, 0.3, -70.0), (-0.1, -0.35, -160.0))):
        image, attitude = render(x, y, z, yaw_deg=yaw_deg, seed=10 + seed, lighting=lighting, effects=CameraEffects(noise_sigma=4.0))
        pipeline.reset()
        est = pipeline.process(jpeg(image, 75), attitude, 0.0).estimate
        if est is None:
            continue
        truth = np.array([x, y, z])
        pose = est if est.kind == "pose" else None
        if pose is not None:
            err = np.array([pose.x, pose.y, pose.z]) - truth
            assert np.all(np.abs(err) < 3.0 * pose.std[:3]), (seed, err, pose.std[:3])
        else:
            assert abs(est.z - z) < 3.0 * math.sqrt(est.covariance[2, 2]), (seed, est.z, est.covariance[2, 2])
        found.append(seed)
    assert len(found) >= 3, f"found in {len(found)} of 4 frames"


def test_a_weak_correlation_in_a_noisy_frame_still_leads_to_the_h(render, settings, camera):
    """3 m up at dusk (gain 12) the pattern's correlation peaks at 0.16, too weak to be a yaw, and the H's inner corners,
    5 px apart, are too ragged to be matched alone: the frame was lost (calibration seed 3, dusk_dark). The weak
    correlation still says where to look for the corners; three or more found there, agreeing with the rim, give a
    fix (in 24 noise draws: 15 found, 12 before), each within 3σ."""
    lighting = Lighting(sun_elevation_rad=0.9836, sun_azimuth_rad=-0.1334, exposure=0.2216, gamma=1.577)
    x, y, z, yaw = 1.5003, -0.7246, 2.9668, -135.66
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    found = 0
    for seed in range(24):
        image, attitude = render(x, y, z, roll_deg=-11.197, pitch_deg=8.654, yaw_deg=yaw, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=3.37))
        pipeline.reset()
        est = pipeline.process(jpeg(image, 67), (attitude[0] - 0.0015, attitude[1] - 0.003), 0.0).estimate
        if est is None:
            continue
        found += 1
        if est.kind == "relative":
            assert abs(-est.relative_position_body[2] - z) < 3.0 * math.sqrt(est.relative_covariance[2][2]), seed
            continue
        pose = nearest_pose(est, yaw)
        assert abs(pose.z - z) < 3.0 * math.sqrt(pose.covariance[2, 2]), (seed, pose.z)
        assert abs(yaw_error_deg(pose.yaw, yaw)) < 3.0 * math.degrees(math.sqrt(pose.covariance[3, 3])), seed
    assert found >= 14


def test_a_dim_rim_is_sized_on_its_brightness_step(render, settings, camera):
    """At dusk, exposure 0.4 and no gain (the H is bright enough), the green's brightness step against the deck is
    under 15 DN: with that threshold the rim was sized on the colour edge, carried at half resolution, and a 2.9 m
    fix was 2.5 % high (calibration seed 3, dusk_dim). With `luma_refit_min_contrast_dn` the brightness step sizes it."""
    lighting = Lighting(sun_elevation_rad=1.3552, sun_azimuth_rad=-2.58, exposure=0.3999)
    x, y, z = 0.8348, -0.0299, 2.942
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    errors = []
    for seed in range(8):
        image, attitude = render(x, y, z, roll_deg=-2.456, pitch_deg=3.615, yaw_deg=-104.607, seed=seed, lighting=lighting, effects=CameraEffects(noise_sigma=2.25))
        pipeline.reset()
        est = pipeline.process(jpeg(image, 61), (attitude[0] - 0.0014, attitude[1] - 0.0042), 0.0).estimate
        assert est is not None and "ellipse" in est.methods, seed
        height = -est.relative_position_body[2] if est.kind == "relative" else (est if est.kind == "pose" else est.hypotheses[0]).z
        errors.append(abs(height - z) / z)
    assert float(np.median(errors)) < 0.01, errors


def test_a_dark_rim_far_up_is_sized_on_pooled_brightness_profiles(render, settings, camera):
    """4–5 m up at dusk_dark's gains the rim's brightness step (5–20 DN) is lost in the amplified noise point by
    point, and the rim was sized on its blocky half-resolution colour edge: p90 height errors of 2.0–4.1 % in the
    calibration's band. Read on the mean profile of `dim_noisy_refit_pool` points, it is sized on the brightness:
    over 16 frames (8 poses, 2 noise draws) the heights are closer than with each point alone, and within 3σ."""
    lighting = Lighting(sun_elevation_rad=math.radians(60.0), exposure=0.24, gamma=1.5)
    vision_alone = settings.vision.model_copy(update={"default": settings.vision.default.model_copy(update={"dim_noisy_refit_pool": 1})})
    pooled = build_pipeline("default", settings.vision, settings.pad, camera)
    alone = build_pipeline("default", vision_alone, settings.pad, camera)
    errors = {"pooled": [], "alone": []}
    rng = np.random.default_rng(31)
    for k in range(16):
        x, y = rng.uniform(-0.8, 0.8, 2)
        z, yaw = rng.uniform(4.0, 5.0), rng.uniform(-180.0, 180.0)
        image, attitude = render(x, y, z, yaw_deg=yaw, seed=40 + k, lighting=lighting, effects=CameraEffects(noise_sigma=4.0))
        image = jpeg(image, 75)
        for name, pipeline in (("pooled", pooled), ("alone", alone)):
            pipeline.reset()
            est = pipeline.process(image, attitude, 0.0).estimate
            if est is None:
                continue
            if est.kind == "relative":
                height, sigma = -est.relative_position_body[2], math.sqrt(est.relative_covariance[2][2])
            else:
                pose = nearest_pose(est, yaw)
                height, sigma = pose.z, math.sqrt(pose.covariance[2, 2])
            errors[name].append(abs(height - z) / z)
            if name == "pooled":
                assert abs(height - z) < 3.0 * sigma, (k, height, z, sigma)
    assert len(errors["pooled"]) >= len(errors["alone"]) - 1 and len(errors["pooled"]) >= 10
    assert np.median(errors["pooled"]) < 0.7 * np.median(errors["alone"])


def test_a_colour_cast_that_empties_the_marks_boxes_still_gives_the_pose(render, settings, camera):
    """A cast with little red (B, G, R gains 1.15, 1.3, 0.72) moves the white H and the orange ring and arrow out of
    their colour boxes: the brightness correlation was not even tried, and 3–6 m up the frame was "green disc without
    ring or H" (15 of 211 colour_cast frames 0.8–6 m up on calibration seeds 2–5). The correlation reads brightness, so
    it runs; with no colour to back it only a close match (`colourless_yaw_min_peak`) gives the yaw."""
    lighting = Lighting(sun_elevation_rad=math.radians(60.0), tint_bgr=(1.15, 1.3, 0.72))
    never = settings.vision.model_copy(update={"default": settings.vision.default.model_copy(update={"colourless_yaw_min_peak": 1.0})})
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    without = build_pipeline("default", never, settings.pad, camera)
    rng = np.random.default_rng(17)
    poses, poses_without = 0, 0
    for k in range(8):
        x, y = rng.uniform(-0.5, 0.5, 2)
        z, yaw = rng.uniform(3.0, 6.0), rng.uniform(-180.0, 180.0)
        image, attitude = render(x, y, z, yaw_deg=yaw, seed=60 + k, lighting=lighting, effects=CameraEffects(noise_sigma=2.0))
        image = jpeg(image, 80)
        pipeline.reset()
        without.reset()
        est = pipeline.process(image, attitude, 0.0).estimate
        est_without = without.process(image, attitude, 0.0).estimate
        poses_without += est_without is not None and est_without.kind == "pose"
        if est is None or est.kind != "pose":
            continue
        poses += 1
        assert abs(yaw_error_deg(est.yaw, yaw)) < 2.0, (k, est.yaw, yaw)
        err = np.array([est.x - x, est.y - y, est.z - z])
        assert np.all(np.abs(err) < 3.0 * est.std[:3]), (k, err, est.std[:3])
    assert poses_without <= 2 and poses >= 6, (poses, poses_without)
