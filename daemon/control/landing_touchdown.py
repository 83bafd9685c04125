"""FINAL and the committed descent: when to commit, how to come down, when to send land.

FINAL holds ``final_height`` over the crest of the swell until the drone is
centred, still and sure, and commits when the deck's heave predicted for the
moment of contact is calm (or after ``final_wait_max_s`` of waiting for it).
The committed descent is flown on the PID down to ``touchdown_height``,
sinks onto the deck once centred there and sends land on contact; drifting
off-centre or not being down in time un-commits, back up to FINAL's hold to
commit again — until ``final_budget_s`` in FINAL: the commit after that (as
well centred as a descent must stay) is the last, and follows the deck down.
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
        self._sinking = False  # the committed descent's last centimetres: centred at touchdown_height, sinking to contact
        self._recentres = 0  # re-centres so far in this landing: each widens the limit (gusts push every descent alike)

    @property
    def committed(self) -> bool:
        return self._committed_at is not None

    @property
    def recentre_limit(self) -> float:
        """How far off-centre the committed descent may drift before it goes back up: ``recentre_radius``,
        widened by ``recentre_radius_growth`` per re-centre so far, to ``recentre_radius_max`` at most."""
        s = self.settings
        return min(s.recentre_radius + s.recentre_radius_growth * self._recentres, s.recentre_radius_max)

    def on_enter(self, t: float, phase: Phase) -> None:
        if phase is Phase.FINAL:
            self._final_entered = t

    def _over_budget(self, t: float) -> bool:
        """``final_budget_s`` spent in FINAL by ``t``: gusts and a swell that un-commit every descent would otherwise
        hold the drone over the pad until its battery is empty (seen once in 500 runs of the envelope)."""
        return t - self._final_entered >= self.settings.final_budget_s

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
        centred = offset <= s.final_radius and speed <= s.final_max_speed
        if self._over_budget(t):
            centred = offset <= self.recentre_limit  # the last commit: as well centred as the descent must stay
        if centred and sure and (calm_deck or waited):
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
        """Committed: keep centring on the PID while descending, send land as the deck meets the drone.

        The drone's own landing descent holds position only by optical flow;
        flying the last decimetres ourselves keeps the vision-grade centring
        to touchdown. A lost fix here does not stop the descent (at this
        height the pad is too close to see whole; the EKF bridges the last
        fraction of a second), but a missing estimate sends land at once.
        The descent is steady in the world (the deck comes up to meet it at
        the calm moment the commit was timed for); at ``touchdown_height`` it
        holds until centred within ``touchdown_radius`` and still, then sinks
        onto the deck on the PID and sends land on contact (after the timeout
        it lands as it is). Drifting beyond the re-centre limit while still
        above the touchdown height, or not being down by the timeout,
        un-commits: back up to the final height to commit again.
        """
        s, landing = self.settings, self._landing
        assert self._committed_at is not None
        if self._land_at is None:
            height = None if estimate is None else float(estimate.position[2])
            if height is not None and inputs.altitude is not None:
                height = min(height, inputs.altitude)  # the ultrasound is the better judge of the last centimetres
            offset = None if estimate is None else math.hypot(float(estimate.position[0]), float(estimate.position[1]))
            speed = None if estimate is None else math.hypot(float(estimate.velocity[0]), float(estimate.velocity[1]))
            # Down at touchdown_height (the set-point at its floor over the deck), centred and still: sink the last
            # centimetres on the PID, which holds the tilt the wind needs (the drone's own landing starts its hold
            # untrimmed and drifts), and land when the deck is against the drone. Not centred: hold there until it
            # is, or land as it is after the timeout. The set-point never down by the timeout: the deck got away
            # from the descent (the swell's timing was off): go back up and time it again.
            touching = height is not None and height <= s.touchdown_contact_height
            timed_out = t - self._committed_at >= s.final_descent_timeout_s
            at_floor = estimate is not None and self._touchdown_z <= estimate.deck_heave + s.touchdown_height + 1e-6
            # Timed out with the set-point at the floor lands as it is only when the drone is down there too: a deck
            # falling away faster than the drone follows leaves it higher, and the drone's own untrimmed descent from
            # there drifts off the pad (0.49 m from 0.31 m up in a rough sea): that is the deck getting away.
            down = height is not None and height <= s.touchdown_height
            # Committed after final_budget_s in FINAL, the descent no longer goes back up: it keeps centring and
            # following the deck down, lands once down at touchdown_height and within the re-centre limit (gusts
            # pushed one 0.63 m off on its way down), and after last_commit_timeout_s lands as it is.
            last = self._over_budget(self._committed_at)
            centred_enough = offset is not None and offset <= self.recentre_limit
            last_lands = last and ((down and centred_enough) or t - self._committed_at >= s.last_commit_timeout_s)
            if height is None or touching or (timed_out and not last and (at_floor or self._sinking) and down) or last_lands:
                self._land_at = t
                why = "no estimate" if height is None else f"height {height:.2f} m, centred {offset:.3f} m" + (
                    ", on the deck" if touching else f", the last commit ({s.final_budget_s:.0f} s in FINAL)" if last else ", timed out centring"
                )
                self._note(t, f"touchdown: land command ({why})")
                return Guidance.land()
            assert estimate is not None and offset is not None and speed is not None
            if timed_out and not last:
                return self._uncommit(t, estimate, f"not down {s.final_descent_timeout_s:.0f} s after the commit (at {height:.2f} m): the deck got away")
            limit = self.recentre_limit
            if offset > limit and not self._sinking and not last:
                self._recentres += 1
                return self._uncommit(t, estimate, f"re-centring: {offset:.3f} m off-centre at {height:.2f} m (limit {limit:.2f} m, now {self.recentre_limit:.2f} m)")
            self._sinking = self._sinking or (at_floor and offset <= s.touchdown_radius and speed <= s.final_max_speed)
            dt = 0.0 if landing.last_tick is None else max(0.0, min(t - landing.last_tick, 0.2))
            # The floor over the deck as it is now: touchdown_height, or (sinking) a little into the deck.
            floor = estimate.deck_heave + (s.touchdown_contact_height - 0.05 if self._sinking else s.touchdown_height)
            sinking_to = self._touchdown_z - s.final_descent_speed * dt
            self._touchdown_z = max(sinking_to, floor)
            # At the floor the set-point moves with the deck (no sink rate left to feed forward into the climb).
            vz = -s.final_descent_speed if sinking_to > floor else estimate.deck_heave_rate
            return landing.setpoints.to((0.0, 0.0, self._touchdown_z), (0.0, 0.0, vz))
        if landing.phase is not Phase.LANDED and landing.phase is not Phase.ABORT:
            if inputs.landed:
                landing.enter(t, Phase.LANDED, "the drone reports it is landed")
            elif t - self._land_at >= s.landed_confirm_s:
                landing.enter(t, Phase.LANDED, f"{s.landed_confirm_s:.0f} s since the land command")
        return Guidance.land()

    def _uncommit(self, t: float, estimate: FusedEstimate, why: str) -> Guidance:
        """Back from the committed descent to FINAL's hold, to commit again."""
        self._committed_at = None
        self._sinking = False
        final_z = self._landing.geometry.final_z(estimate)
        self._note(t, f"{why}; back up to {final_z:.2f} m")
        return self._landing.setpoints.to((0.0, 0.0, final_z))

    def _note(self, t: float, reason: str) -> None:
        """A step within FINAL (commit, touchdown, un-commit): logged as FINAL → FINAL with its reason."""
        self._landing.transitions.append(Transition(t, Phase.FINAL.value, Phase.FINAL.value, reason))
