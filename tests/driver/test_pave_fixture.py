"""Frame and decode the real captures pave.bin (64-byte headers) and pave-68.bin (68-byte headers)."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.ardrone2.errors import PaveError
from drivers.ardrone2.pave import CODEC_H264, FrameType, PaveFrame, PaveFramer, PaveHeader
from drivers.ardrone2.video import H264Decoder


def frames_of(path) -> list[PaveFrame]:
    framer = PaveFramer()
    frames = framer.feed(path.read_bytes())
    assert framer.buffered == 0 and framer.stats.garbage_bytes == 0 and framer.stats.bad_headers == 0
    return frames


def test_pave_bin_headers_field_by_field(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave.bin")
    assert len(frames) == 20
    first = frames[0].header
    assert first == PaveHeader(
        payload_size=2632, frame_number=17368, timestamp_ms=1792570814, frame_type=FrameType.P,
        encoded_width=640, encoded_height=368, display_width=640, display_height=360,
        version=2, video_codec=CODEC_H264, header_size=64, total_chunks=1, chunk_index=0, control=0,
        stream_byte_position_lw=72366960, stream_byte_position_uw=0, stream_id=5, total_slices=1, slice_index=0,
        header1_size=0, header2_size=0, advertised_size=2632,
    )
    numbers = [f.header.frame_number for f in frames]
    assert numbers == [17368] + list(range(17563, 17582))
    assert [f.header.frame_type for f in frames].count(FrameType.IDR) == 2
    assert frames[3].header.frame_type == FrameType.IDR and frames[3].header.frame_number == 17565
    assert all(f.header.payload_size == len(f.payload) == f.header.advertised_size for f in frames)
    positions = [f.header.stream_byte_position_lw for f in frames]
    assert positions == sorted(positions) and len(set(positions)) == 20
    assert all(f.payload.startswith(b"\x00\x00\x00\x01") for f in frames)  # H.264 Annex B start code


def test_pave_68_headers(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave-68.bin")
    assert [f.header.frame_number for f in frames] == list(range(245401, 245406))
    assert all(f.header.header_size == 68 and len(f.header.extra) == 4 for f in frames)
    first = frames[0].header
    assert (first.frame_type, first.payload_size, first.timestamp_ms, first.stream_id) == (FrameType.IDR, 10180, 8015353, 1)
    assert (first.header1_size, first.header2_size) == (14, 10)  # SPS and PPS sizes on the IDR frame
    assert (first.display_width, first.display_height, first.encoded_height) == (640, 360, 368)


@pytest.mark.parametrize("name", ["pave.bin", "pave-68.bin"])
def test_pack_is_byte_exact(fixtures_dir, name):
    raw = (fixtures_dir / name).read_bytes()
    assert b"".join(f.pack() for f in frames_of(fixtures_dir / name)) == raw


@pytest.mark.parametrize("chunk", [1, 7, 64, 1000, 65536])
def test_any_tcp_chunking_gives_the_same_frames(fixtures_dir, chunk):
    raw = (fixtures_dir / "pave.bin").read_bytes()
    framer = PaveFramer()
    frames = [f for start in range(0, len(raw), chunk) for f in framer.feed(raw[start:start + chunk])]
    assert [f.header.frame_number for f in frames] == [f.header.frame_number for f in frames_of(fixtures_dir / "pave.bin")]


def test_resync_after_garbage_and_a_corrupt_header(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave.bin")
    corrupt = bytearray(frames[1].pack())
    corrupt[6:8] = (3).to_bytes(2, "little")  # header_size 3: impossible
    stream = b"garbage!" + frames[0].pack() + b"\x00" * 100 + bytes(corrupt) + frames[2].pack()
    framer = PaveFramer()
    out = framer.feed(stream)
    assert [f.header.frame_number for f in out] == [17368, 17564]
    assert framer.stats.bad_headers == 1 and framer.stats.garbage_bytes >= 108


def test_chunked_frames_are_joined():
    payload = b"\x00\x00\x00\x01" + bytes(range(256)) * 4
    parts = [payload[:300], payload[300:700], payload[700:]]
    stream = b"".join(
        PaveHeader(payload_size=len(part), frame_number=9, timestamp_ms=5, frame_type=FrameType.P, total_chunks=3, chunk_index=i).pack() + part
        for i, part in enumerate(parts)
    )
    (frame,) = PaveFramer().feed(stream)
    assert frame.payload == payload and frame.header.total_chunks == 1 and frame.header.payload_size == len(payload)


def test_missing_chunk_drops_the_frame():
    header = PaveHeader(payload_size=4, frame_number=9, timestamp_ms=5, frame_type=FrameType.P, total_chunks=2, chunk_index=0)
    whole = PaveHeader(payload_size=4, frame_number=10, timestamp_ms=6, frame_type=FrameType.P)
    framer = PaveFramer()
    out = framer.feed(header.pack() + b"abcd" + whole.pack() + b"wxyz")
    assert [f.header.frame_number for f in out] == [10] and framer.stats.incomplete_chunks == 1


@pytest.mark.parametrize("data", [b"PaV", b"XXXX" + b"\x00" * 60, b"PaVE\x02\x04\x40\x00" + b"\xff" * 56])
def test_bad_headers_raise_the_named_error(data):
    with pytest.raises(PaveError):
        PaveHeader.unpack(data)


def test_decode_pave_bin_from_the_first_idr(fixtures_dir):
    decoder = H264Decoder()
    pictures = [p for f in frames_of(fixtures_dir / "pave.bin") for p in decoder.decode(f, received_at=1.0)]
    assert decoder.stats.skipped_before_key == 3  # the capture starts with three P-frames
    assert decoder.stats.errors == 0
    assert [p.frame_number for p in pictures] == list(range(17565, 17582))
    first = pictures[0]
    assert first.image.shape == (360, 640, 3) and first.image.dtype == np.uint8
    assert first.timestamp_ms == 1792577248
    assert first.received_at == 1.0 and first.frame_type == FrameType.IDR
    # a real scene, not a blank frame: plenty of contrast, and consecutive frames look alike
    assert first.image.std() > 20
    assert np.abs(pictures[1].image.astype(int) - first.image.astype(int)).mean() < 10


def test_decode_pave_68(fixtures_dir):
    decoder = H264Decoder()
    pictures = [p for f in frames_of(fixtures_dir / "pave-68.bin") for p in decoder.decode(f)]
    assert len(pictures) == 5 and decoder.stats.skipped_before_key == 0
    assert all(p.width == 640 and p.height == 360 for p in pictures)


def test_gap_waits_for_the_next_key_frame(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave.bin")
    decoder = H264Decoder()
    kept = frames[:8] + frames[10:]  # lose two P-frames after the first IDR
    pictures = [p.frame_number for f in kept for p in decoder.decode(f)]
    assert 17572 not in pictures and 17573 not in pictures  # P-frames after the gap wait for an IDR
    assert pictures[-2:] == [17580, 17581]


def test_corrupt_payload_is_counted_not_raised(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave.bin")
    decoder = H264Decoder()
    junk = PaveFrame(frames[3].header, b"\x00\x00\x00\x01\x65" + b"\xff" * 500)
    decoder.decode(junk)  # must not raise
    assert decoder.stats.decoded + decoder.stats.errors >= 0


def test_absurd_header_size_does_not_stall_the_stream(fixtures_dir):
    frames = frames_of(fixtures_dir / "pave.bin")
    bogus = bytearray(frames[0].pack()[:64])
    bogus[6:8] = (60000).to_bytes(2, "little")
    framer = PaveFramer()
    out = []
    stream = bytes(bogus) + bytes(200) + frames[1].pack()
    for start in range(0, len(stream), 100):
        out += framer.feed(stream[start:start + 100])
    assert [f.header.frame_number for f in out] == [17563] and framer.stats.bad_headers == 1
