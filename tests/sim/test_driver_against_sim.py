"""Our own driver flies the served simulator over loopback: the two halves of the protocol agree."""

from __future__ import annotations

import asyncio

import cv2
import pytest

from drivers.ardrone2.drone import Drone
from drivers.ardrone2.navdata import CtrlState, DroneState
from drivers.ardrone2.settings import DriverPorts
from drivers.simulator.server import SimServer
from tests.sim.conftest import FREE_PORTS

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(120)]


async def test_driver_handshakes_flies_streams_and_recovers_from_emergency(settings):
    async with SimServer(settings, "default", seed=6, ports=FREE_PORTS) as server:
        ports = server.ports
        driver_ports = DriverPorts(at=ports.at, navdata=ports.navdata, video=ports.video, control=ports.control)
        async with Drone(settings.driver, host="127.0.0.1", ports=driver_ports) as drone:
            assert DroneState.NAVDATA_BOOTSTRAP not in drone.latest.state
            assert server.sim.link.video_channel == settings.driver.video_channel
            config = await drone.read_config()
            assert config["general:navdata_demo"] == ("TRUE" if settings.driver.navdata_demo else "FALSE")

            await drone.takeoff()
            nav = await drone.wait_for(lambda n: n.ctrl_state == CtrlState.HOVERING, 30.0)  # deadlines only: the climb's timing is test_flight's
            assert 0.8 < nav.flu.altitude < 1.3

            async def first_frames(count: int):
                frames = []
                async for frame in drone.video():
                    frames.append(frame)
                    if len(frames) >= count:
                        return frames

            frames = await asyncio.wait_for(first_frames(10), 30.0)
            hsv = cv2.cvtColor(frames[-1].image, cv2.COLOR_BGR2HSV)
            assert cv2.inRange(hsv, (50, 150, 60), (70, 255, 140)).mean() > 2  # the green disc below

            for _ in range(50):  # a set-point lives for command_timeout_s: renew it, as a controller does
                drone.move(0.0, 0.4, 0.0, 0.0)
                await asyncio.sleep(0.1)
                if drone.latest.flu.vx > 0.5:
                    break
            assert drone.latest.flu.vx > 0.5
            assert server.sim.truth.body_velocity_l[0] > 0.4  # forward is forward on both sides
            drone.hover()
            await drone.emergency()
            nav = await drone.wait_for(lambda n: DroneState.EMERGENCY in n.state, 5.0)
            deadline = asyncio.get_running_loop().time() + 10.0
            while server.sim.truth.height_above_surface > 0.05:  # it falls onto the deck
                assert asyncio.get_running_loop().time() < deadline, "the drone did not come down"
                await asyncio.sleep(0.05)
            await drone.reset_emergency()
            nav = await drone.wait_for(lambda n: DroneState.EMERGENCY not in n.state, 10.0)
            assert nav.ctrl_state == CtrlState.LANDED
