"""REF bit 8 toggles the emergency state on a rising edge only: the driver must make every edge itself.

With a 5 Hz keep-alive the last REF on the wire right after a confirmation
still has the bit high for up to 200 ms; a reset (or a new emergency) sent
in that window needs a low REF first, or the drone sees high → high and
does nothing.
"""

from __future__ import annotations

import asyncio
import tomllib

import pytest

from drivers.ardrone2 import at
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.navdata import DroneState
from drivers.ardrone2.settings import DriverSettings
from tests.conftest import REPO
from tests.driver.peer import FakeDrone

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


@pytest.fixture(scope="module")
def slow_keepalive():
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"]).model_copy(update={"keepalive_hz": 5.0})


def _ref_bits_per_datagram(peer: FakeDrone, since_index: int) -> list[list[bool]]:
    return [[c.emergency for c in r.commands if isinstance(c, at.Ref)] for r in peer.received[since_index:]]


async def test_reset_right_after_confirmation_makes_its_own_edge(slow_keepalive):
    async with FakeDrone() as peer, Drone(slow_keepalive, host="127.0.0.1", ports=peer.ports) as drone:
        for _ in range(3):
            await drone.takeoff()
            await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
            await drone.emergency()
            await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
            mark = len(peer.received)
            await drone.reset_emergency()  # no pause: the bit sent last is most likely still high
            await drone.wait_for(lambda nav: DroneState.EMERGENCY not in nav.state, 5.0)
            bits = [b for datagram in _ref_bits_per_datagram(peer, mark) for b in datagram]
            assert True in bits and not peer.state.emergency


async def test_emergency_right_after_a_reset_is_not_swallowed(slow_keepalive):
    async with FakeDrone() as peer, Drone(slow_keepalive, host="127.0.0.1", ports=peer.ports) as drone:
        await drone.takeoff()
        await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
        await drone.emergency()
        await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
        await drone.reset_emergency()
        await drone.wait_for(lambda nav: DroneState.EMERGENCY not in nav.state, 5.0)
        await drone.emergency()  # the reset's high bit may still be the last one sent
        await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
        assert peer.state.emergency


async def test_land_while_the_emergency_bit_is_held_does_not_toggle_twice(slow_keepalive):
    async with FakeDrone() as peer, Drone(slow_keepalive, host="127.0.0.1", ports=peer.ports) as drone:
        await drone.takeoff()
        await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
        mark = len(peer.received)
        peer.navdata_paused = True  # the confirmation comes late: keep-alive ticks fall in between
        await drone.emergency()
        await drone.land()  # an operator pressing both: the held bit must stay high until confirmed
        await asyncio.sleep(0.45)
        peer.navdata_paused = False
        await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
        bits = [b for datagram in _ref_bits_per_datagram(peer, mark) for b in datagram]
        rises = sum(1 for a, b in zip([False, *bits], bits) if b and not a)
        assert rises == 1, f"REF bit 8 sequence {bits}"
        assert peer.state.emergency
