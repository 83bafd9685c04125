"""Schema of the ``[vision]`` section of ``config.toml`` (pose estimation tunables).

Every threshold of the thesis pipeline (§4.1) and of our default pipeline lives
here, so a pure function in ``estimation`` receives it as an argument and a
field engineer changes it in one file. Profiles are keyed by name (``sim``,
``indoor``, ``outdoor``: thesis Table 4.1); ``helideck tune`` may add more.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from estimation.hsv import HsvProfile


class ThesisVisionSettings(BaseModel):
    """Constants of the thesis' pipeline exactly as §4.1 lists them."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    denoise_h: float = Field(gt=0, description="fastNlMeansDenoisingColored h")
    denoise_h_colour: float = Field(gt=0)
    denoise_template_px: int = Field(gt=0)
    denoise_search_px: int = Field(gt=0)
    canny_low: float = Field(ge=0)
    canny_high: float = Field(ge=0)
    canny_aperture: int = Field(ge=3, le=7)
    harris_block: int = Field(gt=0)
    harris_aperture: int = Field(ge=1, le=31)
    harris_k: float = Field(gt=0)
    harris_threshold: float = Field(gt=0, lt=1, description="fraction of the strongest response kept as corner area")
    corner_blur_px: int = Field(gt=0)
    subpix_window_px: int = Field(gt=0)
    subpix_max_iter: int = Field(gt=0)
    subpix_eps: float = Field(gt=0)
    border_margin_px: int = Field(ge=0, description="corners this close to the image border are discarded")
    intensity_blur_px: int = Field(gt=0, description="kernel of the blur giving the average around a corner")
    inner_corner_low: float = Field(ge=0, le=255)
    inner_corner_high: float = Field(ge=0, le=255)
    inner_corner_ideal: float = Field(ge=0, le=255)
    white_limit: float = Field(ge=0, le=255, description="I_LIM of Algorithm 1")


class AdaptiveColourSettings(BaseModel):
    """Re-learning of the colour boxes from confident detections (thesis §6.1)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool
    rate: float = Field(gt=0, le=1, description="blend factor per confident frame")
    spread: float = Field(gt=0, description="box half-width in standard deviations")
    min_width: tuple[float, float, float] = Field(description="minimum box width H°, S%, V%")
    min_confidence_px: float = Field(gt=0, description="edge RMS below which a detection teaches colours")


class RimTiltSettings(BaseModel):
    """The tilt read off the rim's shape and fused with the navdata's (``estimation.rim_tilt``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool
    max_rms_px: float = Field(gt=0, description="px; only a sharp rim (sharp_rim_max_ramp_px) whose circle-and-tilt fit leaves at most this rms residual shows the tilt")
    sigma_floor_deg: float = Field(ge=0, description="no rim shows the tilt better than this (adds in quadrature)")
    gate_chi2: float = Field(gt=0, description="the rim's tilt and the navdata's must agree within this χ² (2 degrees of freedom), or the navdata's stands alone")
    outlier_mad: float = Field(gt=0, description="rim points off the circle-and-tilt fit by more than this many of its residuals' spreads are dropped and the fit repeated")
    outlier_min_px: float = Field(gt=0, description="px; ...but never those within this")
    max_dropped: float = Field(ge=0, lt=1, description="a rim that loses more than this share of its points so shows no tilt")
    search_sigma_deg: float = Field(gt=0, description="keeps the fit well posed where the rim shows little of one direction of the tilt (at the image's centre); far wider than the navdata's error")
    iterations: int = Field(ge=1, le=10, description="Gauss–Newton steps from the circle fitted at the navdata's tilt")


class DefaultVisionSettings(BaseModel):
    """Tunables of the fast, tilt-compensated default pipeline."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    min_disc_area_px: float = Field(gt=0, description="smaller green blobs are noise")
    edge_search_px: float = Field(gt=0, description="half-length of the sub-pixel search along the edge normal")
    edge_points_max: int = Field(ge=16, description="edge points kept for the fit (evenly subsampled)")
    edge_outlier_px: float = Field(gt=0, description="edge points farther than this from the fitted disc are dropped")
    half_turn_vote_margin: float = Field(ge=0, le=1, description="the arrow too small to sample, the yaw correlation's vote decides the half-turn only by this margin over its twin")
    yaw_only_min_peak: float = Field(ge=0, le=1, description="a yaw from the pattern's correlation alone (no H corners) is reported only when the correlation peaks at least this high (1: a perfect match)")
    colourless_yaw_min_peak: float = Field(ge=0, le=1, description="the same for the correlation of a disc with no pixel in the white or orange box (a colour cast): below it the disc alone is reported, or nothing where it is big enough to show its marks")
    min_border_inside: float = Field(ge=0, le=1, description="share of the green's outline along the view's border that must lie inside the fitted disc (the disc runs on beyond the view there): a circle fitted to a sliver in a corner is smaller")
    min_green_inside: float = Field(ge=0, le=1, description="share of the green within twice the fitted radius that must lie inside the fitted disc: a circle fitted to part of the rim, or to one piece of a disc a rope cuts in two, leaves green outside it")
    green_tolerance_px: float = Field(ge=0, le=20, description="how far beyond the fitted rim green still counts as inside, in pixels (blur and compression spread the mask)")
    green_tolerance_rel: float = Field(ge=0, le=0.5, description="...and as a share of the fitted radius")
    max_height_sigma_rel: float = Field(gt=0, le=10, description="a fix whose height σ is above this share of its height is not reported: it knows little, and its covariance's narrow direction misleads the filter")
    corner_window_px: int = Field(ge=1, description="cornerSubPix half window that places a corner (kept below half the H's leg width)")
    corner_search_px: int = Field(ge=1, description="half window of a first, wider cornerSubPix that finds the corner close above the pad, where the hypothesis is pixels off")
    corner_outlier_px: float = Field(gt=0, description="RANSAC inlier threshold for point features, and so the furthest something hiding part of the H can move a corner that stays in the fit")
    attitude_sigma_deg: float = Field(gt=0, description="navdata roll/pitch noise, weighs the tilt prior")
    free_tilt_sigma_deg: float = Field(gt=0, description="tilt prior when no navdata attitude is given")
    edge_sigma_px: float = Field(gt=0, description="noise of one sub-pixel edge point")
    corner_sigma_px: float = Field(gt=0, description="noise of one refined corner")
    scale_sigma_rel: float = Field(ge=0, lt=1, description="relative error of the pad's apparent size that every fix shares, however many pixels it rests on")
    brightness_rim_scale_sigma_rel: float = Field(ge=0, lt=1, description="the same for a fix whose rim was read on the brightness step")
    edge_bias_px: float = Field(ge=0, description="px; the localisation error all of a frame's edges and corners share (blur, compression), which many points do not average out")
    sharp_rim_max_ramp_px: float = Field(gt=0, description="px; a rim whose brightness step is at most this wide (75 % to 25 %) is sharp: it shows the tilt (a blurred one's points wander along the blur) and shares sharp_rim_edge_bias_px")
    sharp_rim_edge_bias_px: float = Field(ge=0, description="px; edge_bias_px for a sharp rim read on the brightness step")
    colour_edge_bias_px: float = Field(ge=0, description="px; the same for a rim found on the colour edge alone (the brightness refit failed or disagreed)")
    luma_refit_min_contrast_dn: float = Field(gt=0, le=255, description="8-bit DN; a rim point's brightness step must be at least this for the brightness refit to use it")
    dim_noisy_luma_refit_min_contrast_dn: float = Field(gt=0, le=255, description="8-bit DN; the same in a noisy (brightened) frame")
    dim_noisy_refit_pool: int = Field(ge=1, le=32, description="a noisy frame's rim is read on the mean brightness profile of this many consecutive points round the colour circle (1: each point alone)")
    dim_noisy_pooled_refit_min_contrast_dn: float = Field(gt=0, le=255, description="8-bit DN; the step a pooled profile must reach")
    dim_noisy_refit_size_tolerance_px: float = Field(ge=0, le=10, description="px; how far the pooled brightness rim may size the disc from its colour edge (at least 3 %)")
    yaw_sigma_floor_deg: float = Field(ge=0, le=10, description="no measured yaw is known better than this (adds in quadrature)")
    yaw_min_disc_radius_px: float = Field(gt=0, description="below this the arrow is not resolvable")
    yaw_bins: int = Field(ge=36, description="angular resolution of the yaw correlation")
    yaw_mismatch_exponent: float = Field(ge=0, le=4, description="the correlation's yaw σ is divided by its peak to this power")
    yaw_correlation_sigma_scale: float = Field(gt=0, le=10, description="the correlation's yaw σ (from its peak's sharpness and noise) is multiplied by this")
    sharp_ramp_px: float = Field(gt=0, description="px; a sharp rim's brightness step is this wide from its 75 % to its 25 % level")
    blur_turn_px_per_px: float = Field(ge=0, description="px of error the H's corners share in turning the pattern, per px a blur widens the rim's step beyond sharp_ramp_px")
    agreement_min_contrast: float = Field(
        gt=0, description="how far the ring and the H must stand out of the green where a pose puts them, in units of the green's spread"
    )
    dim_percentile: float = Field(gt=0, lt=100, description="percent; the frame's brightness is this percentile of its brightest channel")
    dim_below_dn: float = Field(gt=0, le=255, description="8-bit DN; a frame whose brightness is below this is dim (daylight frames are left as they are)")
    dim_target_dn: float = Field(gt=0, le=255, description="8-bit DN; a dim frame is scaled so that its brightness reaches this before segmentation")
    dim_max_gain: float = Field(ge=1, description="the largest brightness gain a dim frame gets")
    dim_fade: float = Field(ge=0, lt=1, description="the gain fades in over this fraction of dim_below_dn under it, so that it never jumps between neighbouring frames")
    dim_noisy_gain: float = Field(ge=1, description="above this gain a dim frame is noisy: it is 3×3 box-filtered first (amplified noise scatters a dark pixel's hue) and only a fix with both the rim and the H or arrow is reported")
    dim_noisy_min_rim_points: int = Field(ge=12, description="fewest rim points a noisy frame's fix may rest on")
    dim_edge_bias_exponent: float = Field(ge=0, le=1, description="a brightened frame's shared edge error is edge_bias_px × gain**this")
    method_agreement_sigma: float = Field(gt=0, description="the H's corners alone must size the pad as the rim does and turn it as the arrow does within this many joint σ, or they are left out")
    dim_strong_smoothing_gain: float = Field(ge=1, description="above this gain a noisy frame is box-filtered 5×5 instead of 3×3")
    dim_hue_widen_deg_per_gain: float = Field(ge=0, description="degrees per unit of gain that a noisy frame's colour boxes open each side of their hue")
    dim_saturation_widen_per_gain: float = Field(ge=0, description="percent per unit of gain that a noisy frame's white and orange boxes open each side of their saturation")
    dim_rim_search_rel: float = Field(gt=0, lt=0.3, description="share of the radius searched each way for a noisy frame's rim on the brightness, around a circle fitted to the green's outline")
    dim_rim_blur_px: float = Field(ge=0, description="Gaussian σ in px smoothing the brightness that search reads")
    dim_noisy_edge_outlier_px: float = Field(gt=0, description="a noisy frame's rim points farther than this from the fitted disc are dropped")
    dim_noisy_max_rim_rms_px: float = Field(gt=0, description="largest rms residual of a noisy frame's rim fit")
    rim_tilt: RimTiltSettings
    adaptive: AdaptiveColourSettings


class VisionSettings(BaseModel):
    """The ``[vision]`` section: active colour profile, profiles, both pipelines' parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    pipeline: str = Field(pattern="^(default|thesis)$")
    profile: str = Field(description="key of hsv_profiles in use")
    camera: str = Field(description="camera profile the vision worker uses (key of [cameras])")
    hsv_profiles: dict[str, HsvProfile]
    thesis: ThesisVisionSettings
    default: DefaultVisionSettings

    @model_validator(mode="after")
    def _profile_exists(self) -> "VisionSettings":
        if self.profile not in self.hsv_profiles:
            raise ValueError(f"profile {self.profile!r} is not among hsv_profiles ({', '.join(sorted(self.hsv_profiles))})")
        return self

    @property
    def active_profile(self) -> HsvProfile:
        return self.hsv_profiles[self.profile]
