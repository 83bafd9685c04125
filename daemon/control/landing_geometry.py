"""Where the autonomous landing may go on: the acceptance radius, the tolerated estimate std and the cone above
the pad, each widening with height (higher up the view is wider, so more can be flown on the prediction)."""

from __future__ import annotations

import math

import numpy as np

from daemon.control.settings import LandingSettings
from estimation.compare_text import compared
from estimation.fused import FusedEstimate
from estimation.heave import amplitude


def height_over_mean(estimate: FusedEstimate) -> float:
    """The drone's height over the deck's mean level (the estimate's height is over the heaving deck now)."""
    return float(estimate.position[2]) + estimate.deck_heave


class LandingGeometry:
    """The landing's tolerances as functions of height, and the one judgement built on them: is it safe to go on."""

    def __init__(self, settings: LandingSettings) -> None:
        self.settings = settings

    def acceptance_radius(self, height: float) -> float:
        s = self.settings
        return s.acceptance_radius + s.acceptance_radius_per_m * max(height, 0.0)

    def max_std(self, height: float, approach: bool = False) -> float:
        """The horizontal std the landing tolerates at ``height``: the higher, the wider the view and the
        acceptance radius, so the longer a pad out of view can be flown on the prediction. Flying over to the
        pad (``approach``) only needs the pad to come back into the view's footprint, far wider up high."""
        s = self.settings
        per_m = s.approach_std_per_m if approach else s.max_horizontal_std_per_m
        return s.max_horizontal_std + per_m * max(height, 0.0)

    def inside_cone(self, position: np.ndarray) -> bool:
        s = self.settings
        radius = s.cone_min_radius + math.tan(math.radians(s.cone_half_angle_deg)) * max(float(position[2]), 0.0)
        return math.hypot(float(position[0]), float(position[1])) <= radius

    def unsafe_reason(self, estimate: FusedEstimate | None, approach: bool = False) -> str | None:
        """Why continuing is unsafe now, or None. A pad out of view is not by itself: the estimate's std says how
        long its prediction can be flown on. The cone is not checked on the ``approach``: approaching is how
        the drone gets into it."""
        s = self.settings
        if estimate is None:
            return "no pad estimate"
        limit = self.max_std(float(estimate.position[2]), approach)
        if estimate.horizontal_std > limit:
            age = "" if not math.isfinite(estimate.vision_age_s) else f", pad out of view {estimate.vision_age_s:.1f} s"
            std, shown_limit = compared(estimate.horizontal_std, limit)
            return f"estimate std {std} m above {shown_limit} m{age}"
        if not approach and not self.inside_cone(estimate.position):
            x, y, z = (float(v) for v in estimate.position)
            return f"outside the {s.cone_half_angle_deg:.0f}° cone above the pad at ({x:.2f}, {y:.2f}, {z:.2f}) m"
        return None

    def final_z(self, estimate: FusedEstimate) -> float:
        """FINAL's hold: ``final_height`` over the crest of the swell (over its mean level: + the amplitude)."""
        return self.settings.final_height + amplitude(estimate.deck_heave, estimate.deck_heave_rate, estimate.deck_heave_period_s)
