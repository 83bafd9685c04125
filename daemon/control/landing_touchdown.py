"""FINAL and the committed descent: when to commit, how to come down, when to send land.

FINAL holds ``final_height`` over the crest of the swell until the drone is
centred, still and sure, and commits when the deck's heave predicted for the
moment of contact is calm (or after ``final_wait_max_s`` of waiting for it).
The committed descent is flown on the PID and sends land just above the
deck; drifting off-centre or not being down in time un-commits, back up to
FINAL's hold to commit again.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from daemon.control.guidance import Guidance, Transition
from daemon.control.landing_geometry import height_over_mean
from daemon.control.landing_types import LandingInputs, Phase
from daemon.control.settings import LandingSettings
from estimation.fused import FusedEstimate
from estimation.heave import amplitude, contact_in, heave_in

if TYPE_CHECKING:
    from daemon.control.landing import AutonomousLanding


class Touchdown:
    """The commit and the land command: when each was made, and the committed descent's set-point."""

    def __init__(self, landing: AutonomousLanding, settings: LandingSettings) -> None:
        self._landing = landing
        self.settings = settings
        self._final_entered = 0.0
        self._committed_at: float | None = None
        self._land_at: float | None = None  # when the land command went out
        self._touchdown_z = 0.0

    @property
    def committed(self) -> bool:
        return self._committed_at is not None

    def on_enter(self, t: float, phase: Phase) -> None:
        if phase is Phase.FINAL:
            self._final_entered = t

    def land_now(self, t: float) -> Guidance:
        """Land where the drone is: committed and the land command sent at ``t``, nothing left to decide."""
        self._committed_at = self._land_at = t
        return Guidance.land()

    def final(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        reason = landing.geometry.unsafe_reason(estimate)
        if reason is not None:
            return landing.recovery.begin_go_around(t, estimate, reason)
        assert estimate is not None
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        speed = math.hypot(float(estimate.velocity[0]), float(estimate.velocity[1]))
        sure = estimate.horizontal_std <= s.final_max_std
        final_z = landing.geometry.final_z(estimate)
        # When, sinking from here at the committed descent's speed, the drone would meet the heaving deck, and how
        # fast the deck would be moving then: commit so that the touchdown falls in a calm moment of the swell.
        height, (heave, rate, period) = height_over_mean(estimate), (estimate.deck_heave, estimate.deck_heave_rate, estimate.deck_heave_period_s)
        horizon = (height + amplitude(heave, rate, period)) / s.final_descent_speed + 0.1  # the deck can be no lower
        contact = contact_in(height, s.final_descent_speed, heave, rate, period, s.touchdown_height, horizon)
        rate_at_contact = heave_in(heave, rate, period, 0.0 if contact is None else contact)[1]
        calm_deck = abs(rate_at_contact) <= s.heave_rate_max
        waited = t - self._final_entered >= s.final_wait_max_s
        if offset <= s.final_radius and speed <= s.final_max_speed and sure and (calm_deck or waited):
            deck = "deck calm at contact" if calm_deck else f"deck never calm in {s.final_wait_max_s:.0f} s"
            self._committed_at = t
            self._touchdown_z = height
            self._note(
                t,
                f"commit: centred {offset:.3f} m, std {estimate.horizontal_std:.3f} m, speed {speed:.2f} m/s, "
                f"heave rate {rate:+.2f} m/s now, {rate_at_contact:+.2f} m/s predicted at contact in {contact or 0.0:.1f} s ({deck})",
            )
            return self.committed_descent(t, estimate, inputs)
        return landing.setpoints.to((0.0, 0.0, final_z))

    def committed_descent(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        """Committed: keep centring on the PID while descending, send land just above the deck.

        The drone's own landing descent holds position only by optical flow;
        flying the last decimetres ourselves keeps the vision-grade centring
        to touchdown. A lost fix here does not stop the descent (at this
        height the pad is too close to see whole; the EKF bridges the last
        fraction of a second), but a missing estimate sends land at once.
        The descent is steady in the world (the deck comes up to meet it at
        the calm moment the commit was timed for); just above the deck it
        holds until centred within ``touchdown_radius`` and still (or the
        timeout), the deck pressing against it lands at once. Drifting beyond
        ``recentre_radius`` while still above the touchdown height, or not
        being down by the timeout, un-commits: back up to the final height to
        commit again.
        """
        s, landing = self.settings, self._landing
        assert self._committed_at is not None
        if self._land_at is None:
            height = None if estimate is None else float(estimate.position[2])
            if height is not None and inputs.altitude is not None:
                height = min(height, inputs.altitude)  # the ultrasound is the better judge of the last centimetres
            offset = None if estimate is None else math.hypot(float(estimate.position[0]), float(estimate.position[1]))
            speed = None if estimate is None else math.hypot(float(estimate.velocity[0]), float(estimate.velocity[1]))
            # Low, centred and still: the drone's own landing (optical-flow hold over the deck) keeps it there. The
            # deck come up against it (or the wait to centre over): land now. Not down by the timeout: the deck got
            # away from the descent (the swell's timing was off), so go back up and time it again.
            low = height is not None and height <= s.touchdown_height
            touching = height is not None and height <= s.touchdown_contact_height
            ready = low and offset is not None and speed is not None and offset <= s.touchdown_radius and speed <= s.final_max_speed
            timed_out = t - self._committed_at >= s.final_descent_timeout_s
            if height is None or ready or touching or (low and timed_out):
                self._land_at = t
                why = "no estimate" if height is None else f"height {height:.2f} m, centred {offset:.3f} m" + ("" if ready else (", on the deck" if touching else ", timed out centring"))
                self._note(t, f"touchdown: land command ({why})")
                return Guidance.land()
            if timed_out and estimate is not None:
                return self._uncommit(t, estimate, f"not down {s.final_descent_timeout_s:.0f} s after the commit (at {height:.2f} m): the deck got away")
            assert estimate is not None and offset is not None
            if offset > s.recentre_radius and landing.phase is Phase.FINAL:
                return self._uncommit(t, estimate, f"re-centring: {offset:.3f} m off-centre at {height:.2f} m")
            dt = 0.0 if landing.last_tick is None else max(0.0, min(t - landing.last_tick, 0.2))
            floor = estimate.deck_heave + s.touchdown_height - 0.03  # just below the touchdown height over the deck now
            self._touchdown_z = max(self._touchdown_z - s.final_descent_speed * dt, floor)
            return landing.setpoints.to((0.0, 0.0, self._touchdown_z), (0.0, 0.0, -s.final_descent_speed))
        if landing.phase is not Phase.LANDED and landing.phase is not Phase.ABORT:
            if inputs.landed:
                landing.enter(t, Phase.LANDED, "the drone reports it is landed")
            elif t - self._land_at >= s.landed_confirm_s:
                landing.enter(t, Phase.LANDED, f"{s.landed_confirm_s:.0f} s since the land command")
        return Guidance.land()

    def _uncommit(self, t: float, estimate: FusedEstimate, why: str) -> Guidance:
        """Back from the committed descent to FINAL's hold, to commit again."""
        self._committed_at = None
        final_z = self._landing.geometry.final_z(estimate)
        self._note(t, f"{why}; back up to {final_z:.2f} m")
        return self._landing.setpoints.to((0.0, 0.0, final_z))

    def _note(self, t: float, reason: str) -> None:
        """A step within FINAL (commit, touchdown, un-commit): logged as FINAL → FINAL with its reason."""
        self._landing.transitions.append(Transition(t, Phase.FINAL.value, Phase.FINAL.value, reason))
