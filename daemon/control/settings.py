"""Schemas of ``[control]``, ``[planner]``, ``[landing]`` and ``[safety]``.

Everything is SI: gains map metres (or radians) of error to a normalised
PCMD fraction in [-1, 1]. The thesis' yaw gain (Table 4.2: Kp 0.01) was per
*degree*; the configured 0.573 is the same gain per radian.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class PidGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    kp: float = Field(ge=0)
    ki: float = Field(ge=0)
    kd: float = Field(ge=0)


class GainSet(BaseModel):
    """One PID tuning: gains per axis and the output limits that go with them."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    x: PidGains
    y: PidGains
    z: PidGains
    yaw: PidGains
    max_horizontal: float = Field(gt=0, le=1, description="|roll|, |pitch| command saturation (fraction of euler_angle_max)")
    max_vertical: float = Field(gt=0, le=1, description="|gaz| saturation (fraction of control_vz_max)")
    max_yaw_rate: float = Field(gt=0, le=1, description="|yaw| saturation (fraction of control_yaw)")
    integral_limit: float = Field(ge=0, description="largest |Ki·∫e| contribution per axis (anti-windup clamp)")


class ControlSettings(GainSet):
    """``[control]``: per-axis PID (thesis Table 4.2), output saturation, set-point limits.

    The top-level gains are the thesis' (used in SETPOINT mode and by the
    thesis planner). ``[control.autonomous]`` is the tuning the autonomous
    landing flies with: Table 4.2's Ki of 0.001 cannot hold a drone against
    wind or a moving deck (the steady tilt it needs comes only from Kp·error),
    so that set has a real integral term and the full tilt range.
    """

    rate_hz: float = Field(gt=0, le=200, description="control loop / PCMD rate")
    autonomous: GainSet
    setpoint_min: tuple[float, float, float] = Field(description="m, lowest allowed set-point per axis (pad frame)")
    setpoint_max: tuple[float, float, float] = Field(description="m, highest allowed set-point per axis")
    max_external_velocity: float = Field(gt=0, description="m/s; external velocity commands beyond this are refused")
    max_external_yaw_rate: float = Field(gt=0, description="rad/s; external yaw-rate commands beyond this are refused")
    stick_speed: float = Field(gt=0, description="m/s the set-point moves at full stick in SETPOINT mode")
    stick_yaw_rate: float = Field(gt=0, description="rad/s the set-point yaw turns at full stick")

    @model_validator(mode="after")
    def _limits_ordered(self) -> "ControlSettings":
        if any(lo >= hi for lo, hi in zip(self.setpoint_min, self.setpoint_max)):
            raise ValueError("setpoint_min must be below setpoint_max on every axis")
        return self


class PlannerSettings(BaseModel):
    """``[planner]``: the thesis' sequential landing planner (§4.6)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    waypoints: tuple[tuple[float, float, float], ...] = Field(description="m, pad frame")
    speed: float = Field(gt=0, description="m/s of the intermediate set-points")
    rate_hz: float = Field(gt=0, description="intermediate set-point rate")
    slowdown_radius: float = Field(gt=0, description="m; inside it the speed scales with the distance left")
    reached_tolerance: float = Field(gt=0, description="m; the drone this close to the waypoint moves on to the next")
    min_speed: float = Field(ge=0, description="m/s floor of the slow-down so the set-point does reach the waypoint")


class LandingSettings(BaseModel):
    """``[landing]``: the autonomous (PX4-style) landing state machine."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    approach_height: float = Field(gt=0, description="m above the pad for SEARCH → HORIZONTAL_APPROACH")
    search_height: float = Field(gt=0, description="m; SEARCH climbs to this to widen the view")
    approach_speed: float = Field(gt=0, description="m/s of the approach set-point toward above the pad")
    approach_speed_height: float = Field(gt=0, description="m; above this height the approach's set-point speed grows in proportion to the height")
    search_spiral_speed: float = Field(gt=0, description="m/s along the search spiral")
    search_spiral_pitch: float = Field(gt=0, description="m between spiral turns")
    search_max_radius: float = Field(gt=0, description="m; the spiral restarts beyond this")
    search_timeout_s: float = Field(gt=0, description="searching longer than this → FALLBACK")
    acquire_fixes: int = Field(ge=1, description="consecutive fresh fixes that count as acquired")
    acceptance_radius: float = Field(gt=0, description="m; DESCEND only while this well centred")
    acceptance_radius_per_m: float = Field(ge=0, description="m of extra acceptance radius per metre of height")
    hold_radius_factor: float = Field(ge=1, description="DESCEND pauses (holds height) beyond factor × acceptance radius")
    descent_speed: float = Field(gt=0, description="m/s of the descending set-point")
    centred_time_s: float = Field(ge=0, description="s centred before the descent starts")
    final_height: float = Field(gt=0, description="m; below this the FINAL phase commits")
    final_radius: float = Field(gt=0, description="m; FINAL commits only this well centred")
    final_max_speed: float = Field(gt=0, description="m/s; FINAL commits only this still (horizontally)")
    heave_rate_max: float = Field(ge=0, description="m/s; FINAL commits when the deck's heave rate is below this (or rising toward a crest)")
    final_wait_max_s: float = Field(gt=0, description="s FINAL waits for a calm deck before committing anyway if all else is fine")
    final_descent_speed: float = Field(gt=0, description="m/s of the committed descent flown on the PID")
    final_descent_timeout_s: float = Field(gt=0, description="s; the committed descent lands after this at the latest if down at touchdown_height, else it goes back up to commit again")
    final_budget_s: float = Field(gt=0, description="s in FINAL after which a commit is the last: it no longer goes back up, follows the deck down and lands at touchdown_height")
    last_commit_timeout_s: float = Field(gt=0, description="s after the last commit before it lands as it is, down at touchdown_height or not")
    final_max_std: float = Field(gt=0, description="m; FINAL commits only while the estimate's horizontal std is below this")
    touchdown_height: float = Field(gt=0, description="m; the committed descent sends land below this height...")
    touchdown_radius: float = Field(gt=0, description="m; ...once centred within this and still (else it holds there until the timeout)")
    touchdown_contact_height: float = Field(gt=0, description="m; at or below this the deck is against the drone: land at once")
    recentre_radius: float = Field(gt=0, description="m; off-centre beyond this during the committed descent, still above touchdown_height → back to final_height to commit again")
    recentre_radius_growth: float = Field(ge=0, description="m the re-centre limit widens after each re-centre of one landing (gusts would otherwise cycle for ever)")
    recentre_radius_max: float = Field(gt=0, description="m; the re-centre limit widens no further than this")
    landed_confirm_s: float = Field(gt=0, description="s after the land command before LANDED is declared without navdata saying so")
    max_horizontal_std: float = Field(gt=0, description="m; estimate std beyond this at the pad → GO_AROUND (a lost pad is ridden out on the prediction until then)")
    max_horizontal_std_per_m: float = Field(ge=0, description="m of extra tolerated std per metre of height")
    approach_std_per_m: float = Field(ge=0, description="m of extra std per metre of height the horizontal approach tolerates (the pad need only come back into the view's footprint)")
    cone_half_angle_deg: float = Field(gt=0, lt=90, description="the drone must stay inside this cone above the pad")
    cone_min_radius: float = Field(gt=0, description="m; the cone's radius at the pad (so low hovering is not an abort)")
    go_around_climb: float = Field(gt=0, description="m climbed on GO_AROUND")
    go_around_max_height: float = Field(gt=0, description="m; GO_AROUND climbs no higher than this (nor ever down): the view is wide enough there")
    go_around_timeout_s: float = Field(gt=0, description="s; a go-around climb not done by then → FALLBACK")
    max_go_arounds: int = Field(ge=0, description="after this many go-arounds → FALLBACK")
    fallback_max_std: float = Field(gt=0, description="m; FALLBACK holds over the pad estimate while its std is below this, else searches about it")
    fallback_timeout_s: float = Field(gt=0, description="s in FALLBACK before landing in any case (PX4's precision-landing fallback)")
    land_deck_probability: float = Field(
        gt=0, lt=1, description="FALLBACK and ABORT land only this surely over the deck (by the estimate); else they follow the pad estimate back over it first"
    )
    abort_to_deck_timeout_s: float = Field(gt=0, description="s ABORT follows (or searches about) the pad estimate back over the deck at most; then it lands at the estimate")
    abort_descent_slack_s: float = Field(ge=0, description="s beyond height / descent_speed ABORT's guided descent may take (held while off its target); then the drone's own landing")
    battery_min_percent: float = Field(ge=0, le=100, description="below this during approach → ABORT (land now, here)")
    view_margin_deg: float = Field(ge=0, lt=20, description="the pad's disc is kept this far inside the camera's view when tilting (daemon/control/view.py)")
    view_keep_max_age_s: float = Field(gt=0, description="s; the pad out of view longer than this, the tilt is no longer bounded to keep it in view")
    view_tilt_time_s: float = Field(gt=0, description="s, time constant of the steady tilt (the wind's) the nose is turned across")
    view_yaw_min_tilt_deg: float = Field(ge=0, description="a steady tilt below this leaves the nose where it is")
    view_yaw_rate_deg_s: float = Field(gt=0, description="the nose turns across the steady tilt at most this fast")

    @model_validator(mode="after")
    def _recentre_widens(self) -> "LandingSettings":
        if self.recentre_radius_max < self.recentre_radius:
            raise ValueError("recentre_radius_max must be at least recentre_radius")
        return self


class SafetySettings(BaseModel):
    """``[safety]``: time-driven rules the flight core enforces whatever the mode."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    navdata_hover_s: float = Field(gt=0, description="no navdata this long → hover")
    navdata_land_s: float = Field(gt=0, description="no navdata this long → land")
    battery_land_percent: float = Field(ge=0, le=100, description="battery below this → land")
    manual_vision_timeout_s: float = Field(gt=0, description="dead-man: pad lost this long in MANUAL → hover")
    manual_stick_timeout_s: float = Field(gt=0, description="no stick update this long in MANUAL/SETPOINT → hover")
    external_timeout_s: float = Field(gt=0, description="no external velocity command this long → hover")
    external_gain: float = Field(gt=0, description="PCMD fraction per m/s of velocity error for external velocity commands")

    @model_validator(mode="after")
    def _ordered(self) -> "SafetySettings":
        if self.navdata_land_s <= self.navdata_hover_s:
            raise ValueError("navdata_land_s must be longer than navdata_hover_s")
        return self
