"""The driver against a drone peer written for these tests (tests/driver/peer.py), over real loopback sockets."""

from __future__ import annotations

import asyncio
import math
import time
import tomllib

import pytest

from drivers.ardrone2 import at
from drivers.ardrone2.drone import Drone, LinkLost, LinkRestored
from drivers.ardrone2.errors import AtArgumentError, DriverError, LinkError
from drivers.ardrone2.navdata import DroneState, encode_navdata
from drivers.ardrone2.settings import DriverPorts, DriverSettings
from tests.conftest import REPO
from tests.driver.peer import FakeDrone

pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope="module")
def driver_settings():
    """The [driver] section of the repository's config.toml, validated by its own schema.

    Read on its own so these tests exercise the driver even while another
    layer's section of the shared file is mid-change.
    """
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"])


async def test_handshake_configures_the_drone(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        assert not peer.state.bootstrap and not peer.state.command_ack
        assert peer.state.configs == {
            "custom:session_id": driver_settings.session_id,
            "custom:profile_id": driver_settings.user_id,
            "custom:application_id": driver_settings.application_id,
            "general:navdata_demo": "TRUE",
            "video:video_channel": "1",
            "control:altitude_max": "10000",  # the factory 3000 mm would cap the planner's climbs
            "control:euler_angle_max": "0.209440",
            "control:control_vz_max": "700.000000",
            "control:control_yaw": "1.745329",
        }
        commands = [c for _, c in peer.commands()]
        configs = [i for i, c in enumerate(commands) if isinstance(c, at.Config)]
        for index in configs:  # every CONFIG comes right after its CONFIG_IDS
            assert isinstance(commands[index - 1], at.ConfigIds)
            assert commands[index - 1].session == driver_settings.session_id
        # each CONFIG is acknowledged with CTRL=5 before the next CONFIG goes out
        for first, second in zip(configs, configs[1:]):
            between = commands[first:second]
            assert any(isinstance(c, at.Ctrl) and c.mode == at.CTRL_MODE_ACK for c in between)
        assert drone.stats.configs_acked == 9
        assert drone.latest is not None and DroneState.NAVDATA_DEMO in drone.latest.state


async def test_drone_config_is_applied_as_configured_or_left_alone(driver_settings):
    custom = driver_settings.drone_config.model_copy(update={"altitude_max_mm": 6000, "euler_angle_max_deg": 20.0, "control_yaw_deg_s": 200.0})
    async with FakeDrone() as peer, Drone(driver_settings.model_copy(update={"drone_config": custom}), host="127.0.0.1", ports=peer.ports):
        assert peer.state.configs["control:altitude_max"] == "6000"
        assert float(peer.state.configs["control:euler_angle_max"]) == pytest.approx(math.radians(20.0), abs=1e-6)
        assert float(peer.state.configs["control:control_yaw"]) == pytest.approx(math.radians(200.0), abs=1e-6)
    untouched = driver_settings.drone_config.model_copy(update={"apply": False})
    async with FakeDrone() as peer, Drone(driver_settings.model_copy(update={"drone_config": untouched}), host="127.0.0.1", ports=peer.ports) as drone:
        assert not any(key.startswith("control:") for key in peer.state.configs) and drone.stats.configs_acked == 5


@pytest.mark.parametrize("key, value", [("altitude_max_mm", 100), ("euler_angle_max_deg", 45.0), ("control_vz_max_mm_s", 5000.0), ("control_yaw_deg_s", 10.0)])
def test_drone_config_out_of_the_firmware_range_is_refused_by_name(key, value):
    from daemon.errors import ConfigError
    from daemon.settings import parse_settings

    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    data["driver"]["drone_config"][key] = value
    with pytest.raises(ConfigError, match=rf"driver\.drone_config\.{key}"):
        parse_settings(data, "config.toml")


async def test_keepalive_rate_and_sequence_monotonicity(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        drone.move(0.2, -0.3, 0.4, -0.5)
        start = time.perf_counter()
        for _ in range(50):  # keep renewing the set-point like a 10 Hz controller would
            await asyncio.sleep(0.1)
            drone.move(0.2, -0.3, 0.4, -0.5)
        end = time.perf_counter()
        refs = [t for t, c in peer.commands() if isinstance(c, at.Ref) and start <= t <= end]
        duration = end - start
        assert duration >= 5.0
        assert len(refs) / duration >= 25.0
        for second in range(5):  # sustained: every one-second window, not just the average
            window = [t for t in refs if start + second <= t < start + second + 1]
            assert len(window) >= 25, f"second {second}: {len(window)} keep-alives"
        gaps = [b - a for a, b in zip(refs, refs[1:])]
        assert max(gaps) < 0.5  # far inside the drone's 2 s watchdog even when the machine hiccups
        sequences = [at.sequence_of(c) for _, c in peer.commands()]
        assert None not in sequences
        assert all(b > a for a, b in zip(sequences, sequences[1:])) and sequences[0] == 1
        pcmds = [c for t, c in peer.commands() if isinstance(c, at.Pcmd) and start <= t <= end]
        assert pcmds and all(not c.hover for c in pcmds)
        flu = at.flu_from_pcmd(pcmds[-1].roll, pcmds[-1].pitch, pcmds[-1].gaz, pcmds[-1].yaw)
        assert flu == pytest.approx((0.2, -0.3, 0.4, -0.5))
        assert drone.stats.keepalive_ticks >= 125


async def test_stale_setpoint_decays_to_hover(driver_settings):
    fast = driver_settings.model_copy(update={"command_timeout_s": 0.2})
    async with FakeDrone() as peer, Drone(fast, host="127.0.0.1", ports=peer.ports) as drone:
        drone.move(0.5, 0.0, 0.0, 0.0)
        moved_at = time.perf_counter()
        await asyncio.sleep(0.6)
        late = [c for t, c in peer.commands() if isinstance(c, at.Pcmd) and t > moved_at + 0.3]
        early = [c for t, c in peer.commands() if isinstance(c, at.Pcmd) and moved_at < t < moved_at + 0.15]
        assert early and all(not c.hover and c.roll == pytest.approx(0.5) for c in early)
        assert late and all(c.hover for c in late)


@pytest.mark.parametrize("bad", [(1.5, 0, 0, 0), (0, float("nan"), 0, 0), (0, 0, -2, 0), (0, 0, 0, float("inf"))])
async def test_out_of_range_move_is_refused_and_loop_keeps_running(driver_settings, bad):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        drone.move(0.1, 0.1, 0.1, 0.1)
        with pytest.raises(AtArgumentError):
            drone.move(*bad)
        ticks = drone.stats.keepalive_ticks
        await asyncio.sleep(0.2)
        assert drone.stats.keepalive_ticks > ticks
        last = [c for _, c in peer.commands() if isinstance(c, at.Pcmd)][-1]
        assert last.roll == pytest.approx(0.1)  # the bad set-point never replaced the good one


async def test_link_loss_and_restore_events(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        events = drone.link_events()
        await asyncio.sleep(0.2)
        assert drone.link_up
        peer.navdata_paused = True
        paused_at = asyncio.get_running_loop().time()
        lost = await asyncio.wait_for(events.__anext__(), 3.0)
        assert isinstance(lost, LinkLost)
        assert 0.5 <= lost.silent_for_s < 0.7
        assert lost.at - paused_at < 0.75 and not drone.link_up
        peer.navdata_paused = False
        restored = await asyncio.wait_for(events.__anext__(), 3.0)
        assert isinstance(restored, LinkRestored) and restored.outage_s >= 0.5 and drone.link_up
        assert drone.stats.link_losses == 1
        await events.aclose()


async def _arrival_of_emergency_bit(peer: FakeDrone, since: float) -> float:
    while True:
        hits = [t for t, c in peer.commands() if t >= since and isinstance(c, at.Ref) and c.emergency]
        if hits:
            return min(hits)
        await asyncio.sleep(0.0005)


async def test_emergency_hits_the_wire_at_once_and_is_held_until_confirmed(driver_settings):
    # 200 ms keep-alive ticks: had emergency waited for a tick, its latency would be uniform in 0–200 ms,
    # so six samples all under 50 ms would happen by luck with probability 0.25**6 < 0.03 %
    slow = driver_settings.model_copy(update={"keepalive_hz": 5.0})
    async with FakeDrone() as peer, Drone(slow, host="127.0.0.1", ports=peer.ports) as drone:
        latencies = []
        for _ in range(3):
            await drone.takeoff()
            await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 2.0)
            called = time.perf_counter()
            await drone.emergency()
            latencies.append(await _arrival_of_emergency_bit(peer, called) - called)
            nav = await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 2.0)
            assert DroneState.FLYING not in nav.state and peer.state.emergency
            await asyncio.sleep(0.45)  # after confirmation the bit is dropped: no second toggle
            recent = [c for t, c in peer.commands() if isinstance(c, at.Ref) and t > time.perf_counter() - 0.25]
            assert recent and not any(c.emergency for c in recent)
            assert peer.state.emergency
            with pytest.raises(DriverError, match="emergency"):
                await drone.takeoff()
            called = time.perf_counter()
            await drone.reset_emergency()
            latencies.append(await _arrival_of_emergency_bit(peer, called) - called)
            await drone.wait_for(lambda nav: DroneState.EMERGENCY not in nav.state, 2.0)
        assert max(latencies) < 0.05, f"emergency bit reached the peer after {[round(x * 1000, 1) for x in latencies]} ms"


async def test_takeoff_and_land_are_sent_immediately(driver_settings):
    slow = driver_settings.model_copy(update={"keepalive_hz": 5.0})
    async with FakeDrone() as peer, Drone(slow, host="127.0.0.1", ports=peer.ports) as drone:
        called = time.perf_counter()
        await drone.takeoff()
        await asyncio.sleep(0.02)
        assert any(isinstance(c, at.Ref) and c.takeoff for t, c in peer.commands() if called <= t < called + 0.02)
        await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 2.0)
        await drone.land()
        await drone.wait_for(lambda nav: DroneState.FLYING not in nav.state, 2.0)


async def test_bad_packets_are_counted_and_the_stream_goes_on(driver_settings, fixtures_dir):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        stream = drone.navdata()
        await stream.__anext__()
        good = bytearray(peer.packet())
        flipped = bytearray(good)
        flipped[20] ^= 0x10
        for bad in (b"\x01\x02\x03", bytes(flipped), bytes(good[:-3]), b"\x00\x11\x22\x33" + bytes(40)):
            peer.send_raw_navdata(bytes(bad))
        peer.send_raw_navdata(encode_navdata(0, 1, []))  # valid but older than what the driver has seen
        await asyncio.sleep(0.2)
        dropped = drone.stats.navdata_dropped
        assert dropped.get("truncated", 0) >= 2 and dropped.get("header", 0) >= 1
        assert dropped.get("checksum", 0) >= 1
        assert dropped.get("stale", 0) >= 1
        received = [await asyncio.wait_for(stream.__anext__(), 1.0) for _ in range(3)]
        assert all(nav.demo is not None for nav in received)
        assert [n.sequence for n in received] == sorted(n.sequence for n in received)
        await stream.aclose()


async def test_read_config_over_the_control_channel(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        config = await drone.read_config()
        assert config == peer.config_dump
        assert any(isinstance(c, at.Ctrl) and c.mode == at.CTRL_MODE_GET_CONFIG for _, c in peer.commands())


async def test_video_frames_are_decoded_with_drone_numbers(driver_settings, fixtures_dir):
    video = (fixtures_dir / "pave.bin").read_bytes()
    async with FakeDrone(video_bytes=b"junk" + video, video_chunk=777) as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        frames = []
        async for frame in drone.video():
            frames.append(frame)
            if frame.frame_number == 17581:
                break
            await asyncio.sleep(0)
        assert frames[0].frame_number >= 17565 and frames[0].image.shape == (360, 640, 3)
        assert drone.stats.video_garbage_bytes >= 4 or drone.framer.stats.garbage_bytes >= 4
        assert drone.decoder.stats.skipped_before_key == 3


async def test_handshake_timeout_is_a_named_error(driver_settings):
    quick = driver_settings.model_copy(update={"handshake_timeout_s": 0.5})
    loop = asyncio.get_running_loop()
    silent, _ = await loop.create_datagram_endpoint(asyncio.DatagramProtocol, local_addr=("127.0.0.1", 0))
    port = silent.get_extra_info("sockname")[1]
    started = time.perf_counter()
    try:
        with pytest.raises(LinkError, match="127.0.0.1"):
            async with Drone(quick, host="127.0.0.1", ports=DriverPorts(at=port, navdata=port, video=port, control=port)):
                pass
    finally:
        silent.close()
    assert time.perf_counter() - started < 2.0


async def test_cancelling_the_owner_cleans_up(driver_settings):
    async with FakeDrone() as peer:
        inside = asyncio.Event()
        holder: dict[str, Drone] = {}

        async def owner():
            async with Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
                holder["drone"] = drone
                inside.set()
                async for _ in drone.navdata():
                    pass

        task = asyncio.create_task(owner())
        await asyncio.wait_for(inside.wait(), 5.0)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        drone = holder["drone"]
        assert drone._at.is_closing() and drone._nav.is_closing()
        assert all(t.done() for t in drone._tasks)
        sent = drone.stats.datagrams_sent
        await asyncio.sleep(0.2)
        assert drone.stats.datagrams_sent == sent  # nothing sends after exit


async def test_com_watchdog_flag_is_answered_with_comwdg(driver_settings):
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        # COMWDG alone feeds the watchdog until the first navdata tells the drone's state; then only on the flag
        settled = peer.first_navdata_at + 0.1
        assert not any(isinstance(c, at.Comwdg) for t, c in peer.commands() if t > settled)
        flagged_at = time.perf_counter()
        peer.state.com_watchdog = True
        await drone.wait_for(lambda nav: DroneState.COM_WATCHDOG in nav.state, 2.0)
        await drone.wait_for(lambda nav: DroneState.COM_WATCHDOG not in nav.state, 2.0)
        assert any(isinstance(c, at.Comwdg) for t, c in peer.commands() if t > flagged_at)


async def test_set_config_round_trip_and_timeout(driver_settings):
    quick = driver_settings.model_copy(update={"ack_timeout_s": 0.4})
    async with FakeDrone() as peer, Drone(quick, host="127.0.0.1", ports=peer.ports) as drone:
        await drone.set_config("control:altitude_max", "3000")
        assert peer.state.configs["control:altitude_max"] == "3000" and not peer.state.command_ack
        peer.navdata_paused = True  # no navdata: no ack can be seen
        with pytest.raises(LinkError, match="command-ack"):
            await drone.set_config("control:outdoor", "FALSE")


async def test_read_config_without_a_control_server_is_a_named_error(driver_settings):
    from drivers.ardrone2.errors import ConfigReadError

    async with FakeDrone() as peer:
        ports = peer.ports
        peer._control_server.close()
        await peer._control_server.wait_closed()
        async with Drone(driver_settings.model_copy(update={"control_timeout_s": 0.5}), host="127.0.0.1", ports=ports) as drone:
            with pytest.raises(ConfigReadError):
                await drone.read_config()


async def test_a_drone_object_connects_once(driver_settings):
    async with FakeDrone() as peer:
        drone = Drone(driver_settings, host="127.0.0.1", ports=peer.ports)
        async with drone:
            with pytest.raises(DriverError, match="connects once"):
                await drone.connect()
        with pytest.raises(DriverError, match="connects once"):
            await drone.connect()
        with pytest.raises(LinkError):
            await drone.emergency()  # closed: a named error, not a silent no-op
