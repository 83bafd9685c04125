"""Connecting to a drone that is already in the air must not land it (a daemon restart mid-flight, a second client)."""

from __future__ import annotations

import asyncio
import time
import tomllib

import pytest

from drivers.ardrone2 import at
from drivers.ardrone2.drone import Drone, LinkLost
from drivers.ardrone2.navdata import CtrlState, DroneState
from drivers.ardrone2.settings import DriverPorts, DriverSettings
from tests.conftest import REPO
from tests.driver.peer import FakeDrone

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(90)]


@pytest.fixture(scope="module")
def driver_settings():
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"])


def _refs(peer: FakeDrone) -> list[tuple[float, at.Ref]]:
    return [(t, c) for t, c in peer.commands() if isinstance(c, at.Ref)]


async def test_no_ref_before_the_first_navdata_and_a_flying_peer_stays_up(driver_settings):
    async with FakeDrone() as peer:
        peer.state.flying = True
        async with Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
            await asyncio.sleep(0.5)
            assert peer.first_navdata_at is not None
            refs = _refs(peer)
            assert refs, "the keep-alive sends REF once the state is known"
            assert all(t >= peer.first_navdata_at for t, _ in refs), "a REF went out before the drone's state was known"
            assert all(c.takeoff for _, c in refs), "a REF without the take-off bit would land the flying drone"
            assert peer.state.flying and drone.joined_airborne
            before = [c for t, c in peer.commands() if t < peer.first_navdata_at]
            assert before and all(isinstance(c, at.Comwdg) for c in before), "only COMWDG keeps the link alive before navdata"
            await drone.land()  # the caller's word still lands it
            await drone.wait_for(lambda nav: DroneState.FLYING not in nav.state, 5.0)
            await asyncio.sleep(0.2)
            assert not peer.state.flying and not _refs(peer)[-1][1].takeoff


async def test_a_landed_peer_gets_no_take_off_bit(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        await asyncio.sleep(0.3)
        refs = _refs(peer)
        assert refs and not any(c.takeoff for _, c in refs)
        assert not peer.state.flying and not drone.joined_airborne


async def test_a_drone_that_restarted_on_the_ground_is_not_taken_off_again(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        await drone.takeoff()
        await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
        events = drone.link_events()
        peer.navdata_paused = True  # a reboot: silence, then on the ground with navdata back in bootstrap mode
        assert isinstance(await asyncio.wait_for(events.__anext__(), 5.0), LinkLost) and not drone.link_up
        await events.aclose()
        peer.state.flying = False
        peer.state.bootstrap = True
        peer.state.configs.clear()  # back at its factory configuration
        await asyncio.sleep(0.3)
        assert not peer.state.flying, "a REF with the take-off bit reached the drone while its state was unknown"
        peer.navdata_paused = False
        # Deadlines only (a dozen acknowledged round trips; the test's 90 s timeout is the backstop)
        await drone.wait_for(lambda nav: DroneState.NAVDATA_BOOTSTRAP not in nav.state, 10.0)  # configured again
        await drone.wait_for(lambda nav: "control:control_yaw" in peer.state.configs and DroneState.COMMAND_ACK not in nav.state, 10.0)
        assert peer.state.configs["control:altitude_max"] == str(driver_settings.drone_config.altitude_max_mm)
        assert not peer.state.flying and not _refs(peer)[-1][1].takeoff


async def test_joining_the_simulator_in_the_air_keeps_it_flying(settings):
    from drivers.simulator.scenario import parse_scenario
    from drivers.simulator.server import SimServer
    from drivers.simulator.settings import SimPorts

    scenario = parse_scenario({"name": "airborne", "start": {"position": [0.0, 0.0, 1.5], "flying": True}})
    async with SimServer(settings, scenario, 1, ports=SimPorts(at=0, navdata=0, video=0, control=0, truth=0)) as sim:
        ports = DriverPorts(at=sim.ports.at, navdata=sim.ports.navdata, video=sim.ports.video, control=sim.ports.control)
        async with Drone(settings.driver, host="127.0.0.1", ports=ports) as drone:
            assert drone.joined_airborne
            states = []
            deadline = time.monotonic() + 1.5
            async for nav in drone.navdata():
                states.append(nav.ctrl_state)
                if time.monotonic() > deadline:
                    break
            assert states and all(s in (CtrlState.FLYING, CtrlState.HOVERING) for s in states), f"the drone left the air: {states}"
            assert sim.sim.link.takeoff and sim.sim.state.flying
