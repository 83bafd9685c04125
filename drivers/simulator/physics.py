"""Flight model of the AR.Drone 2.0 *with its onboard autopilot* (what a PCMD actually does).

The client never commands motors: PCMD roll/pitch are tilt set-points
(fractions of ``control:euler_angle_max``), gaz a vertical-speed set-point
(fraction of ``control:control_vz_max``), yaw a yaw-rate set-point
(fraction of ``control:control_yaw``); a hover PCMD (flag 0) or no input
makes the drone hold its position over the surface below by optical flow,
and its altitude. So the model is the closed loop the drone presents:

- tilt follows its set-point with a first-order lag; the thrust vector
  tilts with the body, so the body tilts when it accelerates, as a real one
  does, and horizontal acceleration is ``g·tan(tilt)`` minus linear drag
  against the air (wind moves the air);
- vertical speed follows its set-point with a first-order lag (gravity is
  compensated by the autopilot, as on the drone);
- the control states TAKEOFF → HOVERING/FLYING → LANDING → LANDED, and the
  emergency cut-out (motors off: it falls);
- contact with the deck (the drone then rides the moving deck) or the sea.

Everything is SI and FLU in the sea-fixed world frame W (see ``ship.py``).
Pure and deterministic: the only inputs are the arguments of :meth:`step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drivers.ardrone2.navdata import CtrlState
from drivers.simulator.settings import SimFlightModel
from drivers.simulator.ship import DeckPose, rotation_rpy
from estimation.frames import euler_from_rotation, rot_z, wrap_angle

GRAVITY = 9.81


@dataclass(frozen=True, slots=True)
class Limits:
    """The AR.Drone configuration keys that shape the response (SI)."""

    euler_angle_max: float  # rad, control:euler_angle_max
    vz_max: float  # m/s, control:control_vz_max
    yaw_rate_max: float  # rad/s, control:control_yaw
    altitude_max: float  # m, control:altitude_max


@dataclass(frozen=True, slots=True)
class PilotInput:
    """A PCMD in helideck's FLU signs; ``progressive`` False is the hover flag (arguments ignored)."""

    progressive: bool = False
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0

    @property
    def active(self) -> bool:
        return self.progressive and any(v != 0.0 for v in (self.roll, self.pitch, self.gaz, self.yaw))


HOVER = PilotInput()


@dataclass(frozen=True, slots=True)
class DeckArea:
    """The deck rectangle in the pad frame L (centre and half sizes), where the drone can stand."""

    centre: tuple[float, float]
    half_length: float
    half_width: float

    def contains(self, x: float, y: float) -> bool:
        return abs(x - self.centre[0]) <= self.half_length and abs(y - self.centre[1]) <= self.half_width


@dataclass(frozen=True, slots=True)
class Surface:
    """What is straight below the drone: the deck or the sea, how far, and how it moves."""

    kind: str  # "deck" or "sea"
    height: float  # vertical distance body origin → surface (m)
    velocity: np.ndarray  # of the surface material below, in W


@dataclass
class DroneState:
    """Mutable state of the airframe and autopilot (W frame, SI)."""

    position: np.ndarray
    velocity: np.ndarray
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0
    ctrl: CtrlState = CtrlState.LANDED
    emergency: bool = False
    user_emergency: bool = False
    motors_on: bool = False
    battery_percent: float = 100.0
    # Standing on something: the body pose in that surface's frame (pad frame L for the deck, W for the sea).
    attached_to: str | None = "deck"
    attached_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attached_yaw: float = 0.0
    # Optical-flow position hold: displacement over the surface since the hold began.
    hold_displacement: np.ndarray = field(default_factory=lambda: np.zeros(2))
    hold_surface: str | None = None
    hold_integral: np.ndarray = field(default_factory=lambda: np.zeros(2))
    altitude_ref: float | None = None
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_rates: np.ndarray = field(default_factory=lambda: np.zeros(3))  # body p, q, r

    @property
    def rotation(self) -> np.ndarray:
        return rotation_rpy(self.roll, self.pitch, self.yaw)

    @property
    def flying(self) -> bool:
        return self.attached_to is None


class FlightModel:
    """Advances a :class:`DroneState` by one fixed step."""

    def __init__(self, constants: SimFlightModel, deck: DeckArea) -> None:
        self.k = constants
        self.deck = deck

    # -- geometry

    def surface_below(self, position_w: np.ndarray, deck: DeckPose) -> Surface:
        p_l = deck.to_pad(position_w)
        if self.deck.contains(p_l[0], p_l[1]):
            normal = deck.rotation[:, 2]
            height = float(normal @ (position_w - deck.position)) / max(1e-6, float(normal[2]))
            if height > -0.5:  # not below the deck (then the sea is the relevant surface... but we are inside the hull)
                foot = position_w - np.array([0.0, 0.0, height])
                return Surface("deck", height, deck.point_velocity(foot))
        return Surface("sea", float(position_w[2]), np.zeros(3))

    # -- state changes asked for by commands

    def place_on_deck(self, state: DroneState, position_l: np.ndarray, yaw_l: float, deck: DeckPose) -> None:
        state.attached_to = "deck"
        state.attached_position = np.array([position_l[0], position_l[1], self.k.rest_height])
        state.attached_yaw = yaw_l
        state.ctrl = CtrlState.LANDED
        state.motors_on = False
        self._follow_attachment(state, deck)

    def place_flying(self, state: DroneState, position_w: np.ndarray, yaw_w: float, deck: DeckPose) -> None:
        """Hovering at a point, moving with the surface below (as a drone that had been holding there)."""
        state.attached_to = None
        state.position = np.array(position_w, dtype=float)
        state.velocity = self.surface_below(state.position, deck).velocity.copy()
        state.roll = state.pitch = state.yaw_rate = 0.0
        state.yaw = yaw_w
        state.ctrl = CtrlState.HOVERING
        state.motors_on = True
        state.altitude_ref = float(position_w[2])
        state.hold_surface = None

    # -- the step

    def step(self, state: DroneState, pilot: PilotInput, takeoff: bool, limits: Limits, wind_w: np.ndarray, deck: DeckPose, dt: float) -> Surface:
        """One step of ``dt`` seconds; returns what is below the drone afterwards (the sensors need it too).

        ``takeoff`` is the REF take-off bit (a level, as the drone reads it).
        """
        k = self.k
        if state.motors_on:
            state.battery_percent = max(0.0, state.battery_percent - k.battery_drain_per_min * dt / 60.0)
        if state.attached_to is not None:
            self._follow_attachment(state, deck)
            can_fly = not state.emergency and state.battery_percent > k.battery_critical_percent
            if takeoff and can_fly and state.attached_to == "deck":
                state.attached_to = None
                state.ctrl = CtrlState.TAKEOFF
                state.motors_on = True
                state.hold_surface = None
                state.altitude_ref = None
            return self.surface_below(state.position, deck)
        surface = self.surface_below(state.position, deck)
        if state.emergency:
            self._fall(state, wind_w, dt)
        else:
            if not takeoff and state.ctrl in (CtrlState.TAKEOFF, CtrlState.FLYING, CtrlState.HOVERING):
                state.ctrl = CtrlState.LANDING
            if state.battery_percent <= k.battery_critical_percent and state.ctrl != CtrlState.LANDING:
                state.ctrl = CtrlState.LANDING
            self._autopilot(state, pilot, limits, wind_w, surface, dt)
        return self._contact(state, deck)

    # -- pieces

    def _follow_attachment(self, state: DroneState, deck: DeckPose) -> None:
        if state.attached_to == "deck":
            state.position = deck.to_world(state.attached_position)
            state.velocity = deck.point_velocity(state.position)
            r_wb = deck.rotation @ rot_z(state.attached_yaw)
        else:  # floating on the sea
            state.velocity = np.zeros(3)
            r_wb = rot_z(state.attached_yaw)
        state.roll, state.pitch, state.yaw = euler_from_rotation(r_wb)
        state.yaw_rate = 0.0
        state.acceleration = np.zeros(3)
        state.angular_rates = np.zeros(3)

    def _fall(self, state: DroneState, wind_w: np.ndarray, dt: float) -> None:
        drag = self.k.drag_per_s * (state.velocity - wind_w)
        drag[2] *= 0.3
        state.acceleration = np.array([0.0, 0.0, -GRAVITY]) - drag
        state.velocity = state.velocity + state.acceleration * dt
        state.position = state.position + state.velocity * dt
        state.angular_rates = np.zeros(3)

    def _autopilot(self, state: DroneState, pilot: PilotInput, limits: Limits, wind_w: np.ndarray, surface: Surface, dt: float) -> None:
        k = self.k
        if state.ctrl in (CtrlState.FLYING, CtrlState.HOVERING):
            state.ctrl = CtrlState.FLYING if pilot.active else CtrlState.HOVERING
        # Zero tilt commands (or the hover flag) engage the optical-flow position hold, as sticks released do.
        holding = state.ctrl in (CtrlState.TAKEOFF, CtrlState.LANDING) or not pilot.progressive or (pilot.roll == 0.0 and pilot.pitch == 0.0)
        cos_yaw, sin_yaw = math.cos(state.yaw), math.sin(state.yaw)
        # Horizontal: tilt set-points from the pilot, or from the optical-flow position hold.
        if holding:
            v_rel = (state.velocity - surface.velocity)[:2]
            if state.hold_surface != surface.kind:
                state.hold_surface = surface.kind
                state.hold_displacement = np.zeros(2)
                state.hold_integral = np.zeros(2)
            # The trim learns the steady push of the wind and the ship's motion (the drone estimates these too).
            reach = GRAVITY * math.tan(limits.euler_angle_max)
            state.hold_integral = np.clip(state.hold_integral + k.hover_trim_per_s2 * v_rel * dt, -reach, reach)
            if float(np.hypot(v_rel[0], v_rel[1])) > 0.3:
                state.hold_displacement = np.zeros(2)  # still braking: hold where it comes to rest, do not fly back
            else:
                state.hold_displacement = state.hold_displacement + v_rel * dt
            a_des_w = -k.hover_kp_per_s2 * state.hold_displacement - k.hover_kv_per_s * v_rel - state.hold_integral
            a_des_h = (cos_yaw * a_des_w[0] + sin_yaw * a_des_w[1], -sin_yaw * a_des_w[0] + cos_yaw * a_des_w[1])
            pitch_ref = math.atan(a_des_h[0] / GRAVITY)
            roll_ref = -math.atan(a_des_h[1] * math.cos(state.pitch) / GRAVITY)
            limit = limits.euler_angle_max
            pitch_ref = min(limit, max(-limit, pitch_ref))
            roll_ref = min(limit, max(-limit, roll_ref))
        else:
            state.hold_surface = None
            pitch_ref = pilot.pitch * limits.euler_angle_max
            roll_ref = pilot.roll * limits.euler_angle_max
        alpha = 1.0 - math.exp(-dt / k.attitude_tau_s)
        new_roll = state.roll + (roll_ref - state.roll) * alpha
        new_pitch = state.pitch + (pitch_ref - state.pitch) * alpha
        yaw_rate_ref = pilot.yaw * limits.yaw_rate_max if pilot.progressive else 0.0
        state.yaw_rate += (yaw_rate_ref - state.yaw_rate) * (1.0 - math.exp(-dt / k.yaw_rate_tau_s))
        # Body rates (small-angle): what the gyros see.
        state.angular_rates = np.array([(new_roll - state.roll) / dt, (new_pitch - state.pitch) / dt, state.yaw_rate])
        state.roll, state.pitch = new_roll, new_pitch
        state.yaw = wrap_angle(state.yaw + state.yaw_rate * dt)
        # Vertical: a speed set-point, or altitude hold.
        z = float(state.position[2])
        if state.ctrl == CtrlState.TAKEOFF:
            vz_ref = k.takeoff_vz
            if surface.height - k.rest_height >= k.takeoff_height:
                state.ctrl = CtrlState.HOVERING
                state.altitude_ref = z
                vz_ref = 0.0
        elif state.ctrl == CtrlState.LANDING:
            vz_ref = -k.landing_vz
        elif pilot.progressive and pilot.gaz != 0.0:
            vz_ref = pilot.gaz * limits.vz_max
            state.altitude_ref = None
        else:
            if state.altitude_ref is None:
                state.altitude_ref = z
            vz_ref = max(-limits.vz_max, min(limits.vz_max, k.altitude_kp_per_s * (state.altitude_ref - z)))
        if state.ctrl != CtrlState.LANDING and surface.height > limits.altitude_max - 0.05:
            ceiling = k.altitude_kp_per_s * (limits.altitude_max - surface.height)
            if vz_ref > ceiling:
                vz_ref = max(-limits.vz_max, ceiling)
                state.altitude_ref = None
        # Exact first-order step, so the response does not depend on dt.
        az = (vz_ref - float(state.velocity[2])) * (1.0 - math.exp(-dt / k.vz_tau_s)) / dt
        # The thrust vector tilts with the body: horizontal acceleration = (g + az)·tan(tilt), against drag.
        z_body = state.rotation[:, 2]
        thrust_per_mass = (GRAVITY + az) / max(0.2, float(z_body[2]))
        air = state.velocity - wind_w
        acceleration = thrust_per_mass * z_body - np.array([0.0, 0.0, GRAVITY])
        acceleration[:2] -= k.drag_per_s * air[:2]
        acceleration[2] = az
        state.acceleration = acceleration
        state.velocity = state.velocity + acceleration * dt
        state.position = state.position + state.velocity * dt

    def _contact(self, state: DroneState, deck: DeckPose) -> Surface:
        k = self.k
        surface = self.surface_below(state.position, deck)
        if surface.height > k.rest_height:
            return surface
        if surface.kind == "sea":
            # Ditched: the motors cut out and it floats where it fell.
            state.position = np.array([state.position[0], state.position[1], k.rest_height])
            state.attached_to = "sea"
            state.attached_yaw = state.yaw
            state.motors_on = False
            state.emergency = True
            state.ctrl = CtrlState.DEFAULT
            self._follow_attachment(state, deck)
            return self.surface_below(state.position, deck)
        relative = state.velocity - surface.velocity
        if state.emergency or state.ctrl == CtrlState.LANDING or relative[2] < -1.0:
            p_l = deck.to_pad(state.position)
            r_lb = deck.rotation.T @ state.rotation
            yaw_l = euler_from_rotation(r_lb)[2]
            state.attached_to = "deck"
            state.attached_position = np.array([p_l[0], p_l[1], k.rest_height])
            state.attached_yaw = yaw_l
            state.motors_on = False
            state.ctrl = CtrlState.DEFAULT if state.emergency else CtrlState.LANDED
            self._follow_attachment(state, deck)
            return self.surface_below(state.position, deck)
        # Pressed onto the deck while flying: stand on it but keep the motors running.
        state.position = state.position + np.array([0.0, 0.0, k.rest_height - surface.height])
        if relative[2] < 0:
            state.velocity = state.velocity - np.array([0.0, 0.0, relative[2]])
        return self.surface_below(state.position, deck)
