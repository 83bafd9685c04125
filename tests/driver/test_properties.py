"""Property tests: random, truncated and bit-flipped input at every parser.

No exception other than the named error may escape, and nothing corrupt may
come back as valid: the size and checksum checks must catch every flip.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.ardrone2 import at
from drivers.ardrone2.errors import NavdataError, PaveError
from drivers.ardrone2.navdata import (
    CtrlState,
    FluState,
    TimeOption,
    WifiOption,
    demo_from_flu,
    encode_navdata,
    parse_navdata,
)
from drivers.ardrone2.pave import PaveFramer, PaveHeader
from tests.conftest import FIXTURES

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
REAL_NAVDATA = (FIXTURES / "navdata.bin").read_bytes() if FIXTURES.is_dir() else b""
REAL_PAVE = (FIXTURES / "pave.bin").read_bytes() if FIXTURES.is_dir() else b""


def built_packet(sequence: int, roll: float, battery: int) -> bytes:
    demo = demo_from_flu(FluState(roll, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), CtrlState.FLYING, battery)
    return encode_navdata(0x0F, sequence, [demo, TimeOption(TimeOption.pack_time(12.5)), WifiOption(7)])


packets = st.one_of(
    st.just(REAL_NAVDATA),
    st.builds(built_packet, st.integers(0, 2**32 - 1), st.floats(-1, 1), st.integers(0, 100)),
)


@SETTINGS
@given(st.binary(max_size=3000))
def test_random_bytes_never_raise_anything_but_navdata_error(data):
    try:
        parse_navdata(data)
    except NavdataError:
        pass


@SETTINGS
@given(packets, st.data())
def test_every_single_bit_flip_is_rejected(packet, data):
    bit = data.draw(st.integers(0, len(packet) * 8 - 1))
    corrupt = bytearray(packet)
    corrupt[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(NavdataError):
        parse_navdata(bytes(corrupt))


@SETTINGS
@given(packets, st.data())
def test_every_truncation_and_extension_is_rejected(packet, data):
    cut = data.draw(st.integers(0, len(packet) - 1))
    with pytest.raises(NavdataError):
        parse_navdata(packet[:cut])
    with pytest.raises(NavdataError):
        parse_navdata(packet + data.draw(st.binary(min_size=1, max_size=16)))


@SETTINGS
@given(packets, st.data())
def test_burst_corruption_is_rejected(packet, data):
    start = data.draw(st.integers(0, len(packet) - 1))
    length = data.draw(st.integers(1, 4))
    corrupt = bytearray(packet)
    noise = data.draw(st.binary(min_size=length, max_size=length))
    corrupt[start:start + length] = noise
    if bytes(corrupt) == packet:
        return
    try:
        nav = parse_navdata(bytes(corrupt))
    except NavdataError:
        return
    # a multi-byte change can in principle keep the byte sum; then it must at least re-encode to what was received
    rebuilt = encode_navdata(nav.state, nav.sequence, nav.options.values(), nav.vision_flag, nav.header)
    assert rebuilt == bytes(corrupt)


@SETTINGS
@given(st.binary(max_size=2000))
def test_at_parser_never_raises(data):
    for command in at.parse_at_datagram(data):
        assert isinstance(command, (at.Ref, at.Pcmd, at.PcmdMag, at.Ftrim, at.Calib, at.Config, at.ConfigIds, at.Ctrl, at.Comwdg, at.BadAtCommand))


@SETTINGS
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=80), st.data())
def test_at_flips_never_yield_out_of_range_values(setpoints, data):
    encoder = at.AtEncoder()
    datagram = bytearray(b"".join(encoder.pcmd(*s) for s in setpoints)[: at.MAX_DATAGRAM])
    index = data.draw(st.integers(0, len(datagram) - 1))
    datagram[index] = data.draw(st.integers(0, 255))
    for command in at.parse_at_datagram(bytes(datagram)):
        if isinstance(command, at.Pcmd):
            assert all(-1.0 <= v <= 1.0 for v in (command.roll, command.pitch, command.gaz, command.yaw))
            assert command.sequence >= 1


# random bytes sprinkled with signatures, so the framer's header-parsing paths are exercised too
signature_soup = st.lists(st.one_of(st.binary(max_size=80), st.just(b"PaVE"), st.just(b"PaVE\x02\x04\x40\x00")), max_size=60).map(b"".join)


@SETTINGS
@given(st.one_of(st.binary(max_size=5000), signature_soup), st.integers(1, 4096))
def test_pave_framer_survives_random_bytes(data, chunk):
    framer = PaveFramer()
    for start in range(0, len(data), chunk):
        for frame in framer.feed(data[start:start + chunk]):
            assert len(frame.payload) == frame.header.payload_size
    assert framer.buffered <= max(len(data), 3)


@SETTINGS
@given(st.binary(min_size=64, max_size=128))
def test_pave_header_unpack_raises_only_pave_error(data):
    try:
        PaveHeader.unpack(b"PaVE" + data[4:])
    except PaveError:
        pass


garbage = st.binary(max_size=40).filter(lambda b: b"PaVE" not in b and not b.endswith((b"P", b"Pa", b"PaV")))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])
@given(st.lists(garbage, min_size=20, max_size=20), st.lists(st.integers(1, 9000), min_size=1, max_size=30))
def test_pave_resynchronises_after_garbage_and_any_chunking(junk, steps):
    frames = PaveFramer().feed(REAL_PAVE)
    stream = b"".join(noise + frame.pack() for noise, frame in zip(junk, frames))
    framer = PaveFramer()
    out = []
    position = index = 0
    while position < len(stream):
        step = steps[index % len(steps)]
        out += framer.feed(stream[position:position + step])
        position += step
        index += 1
    assert [f.header.frame_number for f in out] == [f.header.frame_number for f in frames]
    assert [f.payload for f in out] == [f.payload for f in frames]
    assert framer.stats.garbage_bytes == sum(map(len, junk))


@SETTINGS
@given(st.text(max_size=2000))
def test_config_parser_never_raises_and_keeps_only_key_value_lines(text):
    from drivers.ardrone2.control import parse_config

    for key, value in parse_config(text).items():
        assert ":" in key and " " not in key and "\n" not in value


@settings(max_examples=60, deadline=None)
@given(st.binary(min_size=1, max_size=3000), st.sampled_from([1, 2, 3]))
def test_h264_decoder_never_raises_on_garbage(payload, frame_type):
    from dataclasses import replace

    from drivers.ardrone2.pave import FrameType, PaveFrame
    from drivers.ardrone2.video import H264Decoder

    decoder = H264Decoder()
    header = PaveHeader(payload_size=len(payload) + 4, frame_number=0, timestamp_ms=0, frame_type=frame_type)
    pictures = []
    for number in range(3):
        pictures += decoder.decode(PaveFrame(replace(header, frame_number=number), b"\x00\x00\x00\x01" + payload))
    if frame_type != FrameType.IDR:
        assert decoder.stats.skipped_before_key == 3 and not pictures  # nothing before the first IDR
    for picture in pictures:
        assert picture.image.ndim == 3 and picture.image.shape[2] == 3
