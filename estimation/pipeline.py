"""The two vision pipelines: the thesis as written (baseline) and our default.

Both take ``(image_bgr, attitude, timestamp)`` — attitude is the navdata
``(roll, pitch)`` in radians or None — and return a :class:`VisionResult`
with the body pose in the pad frame, every method's own answer and the
features for the console. Both are plain objects that pickle, so the daemon
can run them in a worker process.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from estimation.agreement import ArrowSeen, PadSamples, half_turn_evidence, half_turned, model_disagrees, part_contrast
from estimation.camera import CameraModel
from estimation.features import (
    close_disc,
    disc_contour,
    green_hull,
    greenness,
    h_polygon,
    hull_mask,
    inner_corners,
    contour_normals,
    interior_edge_points,
    interior_mask,
    is_corner,
    local_intensity,
    refine_edge_points,
    refine_pooled_edge_points,
    thesis_corners,
    thesis_edge_points,
    touches_border,
)
from estimation.frames import wrap_angle
from estimation.geometry import PadGeometry
from estimation.hsv import HsvProfile, HsvRange, colour_window, learn_range, segment, to_hsv, widened
from estimation.illumination import normalise_brightness
from estimation.methods import PlanarFeature, arrow_method, corners_method, ellipse_method, thesis_position
from estimation.pose import (
    PoseSolveError,
    Similarity,
    body_pose_with_covariance,
    fit_circle,
    from_level_plane,
    similarity_from_points,
    solve_similarity,
    to_level_plane,
)
from estimation.rim_tilt import TiltFix, fuse_tilt, measure_tilt
from estimation.stats import mean, median
from estimation.vision_settings import DefaultVisionSettings, ThesisVisionSettings, VisionSettings
from estimation.vision_types import METHOD_NAMES, Features, PoseEstimate, VisionResult
from estimation.yaw import YawMeasurement, correlate_yaw

Attitude = tuple[float, float] | None


# --------------------------------------------------------------------------- thesis


@dataclass
class ThesisPipeline:
    """Thesis §4.1 as written: denoise, segment, three methods, first available by priority (§4.1.5).

    One deviation, for a fair baseline on a ship: the white and orange masks
    are taken inside the green disc (closed over what it surrounds, as the
    thesis' own code finds the pixels inside green), because the deck's grey
    passes the thesis' simulator 'white' box and its yellow lines the 'orange'
    one; the thesis' Gazebo world had neither.
    """

    pad: PadGeometry
    camera: CameraModel
    profile: HsvProfile
    params: ThesisVisionSettings
    name: str = "thesis"

    def process(self, image_bgr: np.ndarray, attitude: Attitude = None, timestamp: float = 0.0) -> VisionResult:
        p = self.params
        image = cv2.fastNlMeansDenoisingColored(image_bgr, None, p.denoise_h, p.denoise_h_colour, p.denoise_template_px, p.denoise_search_px)
        hsv = to_hsv(image)
        green = segment(hsv, self.profile.green)
        disc = close_disc(green)  # as the thesis' code does: a flood fill loses the H when the ring leaves the picture
        orange = cv2.bitwise_and(segment(hsv, self.profile.orange), disc)
        white = cv2.bitwise_and(segment(hsv, self.profile.white), disc)
        green_on_border = touches_border(green)
        per_method: dict[str, PlanarFeature | None] = {name: None for name in METHOD_NAMES}

        edge_points = thesis_edge_points(green, p.canny_low, p.canny_high, p.canny_aperture) if green.any() else np.zeros((0, 2))
        fitted = ellipse_method(edge_points)
        if fitted is not None:
            per_method["ellipse"] = fitted[0]

        corner_args = (p.corner_blur_px, p.harris_block, p.harris_aperture, p.harris_k, p.harris_threshold, p.subpix_window_px, p.subpix_max_iter, p.subpix_eps, p.border_margin_px)
        if orange.any() and white.any():
            inverted = cv2.bitwise_not(orange)
            orange_corners = inner_corners(
                thesis_corners(inverted, *corner_args), local_intensity(inverted, p.intensity_blur_px), p.inner_corner_low, p.inner_corner_high
            )
            per_method["arrow"] = arrow_method(white, orange_corners, local_intensity(inverted, p.intensity_blur_px), p.inner_corner_ideal, self.pad)
        if white.any():
            averages = local_intensity(white, p.intensity_blur_px)
            corners = inner_corners(thesis_corners(white, *corner_args), averages, p.inner_corner_low, p.inner_corner_high)
            per_method["corners"] = corners_method(corners, averages, p.white_limit, self.pad)

        estimates = {name: self._estimate(feat, name, timestamp) for name, feat in per_method.items()}
        chosen = None
        if estimates["corners"] is not None and green_on_border:
            chosen = "corners"
        elif estimates["arrow"] is not None:
            chosen = "arrow"
        elif estimates["ellipse"] is not None and not green_on_border:
            chosen = "ellipse"
        features = Features(
            edge_points=edge_points,
            ellipse_centre=per_method["ellipse"].centre if per_method["ellipse"] else None,
            arrow_centre=per_method["arrow"].centre if per_method["arrow"] else None,
            arrow_tip=per_method["arrow"].points[0] if per_method["arrow"] else None,
            corner_points=np.array(per_method["corners"].points) if per_method["corners"] else np.zeros((0, 2)),
            corners_centre=per_method["corners"].centre if per_method["corners"] else None,
            corners_axis=per_method["corners"].axis if per_method["corners"] else None,
        )
        return VisionResult(
            estimates[chosen] if chosen else None, estimates, features, self.name, chosen, "" if chosen else "no method found the pad"
        )

    def _estimate(self, feature: PlanarFeature | None, name: str, timestamp: float) -> PoseEstimate | None:
        if feature is None or not feature.radius_px > 1.0:
            return None
        x, y, z = thesis_position(feature, self.camera, self.pad)
        if not (z > 0 and np.isfinite([x, y, z]).all()):
            return None
        # The thesis gave no uncertainty; a one-pixel centre/radius error is the honest nominal.
        f = 0.5 * (self.camera.fx + self.camera.fy)
        s_xy, s_z = z / f, z / max(feature.radius_px, 1.0)
        cov = np.diag([s_xy**2, s_xy**2, s_z**2, math.radians(5.0) ** 2 if feature.yaw is not None else math.pi**2 / 3])
        return PoseEstimate(timestamp, float(x), float(y), float(z), feature.yaw, cov, (name,))


# --------------------------------------------------------------------------- default


@dataclass
class _Disc:
    """The disc found on the level plane: circle (s, t), edge points (px and w), contour region."""

    params: np.ndarray  # s, tx, ty
    edge_px: np.ndarray
    edge_w: np.ndarray
    rms_px: float
    radius_px: float
    region: np.ndarray
    complete: bool
    edge_bias_px: float  # the error its rim points share: larger where the brightness refit failed (colour edge alone)
    ramp_px: float | None  # the rim's brightness step, median width from 75 % to 25 % (px); None on the colour edge alone
    sharp: bool  # read on a brightness step no wider than sharp_rim_max_ramp_px
    rim_points: int  # the rim points it rests on (each of a pooled profile's points counted)


@dataclass
class DefaultPipeline:
    """Fast, tilt-compensated, all-features pipeline with adaptive colours and full-circle yaw."""

    pad: PadGeometry
    camera: CameraModel
    profile: HsvProfile
    params: DefaultVisionSettings
    name: str = "default"
    learned: HsvProfile | None = None
    _last: PoseEstimate | None = None
    _last_similarity: Similarity | None = None
    _model_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    _colour_samples: dict[str, np.ndarray] = field(default_factory=dict)
    _pad_samples: PadSamples | None = None
    _h_arm: float = 0.0

    def __post_init__(self) -> None:
        if self.learned is None:
            self.learned = self.profile
        self._pad_samples = PadSamples.of(self.pad)
        self._h_arm = math.hypot(self.pad.h_leg_length_x / 2, self.pad.h_leg_offset_y)
        pts = [self.pad.h_inner_corners, self.pad.h_outer_corners, np.array([self.pad.arrow_apex])]
        self._model_points = np.vstack(pts)
        # Pad points of known colour, for re-learning the colour boxes (away from the arrow's sector).
        angles = np.linspace(-np.pi, np.pi, 72, endpoint=False)
        angles = angles[np.abs(angles) > 0.6]
        unit = np.column_stack((np.cos(angles), np.sin(angles)))
        xs = np.linspace(-0.4, 0.4, 12) * self.pad.h_leg_length_x
        self._colour_samples = {
            "green": unit * (0.5 * (self.pad.arrow_distance + self.pad.disc_radius)),
            "orange": unit * self.pad.ring_radius,
            "white": np.array([(x, side * self.pad.h_leg_offset_y) for x in xs for side in (1.0, -1.0)]),
        }

    @property
    def focal(self) -> float:
        return 0.5 * (self.camera.fx + self.camera.fy)

    def reset(self) -> None:
        """Forget tracking and learned colours (e.g. after a long loss of the pad)."""
        self.learned = self.profile
        self._last = None
        self._last_similarity = None

    # -- the frame

    def process(self, image_bgr: np.ndarray, attitude: Attitude = None, timestamp: float = 0.0) -> VisionResult:
        prm = self.params
        roll, pitch = attitude if attitude is not None else (0.0, 0.0)
        att_sigma = math.radians(prm.attitude_sigma_deg if attitude is not None else prm.free_tilt_sigma_deg)
        profile = self.learned
        # At dusk the colours are right but too dark for the boxes: the frame is brought to daylight brightness.
        normalised = normalise_brightness(image_bgr, prm.dim_percentile, prm.dim_below_dn, prm.dim_target_dn, prm.dim_max_gain, prm.dim_noisy_gain, prm.dim_fade, prm.dim_strong_smoothing_gain)
        image_bgr = normalised.image_bgr
        bias_gain = normalised.gain**prm.dim_edge_bias_exponent  # a brightened frame's edges share more error
        bias_px = prm.edge_bias_px * bias_gain
        # Colour and brightness are only needed where green can be: the relaxed box holds the strict one.
        second_look = _second_look(profile.green, self.profile.green)
        looks = (profile.green, second_look)
        white_box, orange_box = profile.white, profile.orange
        if normalised.noisy:
            # A brightened frame's hues scatter with its amplified noise and with the few raw levels a dark channel
            # takes (a raw green of 5 DN against 2 for red and blue), so the boxes open with the gain. The strict
            # box holds specks of noise there, and a speck taken for a disc hid the pad from the second look.
            hue = prm.dim_hue_widen_deg_per_gain * normalised.gain
            second_look = widened(second_look, hue)
            looks = (second_look,)
            # The marks are only looked for inside the disc, so their saturation may open too: the deck is outside.
            saturation = prm.dim_saturation_widen_per_gain * normalised.gain
            white_box, orange_box = widened(profile.white, hue, saturation), widened(profile.orange, hue, saturation)
        window = colour_window(image_bgr, second_look, _WINDOW_MARGIN_PX, _WINDOW_STEP_PX)
        if window is None:
            return self._nothing("no green disc in view")
        hsv = cv2.cvtColor(image_bgr[window], cv2.COLOR_BGR2HSV)  # the window's own: no colour is looked for beyond it
        gray = _convert_in_window(image_bgr, window, cv2.COLOR_BGR2GRAY)
        disc = None
        first_green = None
        for colour in looks:
            green = _segment_in_window(hsv, window, gray.shape, colour)
            if first_green is None:
                first_green = green
            disc = self._find_disc(image_bgr, gray, green, roll, pitch, window if normalised.noisy else None, window)
            if disc is not None:
                break
        att_cov = np.eye(2) * att_sigma**2
        if disc is not None and attitude is not None:
            tilt = self._rim_tilt(disc, roll, pitch, att_sigma, normalised.noisy)
            if tilt is not None:
                # Every later step levels with the fused tilt: the corners, the correlation and the checks too.
                roll, pitch, att_cov = tilt.roll, tilt.pitch, tilt.covariance
                disc = self._relevelled(disc, roll, pitch)
        region = disc.region if disc is not None else None
        if region is None:
            # Close above the pad the disc edge may be out of view: the H alone can still be used.
            region = green_hull(first_green, prm.min_disc_area_px, window=window)
        if region is None:
            return self._nothing("no green disc in view")
        rim_bias_px = disc.edge_bias_px * bias_gain if disc is not None else bias_px
        # Everything after the green mask only looks inside the pad's region of the frame (itself inside the window).
        rx, ry, rw, rh = cv2.boundingRect(region[window])
        rx, ry = rx + window[1].start, ry + window[0].start
        roi = (slice(ry, ry + rh), slice(rx, rx + rw))
        white = np.zeros_like(region)
        orange = np.zeros_like(region)
        roi_hsv = hsv[ry - window[0].start : ry - window[0].start + rh, rx - window[1].start : rx - window[1].start + rw]
        white[roi] = cv2.bitwise_and(segment(roi_hsv, white_box), region[roi])
        orange[roi] = cv2.bitwise_and(segment(roi_hsv, orange_box), region[roi])

        per_method: dict[str, PoseEstimate | None] = {name: None for name in METHOD_NAMES}
        circle_sim: Similarity | None = None
        yaw_meas = None
        match_peak = None  # how much of the pattern in view is like the model (the correlation's peak, 0–1)
        weak_hint = None  # a noisy frame's correlation too weak to be a yaw: it only says where to look for the H's corners
        if disc is not None:
            circle_sim = self._circle_similarity(disc)
            if disc.radius_px >= prm.yaw_min_disc_radius_px:
                evidence_o, evidence_w = _evidence(gray, roi)
                correlated = correlate_yaw(evidence_o, evidence_w, circle_sim.scale, circle_sim.tx, circle_sim.ty, roll, pitch, self.camera, self.pad, prm.yaw_bins, prm.yaw_mismatch_exponent, prm.yaw_correlation_sigma_scale)
                # The evidence is brightness, so a colour cast that moves the white and orange out of their boxes
                # does not switch the correlation off; but without their colour only a close match is the pattern.
                if correlated is not None and correlated.peak < prm.colourless_yaw_min_peak and not (orange[roi].any() or white[roi].any()):
                    correlated = None
                yaw_meas = self._resolve_half_turn(correlated, timestamp)
                match_peak = correlated.peak if correlated is not None else None
                if yaw_meas is None and normalised.noisy and correlated is not None:
                    weak_hint = correlated
            if yaw_meas is None and disc.radius_px >= 3 * prm.yaw_min_disc_radius_px:
                # Big enough to show its ring and H: without them a green circle is not our pad.
                inner = cv2.erode(region[roi], np.ones((5, 5), np.uint8))
                marks = cv2.countNonZero(cv2.bitwise_and(cv2.bitwise_or(orange[roi], white[roi]), inner))
                if marks < 0.01 * max(1, cv2.countNonZero(inner)):
                    return self._nothing("green disc without ring or H: not the pad")

        # Point features: hypotheses from the disc + correlation, the H polygon, and tracking, tried in
        # that order; each is scored by how many model corners it predicts where the image has one.
        disc_hyp = None
        yaw_seed = yaw_meas or weak_hint
        if circle_sim is not None and yaw_seed is not None:
            disc_hyp = Similarity(circle_sim.scale, yaw_seed.yaw, circle_sim.tx, circle_sim.ty, circle_sim.covariance, 0.0)

        def hypotheses():
            if disc_hyp is not None:
                yield disc_hyp, "disc"
            polygon = h_polygon(white, gray, 12.0, 0.015, 0, window=roi) if white[roi].any() else None
            hint = yaw_meas.yaw if yaw_meas is not None else (self._last.yaw if self._last is not None and self._last.yaw is not None else None)
            if polygon is not None and 4 <= len(polygon.inner) <= 6:
                inner_w = to_level_plane(polygon.inner, self.camera, roll, pitch)
                # approxPolyDP may add a vertex beside a corner: try every four of the concave vertices.
                for quad in itertools.combinations(range(len(polygon.inner)), 4):
                    for hyp in _hypotheses_from_inner_corners(inner_w[list(quad)], self.pad, hint):
                        yield hyp, "polygon"
            if self._last_similarity is not None and self._last is not None and timestamp - self._last.timestamp < 0.5:
                yield self._last_similarity, "tracking"

        best_points, best_hyp = None, None
        best_score = -1.0
        disc_vetoed = False
        for hyp, source in hypotheses():
            matched = self._refine_points(gray, hyp, roll, pitch)
            if matched is None or (len(matched[0]) < 3 and (hyp is not disc_hyp or weak_hint is not None)):
                continue
            if source == "tracking" and not _consistent(matched, sigma_limit=1.0 / self.focal):
                continue  # last frame's pose no longer explains this frame's corners
            agrees = circle_sim is None or _agrees(hyp, circle_sim, disc.radius_px, self.pad.disc_radius)
            if not agrees:
                # Consensus across methods: four or more corners found in this frame's H outline, agreeing
                # with each other, outvote a rim fit of part of the disc (tracking alone never does). A whole rim
                # is not outvoted: a shadow edge or a rope across the H cuts its outline into false corners.
                if source == "polygon" and not disc.complete and len(matched[0]) >= 4 and _consistent(matched, 1.0 / self.focal) and len(matched[0]) > best_score:
                    disc_vetoed = True
                    best_score, best_points, best_hyp = float(len(matched[0])), matched, hyp
                continue
            score = len(matched[0]) + (0.5 if hyp is disc_hyp else 0.0)
            if score > best_score:
                best_score, best_points, best_hyp = score, matched, hyp
                disc_vetoed = False
            if hyp is disc_hyp and len(matched[0]) >= 4:
                break  # the disc and the pattern agree with enough corners: no need to search further
        if disc_vetoed:
            disc, circle_sim, yaw_meas = None, None, None
            per_method["ellipse"] = per_method["arrow"] = None
        sigma_pt = prm.corner_sigma_px / self.focal
        sigma_edge = prm.edge_sigma_px / self.focal
        corner_sim = None
        if best_points is not None and len(best_points[0]) >= 2:
            try:
                corner_sim = solve_similarity(best_points[0], best_points[1], sigma_pt, np.zeros((0, 2)), self.pad.disc_radius, sigma_edge)
            except PoseSolveError:
                corner_sim = None
        if disc is None and best_points is not None and (corner_sim or best_hyp).scale * self.pad.h_leg_width_y * self.focal < 2 * prm.corner_window_px:
            # Without the rim nothing checks the H's corners, and legs narrower than cornerSubPix's window let it settle
            # beside them: 3.1–3.2 m up, corners alone sized the pad 12 % small and turned it 5.8° (seeds 2 and 4).
            best_points, corner_sim = None, None
        if corner_sim is not None and circle_sim is not None and self._corners_disagree(corner_sim, circle_sim, yaw_meas, disc.radius_px, rim_bias_px):
            # Methods that disagree beyond their σ are not fused: in motion blur six corners matched a pattern 8°
            # off and sized the pad 7 % small, where the rim and the arrow were right. The corners are left out.
            best_points, corner_sim = None, None

        fused_sim, used = None, ()
        if best_points is not None and len(best_points[0]) >= 1 and (disc is not None or len(best_points[0]) >= 2):
            edge_w = disc.edge_w if disc is not None else np.zeros((0, 2))
            start = corner_sim or best_hyp
            try:
                fused_sim = solve_similarity(best_points[0], best_points[1], sigma_pt, edge_w, self.pad.disc_radius, sigma_edge, initial=start)
                used = ("ellipse", "corners") if disc is not None else ("corners",)
                if yaw_meas is not None:
                    used += ("arrow",)
            except PoseSolveError:
                fused_sim = None
        if fused_sim is not None and circle_sim is not None and len(best_points[0]) == 1:
            # One corner turns the pattern about the rim's centre, so the rim's own error (a partial arc's, mostly)
            # turns it too: 0.4–0.8 m up such fixes were 2–3.4° off with a yaw σ of 0.5°.
            cov = fused_sim.covariance.copy()
            cov[1, 1] += self._turn_about_rim_centre_var(circle_sim, fused_sim.scale * float(np.hypot(*best_points[0][0])), disc.complete)
            fused_sim = dataclasses.replace(fused_sim, covariance=cov)
        if fused_sim is not None and yaw_meas is not None and len(best_points[0]) < 4:
            # Few corners: let the whole-pattern yaw share the vote (modulo the H's half-turn, decided below).
            fused_sim = _fuse_yaw(fused_sim, _nearest_half_turn(yaw_meas.yaw, fused_sim.yaw), yaw_meas.sigma)
        if fused_sim is None and yaw_meas is not None:
            # The pattern is correlated about the rim's centre, so the centre's error turns it too (0.4–0.5 m up, partial
            # views: 2.1–2.2° off with a yaw σ of 0.5°).
            turn_var = self._turn_about_rim_centre_var(circle_sim, circle_sim.scale * self._h_arm, disc.complete)
            fused_sim = Similarity(circle_sim.scale, yaw_meas.yaw, circle_sim.tx, circle_sim.ty, _with_yaw_var(circle_sim.covariance, math.sqrt(yaw_meas.sigma**2 + turn_var)), circle_sim.rms)
            used = ("ellipse", "arrow")
        yaw_observed = fused_sim is not None
        if fused_sim is None and circle_sim is not None:
            fused_sim, used = circle_sim, ("ellipse",)
        if fused_sim is None:
            return self._nothing("pad seen but no usable features", per_method)
        if normalised.noisy and (disc is None or not yaw_observed):
            # In amplified noise neither half is enough alone: a ragged rim mis-sizes the pad, and the H's
            # corners without a rim to check them against can fit the model a leg off.
            return self._nothing("dim frame: needs both the rim and the H or arrow", per_method)
        if normalised.noisy and disc.rim_points < prm.dim_noisy_min_rim_points:
            # A few rim points in noise can outline any blob: dusk's dark outer green lost, a rim fitted round the
            # H's half-size (8.7 m for 4.6 m, 13σ) once passed every other check.
            return self._nothing(f"dim frame: rim of {disc.rim_points} points", per_method)
        # Agreement before trust: the whole pad model must be where the pose puts it.
        contrast = part_contrast(gray, fused_sim, roll, pitch, self.camera, self._pad_samples, yaw_observed, image_bgr)
        why = model_disagrees(contrast, prm.agreement_min_contrast, with_h=yaw_observed)
        if why is not None:
            return self._nothing(why, per_method)
        half_turn = None
        if yaw_observed:
            fused_sim, half_turn = self._decide_half_turn(fused_sim, contrast, yaw_meas, timestamp)
            weak_match = yaw_meas is not None and yaw_meas.peak < prm.yaw_only_min_peak
            # One corner is no check of a yaw either: the H has eight leg ends alike, and a yaw that is off puts one of
            # them on it as readily (a partial view with a rope: 74° off, σ 1°).
            confirmed = "corners" in used and len(best_points[0]) >= 2
            if (half_turn != "arrow" or weak_match) and not confirmed and circle_sim is not None:
                # The yaw came from the arrow's correlation alone, and the arrow is not where it puts it (either way
                # round), or the pattern matched too little of itself there: nothing confirms that yaw (a rope across
                # the ring pulls the correlation 80° off; a sliver of the pad in view, or blur, matched 0.35 at 140°).
                fused_sim, used, yaw_observed, half_turn = circle_sim, ("ellipse",), False, None
            used = tuple(m for m in used if m != "arrow") + ((half_turn,) if half_turn is not None else ())
        residual = disc.rms_px if disc is not None else 0.0
        turn_px = self._corner_turn_px(disc, match_peak, bias_px)
        # A rim read on the full-resolution brightness sizes the pad better than its colour edge or the corners alone.
        size_rel = prm.brightness_rim_scale_sigma_rel if disc is not None and disc.ramp_px is not None else prm.scale_sigma_rel
        fused_sim = self._with_systematic(fused_sim, rim_bias_px if disc is not None else bias_px, turn_px if "corners" in used else 0.0, size_rel)
        if circle_sim is not None:
            circle_sim = self._with_systematic(circle_sim, rim_bias_px, 0.0, size_rel)
        if corner_sim is not None:
            corner_sim = self._with_systematic(corner_sim, bias_px, turn_px, prm.scale_sigma_rel)
        estimate = self._report(fused_sim, roll, pitch, att_cov, yaw_observed, half_turn is not None, timestamp, used, residual)
        if estimate is None:
            return self._nothing("pose out of range", per_method)
        # The image's own height σ (the pad's size, h = 1/s): the tilt prior's share is not the image's to answer for,
        # and without navdata (30°) it alone would refuse every view off the image's centre.
        sigma_z = math.sqrt(max(float(fused_sim.covariance[0, 0]), 0.0)) / fused_sim.scale**2
        if sigma_z > prm.max_height_sigma_rel * estimate.z:
            # A short arc fits circles of many sizes: such a fix knows little, and the narrow direction of its
            # covariance (4 mm across a σ of 1.4 m, 0.4 m off at 0.68 m under glare) would mislead the filter.
            return self._nothing(f"height σ {sigma_z:.2f} m is {sigma_z / estimate.z:.0%} of {estimate.z:.2f} m: too little rim to size the pad", per_method)
        if circle_sim is not None:
            rim_relative = self._relative(circle_sim, roll, pitch, att_cov)  # the rim's and the arrow's: same but for the yaw
            rim = circle_sim if half_turn is None else Similarity(circle_sim.scale, fused_sim.yaw, circle_sim.tx, circle_sim.ty, _with_yaw_var(circle_sim.covariance, math.sqrt(max(fused_sim.covariance[1, 1], 0.0))), circle_sim.rms)
            rim_estimate = self._report(rim, roll, pitch, att_cov, half_turn is not None, half_turn is not None, timestamp, ("ellipse",), disc.rms_px, rim_relative)
            # The rim placed with the frame's yaw when there is one; the rim itself never shows a yaw.
            per_method["ellipse"] = None if rim_estimate is None else dataclasses.replace(rim_estimate, yaw=None)
            if half_turn == "arrow" and yaw_meas is not None:
                arrow_yaw = _nearest_half_turn(yaw_meas.yaw, fused_sim.yaw)
                with_yaw = Similarity(circle_sim.scale, arrow_yaw, circle_sim.tx, circle_sim.ty, _with_yaw_var(circle_sim.covariance, yaw_meas.sigma), circle_sim.rms)
                per_method["arrow"] = self._report(with_yaw, roll, pitch, att_cov, True, True, timestamp, ("arrow",), disc.rms_px, rim_relative)
        if corner_sim is not None:
            # The H's corners alone leave the half-turn open: they take the frame's decision, or report both.
            aligned = corner_sim if abs(wrap_angle(corner_sim.yaw - fused_sim.yaw)) < math.pi / 2 else half_turned(corner_sim)
            per_method["corners"] = self._report(aligned, roll, pitch, att_cov, True, half_turn is not None, timestamp, ("corners",), corner_sim.rms * prm.corner_sigma_px)
        if half_turn is not None:
            self._last, self._last_similarity = estimate, fused_sim
        if disc is not None and prm.adaptive.enabled and disc.rms_px < prm.adaptive.min_confidence_px and half_turn is not None:
            self._learn(image_bgr, fused_sim, roll, pitch)
        features = self._features(disc, best_points, fused_sim, roll, pitch, half_turn is not None, per_method)
        return VisionResult(estimate, per_method, features, self.name, "fused")

    def _turn_about_rim_centre_var(self, circle: Similarity, arm: float, complete: bool) -> float:
        """Yaw variance from turning a feature ``arm`` from the rim's centre (level-plane units) about a centre that a
        partial arc places uncertainly (its fit's centre variance, the arc's bending edge error included). A whole rim
        centres the pattern where it is, and a shift the whole view shares moves the feature with the centre: neither
        turns it (4–5 m up at noon the arrow's yaws were 0.15° off, RMS, where this term had claimed 2–3°)."""
        if complete:
            return 0.0
        centre_var = 0.5 * (circle.covariance[2, 2] + circle.covariance[3, 3])
        return centre_var / max(arm, 1e-9) ** 2

    def _corners_disagree(self, corners: Similarity, circle: Similarity, yaw_meas: YawMeasurement | None, radius_px: float, bias_px: float) -> bool:
        """Whether the H's corners alone size the pad unlike the rim, or turn it unlike the arrow's correlation
        (modulo the H's half-turn), by more than ``method_agreement_sigma`` of their joint σ. Each side's share of
        the frame's edge error counts (it is not common to both)."""
        limit = self.params.method_agreement_sigma
        edge_var = (circle.scale * bias_px / max(radius_px, 1e-9)) ** 2
        if abs(corners.scale - circle.scale) > limit * math.sqrt(corners.covariance[0, 0] + circle.covariance[0, 0] + 2.0 * edge_var):
            return True
        if yaw_meas is None:
            return False
        turn = wrap_angle(corners.yaw - _nearest_half_turn(yaw_meas.yaw, corners.yaw))
        arm_px = corners.scale * self._h_arm * self.focal
        yaw_var = corners.covariance[1, 1] + yaw_meas.sigma**2 + 2.0 * (bias_px / max(arm_px, 1e-9)) ** 2 + 2.0 * math.radians(self.params.yaw_sigma_floor_deg) ** 2
        return abs(turn) > limit * math.sqrt(yaw_var)

    def _decide_half_turn(self, sim: Similarity, contrast, yaw_meas: YawMeasurement | None, timestamp: float) -> tuple[Similarity, str | None]:
        """Which of the H's two half-turns this frame shows: ``(pose, "arrow")``, ``(pose, "tracking")`` or ``(pose, None)``.

        The arrow decides when it is bright where one hypothesis puts it and not where the other does; when it
        is too small to judge by sampling but its annulus is in view, a clear correlation vote decides (that is
        how 10 m works); otherwise a recent tracked yaw decides, and without one the frame cannot tell.
        """
        twin = half_turned(sim)
        mine_seen, twin_seen = half_turn_evidence(contrast, self.params.agreement_min_contrast)
        # Something bright but unlike the arrow at the other place (a rope, glare) may hide the arrow there.
        if mine_seen is ArrowSeen.FOUND and twin_seen in (ArrowSeen.ABSENT, ArrowSeen.UNSEEN):
            return sim, "arrow"
        if twin_seen is ArrowSeen.FOUND and mine_seen in (ArrowSeen.ABSENT, ArrowSeen.UNSEEN):
            return twin, "arrow"
        judged = mine_seen is not ArrowSeen.UNSEEN or twin_seen is not ArrowSeen.UNSEEN
        tracked = self._tracked_yaw(timestamp)
        if not judged and yaw_meas is not None and yaw_meas.arrow_zone_used and contrast is not None:
            voted = sim if abs(wrap_angle(yaw_meas.yaw - sim.yaw)) < math.pi / 2 else twin
            in_view = contrast.arrow_in_view if voted is sim else contrast.twin_in_view
            # Only where the arrow is too small to sample: a resolvable arrow that sampled neither bright nor
            # green (glare or a shadow across it) leaves the half-turn open, whatever the correlation says;
            # a close vote too (a shadow edge across the disc tips it: every wrong half-turn seen had a margin ≤ 0.22).
            sampled = (contrast.arrow if voted is sim else contrast.twin) is not None
            # With a recent yaw to follow, only a strong vote (margin above 0.25) may turn it by half a turn.
            agrees_with_track = tracked is None or abs(wrap_angle(voted.yaw - tracked)) < math.pi / 2
            if in_view and not sampled and yaw_meas.margin > self.params.half_turn_vote_margin and (agrees_with_track or yaw_meas.margin > 0.25):
                return voted, "arrow"
        if tracked is not None:
            return (sim if abs(wrap_angle(sim.yaw - tracked)) < math.pi / 2 else twin), "tracking"
        return sim, None

    def _corner_turn_px(self, disc: _Disc | None, match_peak: float | None, bias_px: float) -> float:
        """The px of error the H's corners share in turning the pattern. A shared shift or growth of the H does not
        turn it (the H is symmetric). A blur does, along its direction, so one part grows with how much wider than
        sharp the rim's brightness step is; what hides or shades part of the H (a rope, a shadow's edge) does too,
        so the other is the share of the pattern unlike the model (one minus the correlation's peak) times the
        largest move of a corner the fit keeps (``corner_outlier_px``).
        Without both measured, the shared edge error ``bias_px`` stands in.
        """
        if disc is None or disc.ramp_px is None or match_peak is None:
            return bias_px
        prm = self.params
        blur = prm.blur_turn_px_per_px * math.sqrt(max(0.0, disc.ramp_px**2 - prm.sharp_ramp_px**2))
        return math.hypot(blur, prm.corner_outlier_px * (1.0 - match_peak))

    def _with_systematic(self, sim: Similarity, bias: float, turn_px: float, size_rel: float) -> Similarity:
        """Add the error every feature of a frame shares: an edge or corner found ``bias`` px off in the same way
        everywhere (blur, compression, colour bleeding at the rim; ``edge_bias_px``, more in a brightened frame)
        does not average out over many points.

        A common radial shift scales the pad by ``bias / radius_px``; a common sideways one moves its centre by
        ``bias`` pixels; corners that share ``turn_px`` of error (``_corner_turn_px``; 0 for a yaw the corners did not
        give: one from the correlation alone carries its mismatch in its own σ) turn the pattern by
        ``turn_px / arm_px`` radians (the H's half size in pixels), and no yaw is known better than
        ``yaw_sigma_floor_deg`` (close above the pad, where ``arm_px`` is large). Whatever its pixels, no fix sizes
        the pad better than ``size_rel``.
        """
        radius_px = sim.scale * self.pad.disc_radius * self.focal
        cov = sim.covariance.copy()
        cov[0, 0] += (sim.scale * bias / max(radius_px, 1e-9)) ** 2 + (sim.scale * size_rel) ** 2
        if cov[1, 1] < 1.0:  # a yaw that was measured (an unknown one already spans the circle)
            arm_px = sim.scale * self._h_arm * self.focal
            cov[1, 1] += (turn_px / max(arm_px, 1e-9)) ** 2 + math.radians(self.params.yaw_sigma_floor_deg) ** 2
        cov[2, 2] += (bias / self.focal) ** 2
        cov[3, 3] += (bias / self.focal) ** 2
        return Similarity(sim.scale, sim.yaw, sim.tx, sim.ty, cov, sim.rms)

    def _tracked_yaw(self, timestamp: float) -> float | None:
        last = self._last
        if last is not None and last.yaw is not None and 0.0 <= timestamp - last.timestamp <= _TRACK_MAX_AGE_S:
            return last.yaw
        return None

    def _report(self, sim: Similarity, roll: float, pitch: float, att_cov: np.ndarray, yaw_observed: bool, half_turn_known: bool, timestamp: float, methods: tuple[str, ...], residual_px: float, relative: tuple[np.ndarray, np.ndarray] | None = None) -> PoseEstimate | None:
        """The estimate of the kind the frame supports: full pose, both half-turns (ambiguous), or relative only.

        ``relative``: ``_relative(sim)`` when the caller has it already (the rim's reports differ only in the yaw,
        which it does not see); computed here otherwise.
        """
        if relative is None:
            relative = self._relative(sim, roll, pitch, att_cov)
        if relative is None:
            return None
        rel, rel_cov = relative
        if yaw_observed and half_turn_known:
            return self._estimate(sim, roll, pitch, att_cov, True, timestamp, methods, residual_px, relative)
        cov = np.zeros((4, 4))
        cov[:3, :3] = rel_cov
        if not yaw_observed:
            cov[3, 3] = math.pi**2 / 3  # an unknown angle, uniform on the circle
            return PoseEstimate(timestamp, None, None, float(-rel[2]), None, cov, methods, float(residual_px), rel, rel_cov)
        hypotheses = []
        for hyp in (sim, half_turned(sim)):
            full = self._estimate(hyp, roll, pitch, att_cov, True, timestamp, methods, residual_px)
            if full is None:
                return None
            hypotheses.append(full)
        cov[3, 3] = hypotheses[0].covariance[3, 3]
        return PoseEstimate(timestamp, None, None, float(-rel[2]), None, cov, methods, float(residual_px), rel, rel_cov, tuple(hypotheses))

    def _relative(self, sim: Similarity, roll: float, pitch: float, att_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Pad centre minus body origin in the level body frame, and its 3×3 covariance: the pose at yaw 0, negated.

        Frame Y (see ``estimation.pose``) is the level body frame, so no yaw enters; the similarity's yaw row is
        dropped from the covariance for the same reason.
        """
        level = Similarity(sim.scale, 0.0, sim.tx, sim.ty, _with_yaw_var(sim.covariance, 0.0), sim.rms)
        pose, cov = body_pose_with_covariance(level, roll, pitch, att_cov, self.camera, True, 0.0, self.pad.disc_radius)
        if not (np.isfinite(pose).all() and 0.05 < pose[2] < 60.0):
            return None
        return -pose[:3], cov[:3, :3]

    # -- pieces

    def _resolve_half_turn(self, meas: YawMeasurement | None, timestamp: float) -> YawMeasurement | None:
        """The pattern's yaw, or None when there is no clear pattern (not our pad).

        Its half-turn is only a proposal here: ``_decide_half_turn`` settles it against the arrow's place.
        With a recent yaw to follow, a weak arrow vote (margin below 0.25) proposes the tracked half-turn.
        """
        if meas is None or meas.peak < 0.3:
            return None
        tracked = self._tracked_yaw(timestamp)
        if tracked is None:
            return meas
        near = min((meas.yaw, meas.alternative), key=lambda y: abs(wrap_angle(y - tracked)))
        if near != meas.yaw and meas.margin < 0.25:
            return YawMeasurement(near, meas.sigma, meas.peak, meas.margin, meas.yaw, meas.arrow_zone_used)
        return meas

    def _nothing(self, why: str, per_method: dict | None = None) -> VisionResult:
        return VisionResult(None, per_method or {name: None for name in METHOD_NAMES}, Features(), self.name, None, why)

    def _find_disc(self, image_bgr: np.ndarray, gray: np.ndarray, green: np.ndarray, roll: float, pitch: float, noisy_window: tuple[slice, slice] | None = None, window: tuple[slice, slice] | None = None) -> _Disc | None:
        """The green disc's rim and circle, or None. ``noisy_window``: a noisy (brightened) frame's colour window,
        where ``gray`` is valid; None for any other frame. ``window``: the colour window, which holds all of ``green``."""
        prm = self.params
        noisy = noisy_window is not None
        # Amplified noise scatters a dim frame's rim points wider: the fit's limits open with it.
        outlier_px, max_rms_px = (prm.dim_noisy_edge_outlier_px, prm.dim_noisy_max_rim_rms_px) if noisy else (prm.edge_outlier_px, _MAX_RIM_RMS_PX)
        refit_contrast = prm.dim_noisy_luma_refit_min_contrast_dn if noisy else prm.luma_refit_min_contrast_dn
        contour = disc_contour(green, prm.min_disc_area_px, window)
        if contour is None:
            return None
        h, w = green.shape
        normals_all = contour_normals(contour, green)
        keep = interior_mask(contour, (h, w))
        candidates, normals = contour[keep].astype(np.float64), normals_all[keep]
        if len(candidates) < 12:
            return None
        if len(candidates) > prm.edge_points_max:
            pick = np.linspace(0, len(candidates) - 1, prm.edge_points_max).astype(int)
            candidates, normals = candidates[pick], normals[pick]
        x, y, bw, bh = cv2.boundingRect(contour.reshape(-1, 1, 2))
        m = int(math.ceil(prm.edge_search_px)) + 3
        x0, y0, x1, y1 = max(0, x - m), max(0, y - m), min(w, x + bw + m), min(h, y + bh + m)
        scalar = greenness(image_bgr[y0:y1, x0:x1])
        # Contour pixels are the disc's outermost pixels; the edge is about half a pixel further out. The crossing is
        # read again from a window centred on the first: a window off the edge (a blurred or shadowed disc's mask
        # shrinks) cuts its ramp short on one side and moves the half-way level (far discs in blur were 5 % small).
        start = candidates + 0.5 * normals - (x0, y0)
        refined = refine_edge_points(scalar, start, normals, prm.edge_search_px, kept=True, passes=2)
        fit = None
        if refined.points.shape[0] >= 12:
            fit = self._robust_rim(image_bgr, green, refined.points + (x0, y0), normals[refined.kept], roll, pitch, outlier_px)
        if fit is None and noisy:
            # Compressed dark colour is blocky (16-px blocks of chroma at dusk): the mask's outline strays from the
            # rim by more than the search and its normals point anywhere. The rim is searched again, wider, on the
            # brightness (full resolution, finer quantised), along the normals of a circle fitted to the outline.
            again = self._rim_around_coarse_circle(gray, noisy_window, candidates, roll, pitch)
            if again is not None:
                fit = self._robust_rim(image_bgr, green, again[0], again[1], roll, pitch, outlier_px)
                x0, y0, x1, y1 = again[2]
        if fit is None:
            return None
        params, res, edge_px, edge_w = fit
        rms_px = math.sqrt(mean(res**2)) * self.focal
        # The H.264 stream carries colour at half resolution, so the rim's size is read again from the
        # full-resolution brightness step (the pad's green is darker than the deck); its centre stays with
        # the colour edge, which the deck's brightness texture cannot pull sideways.
        refit = self._luma_refit(gray, (x0, y0, x1, y1), edge_px, edge_w, params, roll, pitch, refit_contrast)
        if refit is None and noisy and prm.dim_noisy_refit_pool > 1:
            # A dark frame's step is lost in its amplified noise point by point (dusk_dark: 1 fix in 7 had a
            # brightness rim, and its colour-edge heights were 3–4 times as far off): read on pooled profiles.
            refit = self._luma_refit(gray, (x0, y0, x1, y1), edge_px, edge_w, params, roll, pitch, prm.dim_noisy_pooled_refit_min_contrast_dn, prm.dim_noisy_refit_pool, prm.dim_noisy_refit_size_tolerance_px)
        edge_bias_px = prm.colour_edge_bias_px
        ramp_px, sharp = None, False
        rim_points = len(edge_px)
        if refit is not None:
            params, edge_px, edge_w, ramp_px, rim_points = refit
            sharp = ramp_px <= prm.sharp_rim_max_ramp_px
            # A sharp step is found where it is; one that blur or compression widened, only to within a share of it.
            edge_bias_px = prm.sharp_rim_edge_bias_px if sharp else prm.edge_bias_px
        radius_px = params[0] * self.pad.disc_radius * self.focal
        if rms_px > max_rms_px or not (0.02 < params[0] < 20.0):
            return None
        region = hull_mask(contour, (h, w))
        border_w = to_level_plane(contour[~keep].astype(np.float64), self.camera, roll, pitch)
        border_w = border_w[np.isfinite(border_w).all(axis=1)]
        # The noisy frame's limit: its colour mask strays past a rim read on the brightness by as much as its points.
        if border_inside(border_w, params, self.pad.disc_radius, outlier_px / self.focal) < prm.min_border_inside:
            return None  # the green meets the border outside the circle: fitted to a sliver, which fits circles of many sizes
        # The disc holds all the green around it: a circle fitted to part of the rim (the rest lost in dusk noise or
        # glare) or to one piece of a disc a rope cuts in two leaves green just outside it.
        tolerance = prm.green_tolerance_px / self.focal + prm.green_tolerance_rel * params[0] * self.pad.disc_radius
        if border_inside(_green_near(green, params, self.pad.disc_radius, self.camera, roll, pitch), params, self.pad.disc_radius, tolerance) < prm.min_green_inside:
            return None
        return _Disc(params, edge_px, edge_w, rms_px, radius_px, region, bool(keep.all()), edge_bias_px, ramp_px, sharp, rim_points)

    def _rim_tilt(self, disc: _Disc, roll: float, pitch: float, navdata_sigma: float, noisy: bool) -> TiltFix | None:
        """The tilt the rim's shape and the navdata agree on, or None where the rim cannot be trusted to show it.

        Only a whole rim read on a sharp brightness step: its points on the colour edge alone are blocky, a blurred
        step lets them wander along the blur (seeds 2–4, motion blur: tilts 1–9° off with σ 0.1–0.6°), a noisy
        frame's scatter (dusk_dark: 2–4° off), and an arc cut by the view's border bent its fit 2σ the same way on
        every noise draw (0.42 m up, tilted 8°: 2.2–3.1° for 0.8°).
        """
        prm = self.params.rim_tilt
        if not prm.enabled or noisy or not disc.complete or not disc.sharp:
            return None
        measured = measure_tilt(disc.edge_px, self.camera, roll, pitch, disc.params, self.pad.disc_radius, self.params.edge_sigma_px, prm)
        if measured is None or measured.rms_px > prm.max_rms_px:
            return None  # edge points off any circle (a rope or a foot on the rim): their shape is not the tilt's
        return fuse_tilt(measured, roll, pitch, navdata_sigma, math.radians(prm.sigma_floor_deg), prm.gate_chi2)

    def _relevelled(self, disc: _Disc, roll: float, pitch: float) -> _Disc:
        """The disc's rim levelled with another tilt, and its circle fitted there again."""
        edge_w = to_level_plane(disc.edge_px, self.camera, roll, pitch)
        try:
            params, _ = fit_circle(edge_w, self.pad.disc_radius, initial=disc.params)
        except PoseSolveError:
            return disc
        return dataclasses.replace(disc, params=params, edge_w=edge_w, radius_px=params[0] * self.pad.disc_radius * self.focal)

    def _robust_rim(self, image_bgr: np.ndarray, green: np.ndarray, edge_px: np.ndarray, normals: np.ndarray, roll: float, pitch: float, outlier_px: float) -> tuple | None:
        """The rim's circle fitted robustly to edge points with their outward normals (image pixels):
        ``(params, residuals, edge_px, edge_w)`` of the points kept, or None when most are not one circle."""
        # The disc's rim borders deck or sea; a green edge against the orange ring or the white H is
        # an inner edge (close above the pad) and must not be fitted as the rim.
        outside = _sample_bgr(image_bgr, edge_px + 2.0 * normals)
        darkest = outside.min(axis=1)
        white = _white_above(image_bgr, green) if np.any(darkest >= _WHITE_MIN_DN) else _WHITE_MIN_DN
        rim = ((outside[:, 2] - outside[:, 0]) < 60) & (darkest < white)
        edge_px = edge_px[rim]
        edge_w = to_level_plane(edge_px, self.camera, roll, pitch)
        ok = np.isfinite(edge_w).all(axis=1)
        edge_px, edge_w = edge_px[ok], edge_w[ok]
        if len(edge_w) < 12:
            return None
        found = len(edge_w)
        try:
            params, res = fit_circle(edge_w, self.pad.disc_radius)
            final_limit = outlier_px / self.focal
            for k in range(4):
                limit = final_limit
                if k < 3:  # robust passes at 3, 2, 1 × the residuals' spread: a straight rope edge along part of the
                    # outline pulls the first fit off the arc, and one cut from 3σ to the final limit lost the rim
                    limit = max(limit, (3.0 - k) * 1.4826 * median(np.abs(res - median(res))))
                inl = np.abs(res) < limit
                if inl.sum() < max(12, 0.5 * found):
                    return None  # most of the outline is not one circle: not a disc
                if inl.all() and limit <= final_limit:
                    break  # nothing to drop at the final limit: every later pass would fit the same points again
                edge_px, edge_w = edge_px[inl], edge_w[inl]
                params, res = fit_circle(edge_w, self.pad.disc_radius, initial=params)
        except PoseSolveError:
            return None
        return params, res, edge_px, edge_w

    def _rim_around_coarse_circle(self, gray: np.ndarray, window: tuple[slice, slice], outline_px: np.ndarray, roll: float, pitch: float) -> tuple | None:
        """Rim points on the brightness step along a coarse circle's normals: ``(edge_px, normals, box)`` or None.

        The circle is fitted to the green's whole outline, whose blocks stray either way. The search spans
        ``dim_rim_search_rel`` of its radius each way (the orange ring lies a third of the radius inside), on the
        brightness smoothed by ``dim_rim_blur_px``: a symmetric blur leaves the half-way crossing of a step in place.
        Only inside ``window``: ``gray`` holds nothing beyond it.
        """
        prm = self.params
        outline_w = to_level_plane(outline_px, self.camera, roll, pitch)
        outline_w = outline_w[np.isfinite(outline_w).all(axis=1)]
        if len(outline_w) < 12:
            return None
        try:
            coarse, _ = fit_circle(outline_w, self.pad.disc_radius)
        except PoseSolveError:
            return None
        radius_w = coarse[0] * self.pad.disc_radius
        radius_px = radius_w * self.focal
        if not 2.0 < radius_px < 5000.0:
            return None
        count = int(np.clip(math.pi * radius_px, 48, prm.edge_points_max))  # a point every 2 px of rim
        angle = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
        unit = np.column_stack((np.cos(angle), np.sin(angle)))
        rim_w = coarse[1:] + radius_w * unit
        on = from_level_plane(rim_w, self.camera, roll, pitch)
        normals = self._outward_normals(rim_w, coarse[1:], on, roll, pitch)
        half = max(prm.edge_search_px, prm.dim_rim_search_rel * radius_px)
        rows, cols = window
        ends = on[:, None, :] + normals[:, None, :] * np.array([-half, half])[None, :, None]
        inside = np.isfinite(ends).all(axis=(1, 2))
        ex, ey = ends[inside, :, 0], ends[inside, :, 1]
        inside[inside] = ((ex >= cols.start + 2) & (ex < cols.stop - 2) & (ey >= rows.start + 2) & (ey < rows.stop - 2)).all(axis=1)
        if inside.sum() < 12:
            return None
        on, normals, ends = on[inside], normals[inside], ends[inside]
        m = int(math.ceil(prm.edge_search_px)) + 3
        x0, y0 = (max(start, int(v) - m) for v, start in zip(ends.reshape(-1, 2).min(axis=0), (cols.start, rows.start)))
        x1, y1 = (min(lim, int(v) + m + 1) for v, lim in zip(ends.reshape(-1, 2).max(axis=0), (cols.stop, rows.stop)))
        darkness = -cv2.GaussianBlur(gray[y0:y1, x0:x1].astype(np.float32), (0, 0), prm.dim_rim_blur_px)  # the green is darker than the deck
        refined = refine_edge_points(darkness, on - (x0, y0), normals, half, kept=True)
        if len(refined.points) < 12:
            return None
        return refined.points + (x0, y0), normals[refined.kept], (x0, y0, x1, y1)

    def _outward_normals(self, points_w: np.ndarray, centre_w: np.ndarray, points_px: np.ndarray, roll: float, pitch: float) -> np.ndarray:
        """Image-plane unit normals pointing away from ``centre_w`` at level-plane points (``points_px`` their image):
        a step of one pixel's worth outward on the level plane, mapped back into the image."""
        d = points_w - centre_w
        outward = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        normals = from_level_plane(points_w + outward * (1.0 / self.focal), self.camera, roll, pitch) - points_px
        return normals / np.maximum(np.hypot(normals[:, 0], normals[:, 1]), 1e-12)[:, None]

    def _luma_refit(self, gray, box, edge_px, edge_w, params, roll, pitch, min_contrast, pool=1, size_tolerance_px=0.0):
        """Re-measure the rim on the full-resolution brightness step and refit the circle.

        Compressed video (H.264, 4:2:0) carries colour at half resolution and shifts it by up to half a
        pixel against brightness, which biases a colour edge; the pad's green is darker than the deck,
        so the brightness step is the sharper, unbiased rim. The colour edge only seeds it. A point's step
        must reach ``min_contrast`` (DN).

        With ``pool`` > 1 the step is read on the mean profile of ``pool`` consecutive points of the colour
        circle (not of its blocky edge), and that rim may size the disc ``size_tolerance_px`` from the colour
        edge (or 3 %, whichever is more). Returns the circle, its points (px and level plane), the steps' median
        width and how many points it rests on.
        """
        x0, y0, x1, y1 = box
        luma = -gray[y0:y1, x0:x1].astype(np.float32)
        if pool > 1:
            edge_w, edge_px = self._on_circle(edge_w, params, roll, pitch)
            normals = self._outward_normals(edge_w, params[1:], edge_px, roll, pitch)
            refined = refine_pooled_edge_points(luma, edge_px - (x0, y0), normals, pool, self.params.edge_search_px, min_contrast=min_contrast)
        else:
            normals = self._outward_normals(edge_w, params[1:], edge_px, roll, pitch)  # the colour edge's points, already mapped
            refined = refine_edge_points(luma, edge_px - (x0, y0), normals, self.params.edge_search_px, min_contrast=min_contrast, passes=2, ramp=True)
        runs = len(edge_px) / pool  # the profiles read
        if len(refined.points) < max(12, 0.6 * runs):
            return None
        px = refined.points + (x0, y0)
        lw = to_level_plane(px, self.camera, roll, pitch)
        try:
            fitted, res = fit_circle(lw, self.pad.disc_radius, initial=params)
            inl = np.abs(res) * self.focal < self.params.edge_outlier_px
            if inl.sum() < max(12, 0.5 * runs):
                return None
            px, lw = px[inl], lw[inl]
            fitted, res = fit_circle(lw, self.pad.disc_radius, initial=fitted)
        except PoseSolveError:
            return None
        # Both edges must describe the same disc; otherwise keep the colour edge.
        radius_px = params[0] * self.pad.disc_radius * self.focal
        if abs(fitted[0] / params[0] - 1.0) > max(0.03, size_tolerance_px / radius_px) or np.hypot(*(fitted[1:] - params[1:])) * self.focal > 3.0:
            return None
        return fitted, px, lw, float(np.median(refined.ramp_px)), len(px) * pool

    def _on_circle(self, points_w: np.ndarray, params: np.ndarray, roll: float, pitch: float) -> tuple[np.ndarray, np.ndarray]:
        """The fitted circle's points (level plane, image) at the angles of ``points_w``, in order round it: a
        blocky colour edge's points stray from the rim by a block's step, the circle's run smoothly along it."""
        d = points_w - params[1:]
        angle = np.sort(np.arctan2(d[:, 1], d[:, 0]))
        on_w = params[1:] + params[0] * self.pad.disc_radius * np.column_stack((np.cos(angle), np.sin(angle)))
        return on_w, from_level_plane(on_w, self.camera, roll, pitch)

    def _circle_similarity(self, disc: _Disc) -> Similarity:
        s, tx, ty = disc.params
        r = self.pad.disc_radius
        # Gauss–Newton covariance of (s, tx, ty) from the edge geometry.
        d = disc.edge_w - (tx, ty)
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        jac = np.column_stack((-np.full(len(d), r), -d[:, 0] / dist, -d[:, 1] / dist))
        sigma = max(self.params.edge_sigma_px, disc.rms_px) / self.focal
        try:
            inv = np.linalg.inv(jac.T @ jac)
            c3 = inv * sigma**2 + _arc_bias_covariance(inv @ jac.T, d, disc.edge_bias_px / self.focal)
        except np.linalg.LinAlgError:
            c3 = np.eye(3)
        cov = np.zeros((4, 4))
        cov[_SCALE_AND_CENTRE] = c3
        cov[1, 1] = (math.pi**2) / 3  # the rim says nothing about the yaw
        return Similarity(float(s), 0.0, float(tx), float(ty), cov, disc.rms_px / self.params.edge_sigma_px)

    def _estimate(self, sim: Similarity, roll: float, pitch: float, att_cov: np.ndarray, yaw_observed: bool, timestamp: float, methods: tuple[str, ...], residual_px: float, relative: tuple[np.ndarray, np.ndarray] | None = None) -> PoseEstimate | None:
        """The full pose, carrying ``relative`` (``_relative``'s position and covariance) when given."""
        pose, cov = body_pose_with_covariance(sim, roll, pitch, att_cov, self.camera, yaw_observed, math.pi / math.sqrt(3), self.pad.disc_radius)
        if not (np.isfinite(pose).all() and 0.05 < pose[2] < 60.0):
            return None
        rel, rel_cov = relative if relative is not None else (None, None)
        return PoseEstimate(timestamp, float(pose[0]), float(pose[1]), float(pose[2]), float(pose[3]) if yaw_observed else None, cov, methods, float(residual_px), rel, rel_cov)

    def _refine_points(self, gray: np.ndarray, hyp: Similarity, roll: float, pitch: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Project the model's point features with a hypothesis, refine them in the image, keep those that agree.

        A hypothesis from the four inner corners puts the legs' ends a few pixels off close above the pad (it
        extrapolates them): when some corners in view were not confirmed, those that were predict them once more.
        """
        first = self._refine_from(gray, hyp, roll, pitch)
        if first is None:
            return None
        matched, in_view = first
        if len(matched[0]) < 2 or len(matched[0]) == in_view:
            return matched
        try:
            again = solve_similarity(matched[0], matched[1], self.params.corner_sigma_px / self.focal, np.zeros((0, 2)), self.pad.disc_radius, 1.0, initial=hyp)
        except PoseSolveError:
            return matched
        second = self._refine_from(gray, again, roll, pitch)
        return second[0] if second is not None and len(second[0][0]) > len(matched[0]) else matched

    def _refine_from(self, gray: np.ndarray, hyp: Similarity, roll: float, pitch: float) -> tuple[tuple[np.ndarray, np.ndarray], int] | None:
        """One refinement: ((model points, level-plane points) that agree, how many model points were in view)."""
        prm = self.params
        leg_px = self.pad.h_leg_width_y * hyp.scale * self.focal
        reach = int((leg_px - 1) // 2)  # a window wider than half a leg would take in the next corner
        window = min(prm.corner_window_px, reach)
        if window < 2:
            return None
        predicted = from_level_plane(hyp.apply(self._model_points), self.camera, roll, pitch)
        h, w = gray.shape
        margin = window + 2
        ok = np.isfinite(predicted).all(axis=1)
        ok &= (predicted[:, 0] >= margin) & (predicted[:, 0] < w - margin) & (predicted[:, 1] >= margin) & (predicted[:, 1] < h - margin)
        if ok.sum() < 1:
            return None
        criteria = (cv2.TERM_CRITERIA_MAX_ITER + cv2.TERM_CRITERIA_EPS, 30, 0.005)
        start = predicted[ok].astype(np.float32).reshape(-1, 1, 2)
        search = min(prm.corner_search_px, reach)
        if search >= 2 * window:
            # Close up a small window started a few pixels off stops short of the corner; a wide one reaches it
            # but fits straight lines to edges the lens bends. The wide window finds it, the small one places it.
            # Farther up, where the legs are narrow, a hypothesis is off by less (and motion blur smears corners
            # into what a wider window takes for one).
            inside = np.all((start[:, 0] >= search + 2) & (start[:, 0] < (w - search - 2, h - search - 2)), axis=1)
            if inside.any():
                start[inside] = cv2.cornerSubPix(gray, start[inside].copy(), (search, search), (-1, -1), criteria)
        refined = cv2.cornerSubPix(gray, start.copy(), (window, window), (-1, -1), criteria).reshape(-1, 2).astype(np.float64)
        moved = np.hypot(*(refined - predicted[ok]).T)
        agree = (moved < prm.corner_outlier_px) & is_corner(gray, refined, window + 1)
        if agree.sum() < 1:
            return None
        model = self._model_points[ok][agree]
        w_pts = to_level_plane(refined[agree], self.camera, roll, pitch)
        return (model, w_pts), int(ok.sum())

    def _learn(self, image_bgr: np.ndarray, sim: Similarity, roll: float, pitch: float) -> None:
        """Re-learn the colour boxes from pixels the confident pose says are green, orange or white."""
        prm = self.params.adaptive
        px_per_m = sim.scale * self.focal
        # Sample only where each colour is at least a few pixels wide, so no pixel straddles an edge.
        wide = {
            "green": (self.pad.disc_radius - self.pad.arrow_distance) * px_per_m >= 4,
            "orange": self.pad.ring_width * px_per_m >= 4,
            "white": self.pad.h_leg_width_y * px_per_m >= 4,
        }
        current = {"green": self.learned.green, "orange": self.learned.orange, "white": self.learned.white}
        h, w = image_bgr.shape[:2]
        names = [name for name in self._colour_samples if wide[name]]
        if not names:
            return
        # All colours' samples projected, bounds-checked and converted in one go (one frame, one pose).
        owner = np.concatenate([np.full(len(self._colour_samples[name]), k) for k, name in enumerate(names)])
        pix = from_level_plane(sim.apply(np.concatenate([self._colour_samples[name] for name in names])), self.camera, roll, pitch)
        ok = np.isfinite(pix).all(axis=1)
        ok &= (pix[:, 0] >= 0) & (pix[:, 0] <= w - 1) & (pix[:, 1] >= 0) & (pix[:, 1] <= h - 1)
        pix, owner = pix[ok], owner[ok]
        if len(pix) < 20:
            return
        # Converted here, per sampled pixel, because the frame's HSV only covers the green window.
        bgr = image_bgr[np.rint(pix[:, 1]).astype(int), np.rint(pix[:, 0]).astype(int)]
        values = cv2.cvtColor(bgr.reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3)
        for k, name in enumerate(names):
            mine = values[owner == k]
            if len(mine) < 20:
                continue
            current[name] = learn_range(mine, current[name], prm.rate, prm.spread, prm.min_width)
        self.learned = HsvProfile(**current)

    def _features(self, disc, points, sim, roll, pitch, yaw_observed, per_method) -> Features:
        centre = from_level_plane(np.array([[sim.tx, sim.ty]]), self.camera, roll, pitch)[0]
        axis = None
        if yaw_observed:
            tip = from_level_plane(sim.apply(np.array([[self.pad.arrow_distance, 0.0]])), self.camera, roll, pitch)[0]
            axis = (float(tip[0] - centre[0]), float(tip[1] - centre[1]))
        corner_px = from_level_plane(points[1], self.camera, roll, pitch) if points is not None else np.zeros((0, 2))
        return Features(
            edge_points=disc.edge_px if disc is not None else np.zeros((0, 2)),
            ellipse_centre=(float(centre[0]), float(centre[1])) if disc is not None else None,
            arrow_centre=(float(centre[0]), float(centre[1])) if per_method.get("arrow") else None,
            arrow_tip=(float(centre[0] + axis[0]), float(centre[1] + axis[1])) if per_method.get("arrow") and axis else None,
            corner_points=corner_px,
            corners_centre=(float(centre[0]), float(centre[1])) if per_method.get("corners") else None,
            corners_axis=axis if per_method.get("corners") else None,
            fused_centre=(float(centre[0]), float(centre[1])),
            fused_axis=axis,
        )


_WINDOW_STEP_PX = 4  # the first look at every 4th pixel: a disc of min_disc_area_px always shows on it
_WINDOW_MARGIN_PX = 20  # beyond the green seen on that look: its step, rim search, luma box and corner windows fit
_MAX_RIM_RMS_PX = 1.0  # a daylight rim fit's largest rms residual (a dim frame's is dim_noisy_max_rim_rms_px)
_WHITE_MIN_DN = 170.0  # darkest channel of the H's white in daylight (the deck is 100–140)
_WHITE_OVER_DECK_DN = 25.0  # in an over-exposed frame, white is at least this much above the deck's level...
_WHITE_MAX_DN = 240.0  # ...and never above this: the H saturates
_SCALE_AND_CENTRE = np.ix_([0, 2, 3], [0, 2, 3])  # the rim's (s, tx, ty) within a similarity's (s, yaw, tx, ty)


def _convert_in_window(image_bgr: np.ndarray, window: tuple[slice, slice], code: int) -> np.ndarray:
    """``cvtColor`` of the frame inside ``window``, zeros elsewhere (full-frame coordinates stay valid)."""
    h, w = image_bgr.shape[:2]
    rows, cols = window
    if rows.start == 0 and cols.start == 0 and rows.stop == h and cols.stop == w:
        return cv2.cvtColor(image_bgr, code)
    part = cv2.cvtColor(image_bgr[window], code)
    out = np.zeros((h, w) + part.shape[2:], np.uint8)
    out[window] = part
    return out


def _segment_in_window(window_hsv: np.ndarray, window: tuple[slice, slice], shape: tuple[int, int], colour: HsvRange) -> np.ndarray:
    """Full-frame mask (``shape``) of ``colour``, thresholded inside ``window`` only, whose HSV is ``window_hsv``
    (nothing of it lies outside)."""
    mask = np.zeros(shape, np.uint8)
    mask[window] = segment(window_hsv, colour)
    return mask


def _sample_bgr(image_bgr: np.ndarray, points: np.ndarray) -> np.ndarray:
    h, w = image_bgr.shape[:2]
    cols = np.clip(np.rint(points[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.rint(points[:, 1]).astype(int), 0, h - 1)
    return image_bgr[rows, cols].astype(np.float64)


def _relaxed(colour: HsvRange) -> HsvRange:
    """The same hue, with saturation and value opened wide: a second look after a lighting change.

    Value up to 100 %: over-exposure washes the disc's green to 90–100 %, and its hue and saturation alone
    still tell it from the grey deck, the yellow markings and the sea.
    """
    return HsvRange(h=colour.h, s=(max(0.0, colour.s[0] - 45.0), 100.0), v=(max(0.0, colour.v[0] - 12.0), 100.0))


def _white_above(image_bgr: np.ndarray, green: np.ndarray) -> float:
    """The darkest channel above which what lies just outside the green is the white H, not the deck.

    170 in daylight. Over-exposure lifts the deck itself to 200–230 while the H saturates, so the limit rises
    to the deck's own level (the median of what is not green) plus a margin, below the H's saturated white.
    """
    step = _WINDOW_STEP_PX
    not_green = image_bgr[::step, ::step].min(axis=2)[green[::step, ::step] == 0]
    if not_green.size == 0:
        return _WHITE_MIN_DN
    return min(max(_WHITE_MIN_DN, median(not_green) + _WHITE_OVER_DECK_DN), _WHITE_MAX_DN)


def _arc_bias_covariance(solve: np.ndarray, d: np.ndarray, bias: float) -> np.ndarray:
    """(s, tx, ty) covariance from rim errors that bend along the arc rather than average out.

    A blur or compression bias of ``bias`` that tilts or bows along the visible arc (first and second
    Legendre modes in the arc's angle) moves a short arc's fitted circle far more than independent noise
    does: a sliver of rim fits circles of many sizes. ``solve`` maps radial residuals to the parameters
    (Gauss–Newton), ``d`` is each rim point's offset from the centre. The common radial shift (the zeroth
    mode) is ``_with_systematic``'s.
    """
    angles = np.arctan2(d[:, 1], d[:, 0])
    ordered = np.sort(angles)
    closed = np.concatenate((ordered, ordered[:1] + 2 * np.pi))
    gaps = closed[1:] - closed[:-1]
    start = ordered[(int(np.argmax(gaps)) + 1) % len(ordered)]  # the arc begins after its widest gap
    along = np.mod(angles - start, 2 * np.pi)
    u = 2.0 * along / max(float(along.max()), 1e-9) - 1.0
    cov = np.zeros((3, 3))
    for mode in (u, 1.5 * u**2 - 0.5):
        shift = solve @ (bias * mode)
        cov += shift[:, None] * shift[None, :]
    return cov


def border_inside(border_w: np.ndarray, params: np.ndarray, radius_m: float, tolerance_m: float) -> float:
    """Share of outline points (level plane) that lie inside the fitted disc, give or take ``tolerance_m``.

    Where the green meets the view's border the disc runs on beyond the view, so those points are inside the
    true disc; a circle fitted to the short arc of a sliver in a corner is smaller, and they lie outside it.
    The same holds for all the green near the disc.
    """
    if len(border_w) == 0:
        return 1.0
    distance = np.hypot(border_w[:, 0] - params[1], border_w[:, 1] - params[2])
    return mean(distance <= params[0] * radius_m + tolerance_m)


def _green_near(green: np.ndarray, params: np.ndarray, radius_m: float, camera: CameraModel, roll: float, pitch: float) -> np.ndarray:
    """Level-plane points of the green within twice the fitted disc's radius of its centre (about 1500 at most)."""
    centre = from_level_plane(np.array([[params[1], params[2]]]), camera, roll, pitch)[0]
    reach = 2.2 * params[0] * radius_m * 0.5 * (camera.fx + camera.fy)  # pixels: tilt stretches the circle a little
    if not np.isfinite(centre).all():
        return np.zeros((0, 2))
    h, w = green.shape
    x0, x1 = max(0, int(centre[0] - reach)), min(w, int(centre[0] + reach) + 1)
    y0, y1 = max(0, int(centre[1] - reach)), min(h, int(centre[1] + reach) + 1)
    if x0 >= x1 or y0 >= y1:
        return np.zeros((0, 2))
    step = max(1, int(math.ceil(math.sqrt((x1 - x0) * (y1 - y0) / 1500.0))))  # enough to see a tenth of it outside
    ys, xs = np.nonzero(green[y0:y1:step, x0:x1:step])
    points_w = to_level_plane(np.column_stack((xs * step + x0, ys * step + y0)).astype(np.float64), camera, roll, pitch)
    # A ray that misses the pad (NaN) is never near: the comparison drops it.
    near = np.hypot(points_w[:, 0] - params[1], points_w[:, 1] - params[2]) <= 2.0 * params[0] * radius_m
    return points_w[near]


def _second_look(learned: HsvRange, configured: HsvRange) -> HsvRange:
    """The relaxed learned box, widened to hold the relaxed configured one: colours learnt in one light
    (a dusk frame brightened by the gain) never hide the pad in another that the configured box finds."""
    a, b = _relaxed(learned), _relaxed(configured)
    wraps = a.h[0] > a.h[1] or b.h[0] > b.h[1]  # a hue box through 0°: kept as learnt
    hue = a.h if wraps else (min(a.h[0], b.h[0]), max(a.h[1], b.h[1]))
    return HsvRange(h=hue, s=(min(a.s[0], b.s[0]), max(a.s[1], b.s[1])), v=(min(a.v[0], b.v[0]), max(a.v[1], b.v[1])))


def _evidence(gray: np.ndarray, roi: tuple[slice, slice]) -> tuple[np.ndarray, np.ndarray]:
    """Brightness inside ``roi`` (float32) as the evidence for both the arrow and the H.

    Against the dark green both the orange and the white are bright, and brightness keeps the
    full resolution and the geometry that compressed video's half-resolution colour loses.
    No colour box is involved, so a lighting change scales the evidence but cannot switch it off.
    """
    luma = np.zeros(gray.shape, np.float32)
    luma[roi] = gray[roi]
    return luma, luma


def _consistent(matched: tuple[np.ndarray, np.ndarray], sigma_limit: float) -> bool:
    """The matched corners fit one similarity to within ``sigma_limit`` (level-plane units, RMS)."""
    model, w = matched
    if len(model) < 2:
        return False
    try:
        sim = similarity_from_points(model, w)
    except PoseSolveError:
        return False
    rms = math.sqrt(mean(np.sum((sim.apply(model) - w) ** 2, axis=1)))
    return rms < sigma_limit


def _agrees(hyp: Similarity, circle: Similarity, radius_px: float, disc_radius: float) -> bool:
    """A point-feature hypothesis must put the pad where the disc edge says it is (2 % scale, 3 px)."""
    if abs(hyp.scale / circle.scale - 1.0) > 0.02:
        return False
    shift = math.hypot(hyp.tx - circle.tx, hyp.ty - circle.ty) / circle.scale  # metres on the pad
    return shift * radius_px / disc_radius < 3.0 * max(1.0, radius_px / 100.0)


_TRACK_MAX_AGE_S = 1.0  # a yaw this recent still tells the half-turn: the drone cannot turn 90° in it


def _nearest_half_turn(yaw: float, reference: float) -> float:
    """``yaw`` or ``yaw + π``, whichever is nearer ``reference`` (the H alone fixes the yaw modulo π)."""
    return yaw if abs(wrap_angle(yaw - reference)) <= math.pi / 2 else wrap_angle(yaw + math.pi)


def _with_yaw_var(cov: np.ndarray, sigma: float) -> np.ndarray:
    out = cov.copy()
    out[1, :] = 0.0
    out[:, 1] = 0.0
    out[1, 1] = sigma**2
    return out


def _fuse_yaw(sim: Similarity, yaw: float, sigma: float) -> Similarity:
    """A yaw measurement fused into the whole similarity (a scalar Kalman update over s, yaw, tx, ty).

    With few corners the fit's yaw and centre are strongly correlated; shrinking the yaw's variance alone
    and keeping those cross terms left a covariance that is not positive (a negative x variance once in
    the pose), which a filter's gate reads as a tiny distance for any error.
    """
    cov = sim.covariance
    gain = cov[:, 1] / (cov[1, 1] + sigma**2)
    mean = np.array([sim.scale, sim.yaw, sim.tx, sim.ty]) + gain * wrap_angle(yaw - sim.yaw)
    fused = cov - np.outer(gain, cov[1, :])
    return Similarity(float(mean[0]), wrap_angle(float(mean[1])), float(mean[2]), float(mean[3]), 0.5 * (fused + fused.T), sim.rms)


_CYCLIC_SHIFTS = np.array([np.roll(np.arange(4), shift) for shift in range(4)])


@lru_cache(maxsize=8)
def _inner_corner_model(pad: PadGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The model's half of every fit to four inner corners, the same for every frame (read-only): the corners ordered by
    angle in their four cyclic assignments (shift, corner, xy), their centroid, the assignments about it, and its
    spread (the sum of squares of one assignment)."""
    model = pad.h_inner_corners
    model = model[np.argsort(np.arctan2(model[:, 1], model[:, 0]))]
    assigned = model[_CYCLIC_SHIFTS]
    centroid = model.mean(axis=0)
    about = assigned - centroid
    for a in (assigned, centroid, about):
        a.flags.writeable = False
    return assigned, centroid, about, float((about[0] ** 2).sum())


def _hypotheses_from_inner_corners(w: np.ndarray, pad: PadGeometry, hint: float | None) -> list[Similarity]:
    """The four inner corners (level plane) give the pose up to the H's half-turn symmetry; both, nearest the hint first."""
    if not np.isfinite(w).all():
        return []
    centre = w.mean(axis=0)
    # Order the corners by angle about their centre, then try the 4 cyclic assignments of the model.
    order = np.argsort(np.arctan2(w[:, 1] - centre[1], w[:, 0] - centre[0]))
    w = w[order]
    # The closed-form similarity of every cyclic assignment at once: the centroids are shared by all four.
    assigned, mc, p, denom = _inner_corner_model(pad)
    wc = w.mean(axis=0)
    q = w - wc
    if denom <= 1e-18:
        return []
    alpha = (p[:, :, 0] * q[:, 0] + p[:, :, 1] * q[:, 1]).sum(axis=1) / denom
    beta = (p[:, :, 1] * q[:, 0] - p[:, :, 0] * q[:, 1]).sum(axis=1) / denom
    tx = wc[0] - (alpha * mc[0] + beta * mc[1])
    ty = wc[1] - (-beta * mc[0] + alpha * mc[1])
    scale = np.hypot(alpha, beta)
    mx, my = assigned[:, :, 0], assigned[:, :, 1]
    err_u = np.abs(alpha[:, None] * mx + beta[:, None] * my + tx[:, None] - w[:, 0]).max(axis=1)
    err_v = np.abs(-beta[:, None] * mx + alpha[:, None] * my + ty[:, None] - w[:, 1]).max(axis=1)
    results = []
    for k in range(4):
        if scale[k] > 0 and max(err_u[k], err_v[k]) / scale[k] < 0.3 * pad.h_bar_width_x:
            results.append(Similarity(float(scale[k]), math.atan2(beta[k], alpha[k]), float(tx[k]), float(ty[k]), np.eye(4), 0.0))
    if hint is not None:
        results.sort(key=lambda s: abs(wrap_angle(s.yaw - hint)))
    return results


def build_pipeline(name: str, settings_vision: VisionSettings, pad: PadGeometry, camera: CameraModel, profile: str | None = None) -> ThesisPipeline | DefaultPipeline:
    """The named pipeline with the configured colour profile (``profile`` overrides ``[vision] profile``)."""
    hsv = settings_vision.hsv_profiles[profile or settings_vision.profile]
    if name == "thesis":
        return ThesisPipeline(pad, camera, hsv, settings_vision.thesis)
    if name == "default":
        return DefaultPipeline(pad, camera, hsv, settings_vision.default)
    raise ValueError(f"unknown pipeline {name!r} (default, thesis)")
