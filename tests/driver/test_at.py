"""AT commands: encoding against the SDK's documented values, parsing, batching, sign conventions."""

from __future__ import annotations

import math

import pytest

from drivers.ardrone2 import at
from drivers.ardrone2.errors import AtArgumentError


@pytest.mark.parametrize(
    "value, expected",
    [(-0.8, -1085485875), (0.05, 1028443341), (-0.05, -1119040307), (0.1, 1036831949), (-0.5, -1090519040), (0.0, 0), (1.0, 1065353216)],
)
def test_float_as_int32_matches_sdk_examples(value, expected):
    # -0.8 → -1085485875 is the Developer Guide's own example; the others are the well-known table values
    assert at.float_to_int32(value) == expected
    assert at.int32_to_float(expected) == pytest.approx(value, abs=1e-7)


def test_encoder_sequence_and_formats():
    encoder = at.AtEncoder()
    assert encoder.ref() == b"AT*REF=1,290717696\r"
    assert encoder.ref(takeoff=True) == b"AT*REF=2,290718208\r"
    assert encoder.ref(emergency=True) == b"AT*REF=3,290717952\r"
    assert encoder.pcmd(0, 0, 0, 0, hover=True) == b"AT*PCMD=4,0,0,0,0,0\r"
    assert encoder.pcmd(-0.8, 0.05, 0, 1.0) == b"AT*PCMD=5,1,-1085485875,1028443341,0,1065353216\r"
    assert encoder.ftrim() == b"AT*FTRIM=6\r"
    assert encoder.calib(0) == b"AT*CALIB=7,0\r"
    assert encoder.config("video:video_channel", "1") == b'AT*CONFIG=8,"video:video_channel","1"\r'
    assert encoder.config_ids("a1", "b2", "c3") == b'AT*CONFIG_IDS=9,"a1","b2","c3"\r'
    assert encoder.ctrl(5) == b"AT*CTRL=10,5,0\r"
    assert encoder.comwdg() == b"AT*COMWDG=11\r"
    assert encoder.pcmd_mag(0, 0, 0, 0, 0.5, 0.25).startswith(b"AT*PCMD_MAG=12,1,0,0,0,0,1056964608,1048576000\r")
    assert encoder.next_sequence == 13


def test_round_trip_through_the_drones_parser():
    encoder = at.AtEncoder(first_sequence=41)
    datagram = b"".join([
        encoder.ref(takeoff=True), encoder.pcmd(0.25, -0.5, 0.75, -1.0), encoder.pcmd_mag(0.1, 0.2, 0.3, 0.4, -0.5, 0.6),
        encoder.ftrim(), encoder.calib(1), encoder.config("general:navdata_demo", "TRUE"),
        encoder.config_ids("s", "u", "a"), encoder.ctrl(4, 0), encoder.comwdg(),
    ])
    commands = at.parse_at_datagram(datagram)
    assert [at.sequence_of(c) for c in commands] == list(range(41, 50))
    ref, pcmd, mag, ftrim, calib, config, ids, ctrl, comwdg = commands
    assert isinstance(ref, at.Ref) and ref.takeoff and not ref.emergency
    assert isinstance(pcmd, at.Pcmd) and not pcmd.hover and (pcmd.roll, pcmd.pitch, pcmd.gaz, pcmd.yaw) == (0.25, -0.5, 0.75, -1.0)
    assert isinstance(mag, at.PcmdMag) and mag.psi == pytest.approx(-0.5) and mag.psi_accuracy == pytest.approx(0.6)
    assert isinstance(ftrim, at.Ftrim) and isinstance(calib, at.Calib) and calib.device == 1
    assert config == at.Config(46, "general:navdata_demo", "TRUE")
    assert ids == at.ConfigIds(47, "s", "u", "a")
    assert ctrl == at.Ctrl(48, 4, 0) and comwdg == at.Comwdg(49)


@pytest.mark.parametrize(
    "text, reason",
    [
        (b"AT*REF=1\r", "takes 2 arguments"),
        (b"AT*PCMD=1,1,0,0,0,x\r", "malformed"),
        (b"AT*PCMD=1,1,2143289344,0,0,0\r", "outside [-1, 1]"),  # NaN bit pattern
        (b"AT*PCMD=1,1,1073741824,0,0,0\r", "outside [-1, 1]"),  # 2.0
        (b"AT*NOPE=1\r", "unknown command"),
        (b"AT*REF=0,290717696\r", "positive"),
        (b"AT*REF=1,290717696", "not terminated"),
        (b"\xff\xfe\r", "not ASCII"),
        (b"AT*CONFIG=1,key,\"v\"\r", "malformed"),
    ],
)
def test_bad_commands_are_reported_not_raised(text, reason):
    commands = at.parse_at_datagram(text)
    assert len(commands) == 1 and isinstance(commands[0], at.BadAtCommand)
    assert reason in commands[0].reason


def test_good_commands_survive_bad_neighbours():
    commands = at.parse_at_datagram(b"AT*REF=1,290717696\rjunk\rAT*COMWDG=2\r")
    assert isinstance(commands[0], at.Ref) and isinstance(commands[1], at.BadAtCommand) and commands[2] == at.Comwdg(2)


@pytest.mark.parametrize("bad", [1.01, -1.5, math.nan, math.inf, "0.1", None, True])
def test_out_of_range_pcmd_is_a_named_error(bad):
    with pytest.raises(AtArgumentError, match="pitch"):
        at.AtEncoder().pcmd(0.0, bad, 0.0, 0.0)


def test_config_strings_cannot_break_the_framing():
    with pytest.raises(AtArgumentError):
        at.AtEncoder().config('a"b', "1")
    with pytest.raises(AtArgumentError):
        at.AtEncoder().config("a", "1\rAT*REF=1,290718208")


def test_batching_packs_whole_commands_under_1024_bytes():
    encoder = at.AtEncoder()
    commands = [encoder.pcmd(0.1, 0.2, 0.3, 0.4) for _ in range(100)]
    datagrams = at.batch(commands)
    assert all(len(d) <= at.MAX_DATAGRAM for d in datagrams)
    assert b"".join(datagrams) == b"".join(commands)
    # greedy and whole: no datagram could have taken the next command too
    position = 0
    for datagram in datagrams[:-1]:
        count = len(at.parse_at_datagram(datagram))
        position += count
        assert len(datagram) + len(commands[position]) > at.MAX_DATAGRAM
    parsed = [c for d in datagrams for c in at.parse_at_datagram(d)]
    assert [at.sequence_of(c) for c in parsed] == list(range(1, 101))


def test_pcmd_signs_follow_the_sdk_documentation():
    # SDK Developer Guide, AT*PCMD: roll  > 0 tilts right; pitch < 0 lowers the nose (flies forward);
    # gaz > 0 climbs; yaw > 0 spins clockwise (right) seen from above.
    # helideck FLU: +roll moves right, +pitch forward, +gaz up, +yaw counter-clockwise.
    assert at.pcmd_from_flu(0.3, 0, 0, 0) == (0.3, 0, 0, 0)  # move right: SDK roll positive
    assert at.pcmd_from_flu(0, 0.3, 0, 0)[1] == -0.3  # forward: SDK pitch negative
    assert at.pcmd_from_flu(0, 0, 0.3, 0)[2] == 0.3  # climb
    assert at.pcmd_from_flu(0, 0, 0, 0.3)[3] == -0.3  # counter-clockwise: SDK yaw negative
    sample = (0.1, -0.2, 0.3, -0.4)
    assert at.flu_from_pcmd(*at.pcmd_from_flu(*sample)) == sample
