"""The frame_num continuity check on the real captures, and on garbage."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.ardrone2.h264 import NAL_IDR, NAL_SLICE, NAL_SPS, FrameNumTracker, nal_units, parse_sps
from drivers.ardrone2.pave import PaveFramer


def test_real_sps_and_nal_structure(fixtures_dir):
    frames = PaveFramer().feed((fixtures_dir / "pave.bin").read_bytes())
    idr = frames[3]
    kinds = [unit[0] & 0x1F for unit in nal_units(idr.payload)]
    assert kinds == [NAL_SPS, 8, NAL_IDR]
    assert parse_sps(nal_units(idr.payload)[0]).log2_max_frame_num == 14
    assert [unit[0] & 0x1F for unit in nal_units(frames[4].payload)] == [NAL_SLICE]


def test_continuous_capture_has_no_gap(fixtures_dir):
    for name in ("pave.bin", "pave-68.bin"):
        tracker = FrameNumTracker()
        assert all(tracker.check(f.payload) for f in PaveFramer().feed((fixtures_dir / name).read_bytes()))


def test_a_lost_reference_picture_is_detected_exactly_once(fixtures_dir):
    frames = PaveFramer().feed((fixtures_dir / "pave.bin").read_bytes())
    kept = frames[:8] + frames[10:]  # drop 17570 and 17571
    tracker = FrameNumTracker()
    results = {f.header.frame_number: tracker.check(f.payload) for f in kept}
    assert [number for number, ok in results.items() if not ok] == [17572]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=200), max_size=10))
def test_garbage_never_raises(chunks):
    tracker = FrameNumTracker()
    for chunk in chunks:
        assert tracker.check(b"\x00\x00\x01" + chunk) in (True, False)
        assert tracker.check(b"\x00\x00\x01\x67" + chunk) in (True, False)  # fake SPS
        assert tracker.check(b"\x00\x00\x01\x41" + chunk) in (True, False)  # fake slice
