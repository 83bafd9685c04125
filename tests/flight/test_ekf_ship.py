"""EKF over a ship under way: optical flow relative to the deck or the water, the ship's velocity and turn learnt.

Synthetic truth: the pad frame sails through the water at ``ship`` (pad-frame components) and turns at
``turn``; the drone holds a pad-frame position (it flies with the ship). Over the deck the optical flow
sees no motion; over the water it sees the ship's velocity at the drone's point, s + r × p.
"""

from __future__ import annotations

import math

import numpy as np

from estimation.ekf import PadEkf
from estimation.fused import EstimateSource, InertialSample, VisionFix

NAV_DT = 1 / 50
VISION_DT = 1 / 15


def _fly(ekf: PadEkf, deck, path, duration: float, ship=(1.2, -0.6), turn: float = 0.0, vision=lambda t: True, seed: int = 0, ultrasound: bool = True):
    """Feed navdata and vision for ``path(t) -> pad-frame position`` (the drone flying with the ship); return
    (t, truth position, estimate) after every navdata sample. The ultrasound reads the height over the deck
    there, and nothing over the water (or anywhere, ``ultrasound`` False)."""
    rng = np.random.default_rng(seed)
    out = []
    yaw_l = 0.3  # the drone's heading in the pad frame, held
    next_fix = 0.0
    for i in range(int(duration / NAV_DT)):
        t = i * NAV_DT
        p = path(t)
        dp = (path(t + 1e-3) - p) / 1e-3  # velocity relative to the pad frame
        over_water = deck.margin(p[0], p[1]) < 0
        flow = dp[:2] + (np.array([ship[0] - turn * p[1], ship[1] + turn * p[0]]) if over_water else 0.0)
        c, s = math.cos(yaw_l), math.sin(yaw_l)
        body = np.array([c * flow[0] + s * flow[1], -s * flow[0] + c * flow[1], dp[2]]) + rng.normal(0, 0.03, 3)
        imu_yaw = math.remainder(yaw_l + turn * t + 1.0 + rng.normal(0, 0.002), 2 * math.pi)
        altitude = None if over_water or not ultrasound else float(p[2] + rng.normal(0, 0.01))
        ekf.on_navdata(InertialSample(t, 0.0, 0.0, imu_yaw, body, altitude=altitude))
        if t >= next_fix and vision(t):
            next_fix = t + VISION_DT
            std = 0.02 + 0.01 * p[2]
            fix = VisionFix(t, p + rng.normal(0, std, 3), math.remainder(yaw_l + rng.normal(0, 0.01), 2 * math.pi), np.diag([std**2] * 3 + [0.01**2]))
            ekf.on_vision(fix)
        out.append((t, p, ekf.estimate(t)))
    return out


def _beside(t: float) -> np.ndarray:
    """Hovering 6 m to the side of the pad (over the water: the 9 m wide deck ends at 4.5 m), 5 m up."""
    return np.array([1.0, 6.0, 5.0])


def test_ship_velocity_is_learnt_over_the_water_and_the_estimate_sails_on_with_the_ship(settings):
    ekf = PadEkf(settings.ekf, settings.deck)
    track = _fly(ekf, settings.deck, _beside, 24.0, vision=lambda t: t < 14.0)
    _, _, learnt = min(track, key=lambda row: abs(row[0] - 13.9))
    assert learnt.over_deck is not None and learnt.over_deck < 0.01
    assert np.allclose(learnt.ship_velocity, [1.2, -0.6], atol=0.1), learnt.ship_velocity
    assert math.sqrt(learnt.ship_velocity_covariance[0, 0]) < 0.2
    t, truth, blind = track[-1]  # 10 s without the pad: the flow says the drone moves, it is the water that does
    assert blind.source is EstimateSource.DEAD_RECKONING
    error = float(np.linalg.norm(blind.position[:2] - truth[:2]))
    assert error < 1.0 and error < 3.0 * blind.horizontal_std  # what is left is the flow's bias, honestly stated
    assert blind.horizontal_std > learnt.horizontal_std


def test_flying_from_the_deck_out_over_the_water_keeps_the_estimate(settings):
    def outwards(t: float) -> np.ndarray:  # from over the pad to 7 m out at 0.5 m/s, then hold
        return np.array([0.0, min(0.5 * t, 7.0), 3.0])

    ekf = PadEkf(settings.ekf, settings.deck)
    track = _fly(ekf, settings.deck, outwards, 26.0)
    errors = [np.linalg.norm(est.position[:2] - p[:2]) for t, p, est in track if t > 2.0]
    assert max(errors) < 0.25, max(errors)
    _, _, last = track[-1]
    assert last.over_deck < 0.01 and np.allclose(last.ship_velocity, [1.2, -0.6], atol=0.15)


def test_back_over_the_deck_without_the_pad_the_flow_is_the_decks_again(settings):
    def homewards(t: float) -> np.ndarray:  # seen from over the water, then back over the deck at 0.5 m/s, blind
        return np.array([1.0, 6.0 - min(max(0.0, 0.5 * (t - 14.0)), 4.0), 5.0])

    ekf = PadEkf(settings.ekf, settings.deck)
    t, truth, est = _fly(ekf, settings.deck, homewards, 26.0, vision=lambda t: t < 14.0)[-1]
    assert est.over_deck > 0.95
    error = float(np.linalg.norm(est.position[:2] - truth[:2]))
    assert error < 1.0 and error < 3.0 * est.horizontal_std
    # Without the deck's geometry the ship's velocity learnt over the water is taken as a bias of the flow and
    # still added over the deck, where the flow no longer contains it: metres off in those 12 s.
    _, truth, wrong = _fly(PadEkf(settings.ekf), settings.deck, homewards, 26.0, vision=lambda t: t < 14.0)[-1]
    assert np.linalg.norm(wrong.position[:2] - truth[:2]) > 5.0


def test_a_turning_ships_rate_of_turn_is_learnt_and_keeps_the_yaw_when_the_pad_is_lost(settings):
    turn = math.radians(3.0)
    ekf = PadEkf(settings.ekf, settings.deck)
    track = _fly(ekf, settings.deck, lambda t: np.array([0.5, -0.3, 2.0]), 30.0, turn=turn, vision=lambda t: t < 25.0)
    _, _, learnt = min(track, key=lambda row: abs(row[0] - 24.9))
    assert abs(learnt.ship_turn_rate - turn) < math.radians(0.5)
    _, _, blind = track[-1]  # 5 s without vision: 15° of turn, followed
    assert abs(math.remainder(blind.yaw - 0.3, 2 * math.pi)) < math.radians(3.0)


def test_a_minute_of_dead_reckoning_over_the_deck_stays_over_the_deck(settings):
    """Searching a minute for a lost pad over the deck, the position std grows to metres (the flow's bias wanders):
    the deck's edge is then within a σ, but the ultrasound still reads the deck at the expected height, so the flow
    is not taken for the water's with the ship's unknown velocity in it — which made the std run away."""
    def hover(t: float) -> np.ndarray:
        return np.array([1.0, 2.0, 3.0])

    _, truth, est = _fly(PadEkf(settings.ekf, settings.deck), settings.deck, hover, 70.0, vision=lambda t: t < 8.0)[-1]
    assert est.over_deck > 0.95
    assert est.horizontal_std < 8.0 and np.linalg.norm(est.position[:2] - truth[:2]) < 2.0
    _, _, deaf = _fly(PadEkf(settings.ekf, settings.deck), settings.deck, hover, 70.0, vision=lambda t: t < 8.0, ultrasound=False)[-1]
    assert deaf.horizontal_std > 3.0 * est.horizontal_std  # without the ultrasound's word the deck's edge runs away with it
