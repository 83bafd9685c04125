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
from tests.driver.peer import FakeDrone, sent_by_the_call
from tests.metronome import Metronome

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


@pytest.fixture(scope="module")
def driver_settings():
    """The [driver] section of the repository's config.toml, validated by its own schema.

    Read on its own so these tests exercise the driver even while another
    layer's section of the shared file is mid-change.
    """
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"])


async def test_handshake_configures_the_drone(driver_settings):
    limits = driver_settings.drone_config  # as configured (config.toml), not the SDK's defaults
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        assert not peer.state.bootstrap and not peer.state.command_ack
        assert peer.state.configs == {
            "custom:session_id": driver_settings.session_id,
            "custom:profile_id": driver_settings.user_id,
            "custom:application_id": driver_settings.application_id,
            "general:navdata_demo": "TRUE",
            "video:video_channel": "1",
            "control:altitude_max": str(limits.altitude_max_mm),  # the factory 3000 mm would cap the planner's climbs
            "control:euler_angle_max": f"{math.radians(limits.euler_angle_max_deg):.6f}",  # radians on the wire
            "control:control_vz_max": f"{limits.control_vz_max_mm_s:.6f}",
            "control:control_yaw": f"{math.radians(limits.control_yaw_deg_s):.6f}",
        }
        commands = [c for _, c in peer.commands()]
        configs = [i for i, c in enumerate(commands) if isinstance(c, at.Config)]
        for index in configs:  # every CONFIG comes right after its CONFIG_IDS
            assert isinstance(commands[index - 1], at.ConfigIds)
            assert commands[index - 1].session == driver_settings.session_id
        # each CONFIG is acknowledged with CTRL=5 before the next key's CONFIG goes out (a CONFIG whose ack is
        # slow, as on a loaded machine, is resent every handshake_retry_s: repeats of one key need no CTRL=5)
        for first, second in zip(configs, configs[1:]):
            between = commands[first:second]
            if commands[first].key != commands[second].key:
                assert any(isinstance(c, at.Ctrl) and c.mode == at.CTRL_MODE_ACK for c in between), commands[second].key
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


async def test_keepalive_keeps_the_loops_pace_and_sequence_numbers_increase(driver_settings):
    # The absolute rate (>= 25 Hz at keepalive_hz = 30, idle and beside busy processes) is a benchmark:
    # `helideck bench driver` prints keepalive_hz_* and keepalive_gap_ms_max_*. A loaded machine delays every
    # timer in this loop alike, so here the keep-alive is held to the pace of plain timers in the same loop.
    period = 1.0 / driver_settings.keepalive_hz
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone, \
            Metronome(period) as pace, Metronome(0.005) as fine:
        drone.move(0.2, -0.3, 0.4, -0.5)
        # Datagrams from this number on were sent after the move. The peer's receive time cannot tell: one sent
        # before the move, as a hover, may be read after `start` when the loop is busy.
        moved_from = drone.stats.datagrams_sent
        start = time.perf_counter()
        for _ in range(50):  # keep renewing the set-point like a 10 Hz controller would
            await asyncio.sleep(0.1)
            drone.move(0.2, -0.3, 0.4, -0.5)
        end = time.perf_counter()
        moved_upto = drone.stats.datagrams_sent
        moved = await peer.datagrams(moved_from, moved_upto)
    refs = [t for t, c in peer.commands() if isinstance(c, at.Ref) and start <= t <= end]
    assert end - start >= 5.0
    # Absolute-time ticks never fall behind a naive sleep loop of the same period; each window edge may cut one tick.
    assert len(refs) >= pace.ticks_between(start, end) - 2, (len(refs), pace.ticks_between(start, end))
    for second in range(5):  # sustained: every one-second window, not just the average
        window = (start + second, start + second + 1)
        assert sum(1 for t in refs if window[0] <= t < window[1]) >= pace.ticks_between(*window) - 2, f"second {second}"
    # No pause beyond one period, plus what the loop itself stalled (it can hold up both the send and the
    # peer's read), plus 20 ms for timer granularity and the 5 ms metronome's own sampling.
    gaps = [b - a for a, b in zip(refs, refs[1:])]
    assert max(gaps) <= period + 2 * fine.stall_s + 0.02, f"keep-alive paused {max(gaps) * 1000:.0f} ms, the loop stalled {fine.stall_s * 1000:.0f} ms"
    sequences = [at.sequence_of(c) for _, c in peer.commands()]
    assert None not in sequences
    assert all(b > a for a, b in zip(sequences, sequences[1:])) and sequences[0] == 1
    pcmds = [c for c in moved if isinstance(c, at.Pcmd)]
    # A set-point renewed every 0.1 s never decays to hover, unless the loop itself stalled for the whole
    # command timeout: then hovering is the driver doing its job.
    assert pcmds and (all(not c.hover for c in pcmds) or fine.stall_s >= driver_settings.command_timeout_s - 0.1), fine.stall_s
    last = [c for c in pcmds if not c.hover][-1]
    flu = at.flu_from_pcmd(last.roll, last.pitch, last.gaz, last.yaw)
    assert flu == pytest.approx((0.2, -0.3, 0.4, -0.5))


async def _first(peer: FakeDrone, predicate, since_index: int, timeout_s: float) -> tuple[float, at.AtCommand]:
    """The first command the peer received from datagram ``since_index`` on that satisfies ``predicate`` (event-driven poll)."""
    deadline = time.perf_counter() + timeout_s
    while True:
        for received in peer.received[since_index:]:
            for command in received.commands:
                if predicate(command):
                    return received.at, command
        assert time.perf_counter() < deadline, f"no matching command within {timeout_s} s"
        await asyncio.sleep(0.005)


async def test_stale_setpoint_decays_to_hover(driver_settings):
    # 0.5 s is 15 keep-alive periods: the move goes out on one of them unless the loop stalls that whole time.
    timeout_s = 0.5
    fast = driver_settings.model_copy(update={"command_timeout_s": timeout_s})
    async with FakeDrone() as peer, Drone(fast, host="127.0.0.1", ports=peer.ports) as drone:
        mark = drone.stats.datagrams_sent  # the peer gets the driver's datagrams in order: later ones start here
        moved_at = time.perf_counter()  # before the move: perf_counter and the loop share the monotonic clock
        drone.move(0.5, 0.0, 0.0, 0.0)
        _, moving = await _first(peer, lambda c: isinstance(c, at.Pcmd), mark, 5.0)
        assert not moving.hover and moving.roll == pytest.approx(0.5)
        # The deadline is generous (the decay itself is checked against the clock below): 10 s for a 0.5 s timeout.
        hover_at, _ = await _first(peer, lambda c: isinstance(c, at.Pcmd) and c.hover, mark, 10.0)
        assert hover_at - moved_at >= timeout_s, "decayed to hover before the command timeout"
        after = len(peer.received)
        await _first(peer, lambda c: isinstance(c, at.Pcmd), after, 5.0)  # a further keep-alive
        later = [c for r in peer.received[after:] for c in r.commands if isinstance(c, at.Pcmd)]
        assert later and all(c.hover for c in later), "the stale set-point came back"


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
    timeout = driver_settings.link_loss_timeout_s
    check = min(timeout / 5.0, 0.05)  # the link monitor's polling period
    async with FakeDrone() as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone, Metronome(0.005) as fine:
        events = drone.link_events()
        assert drone.link_up  # the handshake needs navdata
        peer.navdata_paused = True
        paused_at = asyncio.get_running_loop().time()
        lost = await asyncio.wait_for(events.__anext__(), 3.0)
        assert isinstance(lost, LinkLost) and not drone.link_up
        # Never early; late by at most one polling period plus what the loop itself stalled (and 20 ms of
        # timer granularity). The last packet may be read up to one stall after the pause, hence 2 stalls there.
        assert timeout <= lost.silent_for_s <= timeout + check + fine.stall_s + 0.02, (lost.silent_for_s, fine.stall_s)
        assert lost.at - paused_at <= timeout + check + 2 * fine.stall_s + 0.02, (lost.at - paused_at, fine.stall_s)
        peer.navdata_paused = False
        restored = await asyncio.wait_for(events.__anext__(), 3.0)
        assert isinstance(restored, LinkRestored) and restored.outage_s >= 0.5 and drone.link_up
        assert drone.stats.link_losses == 1
        await events.aclose()


def _emergency_bits(commands: list[at.AtCommand]) -> list[bool]:
    return [c.emergency for c in commands if isinstance(c, at.Ref)]


async def test_emergency_hits_the_wire_at_once_and_is_held_until_confirmed(driver_settings):
    # 200 ms keep-alive ticks: an emergency left to the next tick would not be among what the call itself sent.
    # (The end-to-end latency, call to bit on the wire with vision saturated, is `helideck bench estop`.)
    slow = driver_settings.model_copy(update={"keepalive_hz": 5.0})
    async with FakeDrone() as peer, Drone(slow, host="127.0.0.1", ports=peer.ports) as drone:
        for _ in range(3):
            await drone.takeoff()
            await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
            assert True in _emergency_bits(await sent_by_the_call(drone, peer, drone.emergency))
            nav = await drone.wait_for(lambda nav: DroneState.EMERGENCY in nav.state, 5.0)
            assert DroneState.FLYING not in nav.state and peer.state.emergency
            # After confirmation the bit is dropped: the next two keep-alive ticks carry it low (no second toggle).
            confirmed = drone.stats.datagrams_sent
            later = _emergency_bits(await peer.datagrams(confirmed, confirmed + 2))
            assert later and True not in later, later
            assert peer.state.emergency
            with pytest.raises(DriverError, match="emergency"):
                await drone.takeoff()
            assert True in _emergency_bits(await sent_by_the_call(drone, peer, drone.reset_emergency))
            await drone.wait_for(lambda nav: DroneState.EMERGENCY not in nav.state, 5.0)


async def test_takeoff_and_land_are_sent_immediately(driver_settings):
    slow = driver_settings.model_copy(update={"keepalive_hz": 5.0})
    async with FakeDrone() as peer, Drone(slow, host="127.0.0.1", ports=peer.ports) as drone:
        assert any(isinstance(c, at.Ref) and c.takeoff for c in await sent_by_the_call(drone, peer, drone.takeoff))
        await drone.wait_for(lambda nav: DroneState.FLYING in nav.state, 5.0)
        assert any(isinstance(c, at.Ref) and not c.takeoff for c in await sent_by_the_call(drone, peer, drone.land))
        await drone.wait_for(lambda nav: DroneState.FLYING not in nav.state, 5.0)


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
        received = [await asyncio.wait_for(stream.__anext__(), 5.0) for _ in range(3)]  # 50 Hz: 5 s is only a deadline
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
    # The 0.5 s given here, not the configured handshake_timeout_s (5 s): 4.5 s of margin for a loaded machine.
    assert 0.5 <= time.perf_counter() - started < driver_settings.handshake_timeout_s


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
        # COMWDG alone feeds the watchdog until the first navdata tells the drone's state (the handshake needs it);
        # after the handshake only on the flag: none in the next five keep-alive ticks.
        settled = drone.stats.datagrams_sent
        assert not any(isinstance(c, at.Comwdg) for c in await peer.datagrams(settled, settled + 5))
        flagged = len(peer.received)
        peer.state.com_watchdog = True
        await drone.wait_for(lambda nav: DroneState.COM_WATCHDOG in nav.state, 5.0)
        await drone.wait_for(lambda nav: DroneState.COM_WATCHDOG not in nav.state, 5.0)
        assert any(isinstance(c, at.Comwdg) for r in peer.received[flagged:] for c in r.commands)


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
