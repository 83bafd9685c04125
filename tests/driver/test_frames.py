"""Navdata attitude/velocity → SPEC §1 FLU, with the SDK's sign documentation as the oracle.

The SDK reports theta (pitch) positive nose-up, phi (roll) positive right side
down, psi (yaw) positive clockwise seen from above, velocities in the
drone's x-forward / y-right / z-down axes, in milli-degrees and mm/s.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from drivers.ardrone2.navdata import CtrlState, DroneKinematics, FluState, demo_from_flu, from_flu, to_flu
from estimation.frames import body_to_pad


def kin(theta=0.0, phi=0.0, psi=0.0, vx=0.0, vy=0.0, vz=0.0, alt=0):
    return DroneKinematics(theta, phi, psi, vx, vy, vz, alt)


def test_nose_up_is_negative_flu_pitch():
    state = to_flu(kin(theta=10_000))  # 10° nose up
    assert math.isclose(state.pitch, -math.radians(10))
    nose = body_to_pad(state.roll, state.pitch, state.yaw) @ np.array([1.0, 0, 0])
    assert nose[2] > 0.1  # the nose really points up in FLU


def test_right_side_down_is_positive_flu_roll():
    state = to_flu(kin(phi=10_000))
    assert math.isclose(state.roll, math.radians(10))
    left = body_to_pad(state.roll, state.pitch, state.yaw) @ np.array([0, 1.0, 0])
    assert left[2] > 0.1  # left side up = right side down


def test_clockwise_heading_is_negative_flu_yaw():
    state = to_flu(kin(psi=90_000))  # turned 90° clockwise (to the right)
    assert math.isclose(state.yaw, -math.pi / 2)
    nose = body_to_pad(state.roll, state.pitch, state.yaw) @ np.array([1.0, 0, 0])
    assert np.allclose(nose, [0, -1, 0], atol=1e-9)  # nose now points to the old right


def test_velocities_to_si_flu():
    state = to_flu(kin(vx=1000, vy=500, vz=-250, alt=1500))  # forward 1 m/s, right 0.5 m/s, up 0.25 m/s
    assert (state.vx, state.vy, state.vz, state.altitude) == (1.0, -0.5, 0.25, 1.5)


def test_yaw_is_wrapped():
    assert math.isclose(to_flu(kin(psi=-181_000)).yaw, -math.radians(179), abs_tol=1e-9)


finite = st.floats(-3.0, 3.0)


@given(finite, st.floats(-1.5, 1.5), finite, st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5), st.floats(0, 10))
def test_from_flu_inverts_to_flu(roll, pitch, yaw, vx, vy, vz, altitude):
    original = FluState(roll, pitch, yaw, vx, vy, vz, altitude)
    back = to_flu(from_flu(original))
    assert math.isclose(back.roll, roll, abs_tol=1e-9) and math.isclose(back.pitch, pitch, abs_tol=1e-9)
    assert math.isclose(math.remainder(back.yaw - yaw, 2 * math.pi), 0, abs_tol=1e-9)
    assert (back.vx, back.vy, back.vz) == (vx, vy, vz) or np.allclose([back.vx, back.vy, back.vz], [vx, vy, vz])
    # Whole millimetres on the wire: back within half a millimetre (plus the float rounding of that half: 0.0625 → 0.062).
    assert abs(back.altitude - altitude) <= 0.0005 + 1e-12


def test_demo_from_flu_states():
    demo = demo_from_flu(FluState(0.1, 0.2, 0.3, 1.0, 2.0, 3.0, 1.25), CtrlState.HOVERING, 77, minor_state=3)
    assert demo.major_state == CtrlState.HOVERING and demo.minor_state == 3 and demo.vbat_flying_percentage == 77
    assert demo.altitude == 1250 and demo.vy == -2000.0 and demo.theta < 0
