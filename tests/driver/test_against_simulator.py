"""The driver against the built-in simulator: both ends of the same wire formats must agree on behaviour too."""

from __future__ import annotations

import pytest

from drivers.ardrone2.drone import Drone
from drivers.ardrone2.navdata import CtrlState, DroneState
from drivers.ardrone2.settings import DriverPorts

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(120)]


async def test_handshake_config_takeoff_video_and_emergency_with_the_simulator(settings):
    from drivers.simulator.server import SimServer
    from drivers.simulator.settings import SimPorts

    async with SimServer(settings, "default", 1, ports=SimPorts(at=0, navdata=0, video=0, control=0, truth=0)) as sim:
        ports = DriverPorts(at=sim.ports.at, navdata=sim.ports.navdata, video=sim.ports.video, control=sim.ports.control)
        async with Drone(settings.driver, host="127.0.0.1", ports=ports) as drone:
            assert DroneState.NAVDATA_BOOTSTRAP not in drone.latest.state
            assert drone.latest.ctrl_state is CtrlState.LANDED and drone.latest.flu is not None
            config = await drone.read_config()
            assert config["video:video_channel"] == str(settings.driver.video_channel)
            assert config["general:navdata_demo"] == ("TRUE" if settings.driver.navdata_demo else "FALSE")
            limits = settings.driver.drone_config
            assert config["control:altitude_max"] == str(limits.altitude_max_mm) != "3000"  # not the factory ceiling
            assert sim.sim.limits.altitude_max == pytest.approx(limits.altitude_max)
            assert sim.sim.limits.euler_angle_max == pytest.approx(limits.euler_angle_max, abs=1e-6)
            assert sim.sim.limits.vz_max == pytest.approx(limits.vz_max) and sim.sim.limits.yaw_rate_max == pytest.approx(limits.yaw_rate_max, abs=1e-6)
            await drone.takeoff()
            await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 15.0)
            frames = []
            async for frame in drone.video():
                frames.append(frame)
                if len(frames) == 5:
                    break
            assert all(f.image.shape == (360, 640, 3) for f in frames)
            assert [f.frame_number for f in frames] == sorted(f.frame_number for f in frames)
            await drone.emergency()
            nav = await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
            assert DroneState.FLYING not in nav.state
            assert sum(drone.stats.navdata_dropped.values()) == 0 and drone.decoder.stats.errors == 0
