"""``helideck inspect navdata|video`` and ``helideck bench driver`` through the real console script."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO


def helideck(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from daemon.cli import main; sys.exit(main())", *args],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )


def test_inspect_navdata_json(fixtures_dir):
    result = helideck("inspect", "navdata", str(fixtures_dir / "navdata.bin"), "--json")
    assert result.returncode == 0, result.stderr
    (line,) = result.stdout.splitlines()
    out = json.loads(line)
    assert out["sequence"] == 300711 and out["vision_flag"] == 1 and out["checksum_ok"] is True
    assert out["state"] == 1333788880
    assert "COMMAND_ACK" in out["state_flags"] and "COM_WATCHDOG" in out["state_flags"] and "FLYING" not in out["state_flags"]
    assert out["options"][0] == "demo" and len(out["options"]) == 28
    assert out["time_s"] == pytest.approx(362.979125)
    demo = out["demo"]
    assert demo["ctrl_state"] == "LANDED" and demo["fly_state"] == 0 and demo["battery_percent"] == 50
    assert (demo["theta_deg"], demo["phi_deg"], demo["psi_deg"]) == (2.974, 0.55, 1.933)
    assert demo["altitude_m"] == 0.0
    assert demo["vx_mps"] == pytest.approx(0.0585307739675045e-3) and demo["vy_mps"] == pytest.approx(-0.8817979097366333e-3)
    assert out["flu"]["pitch_deg"] == pytest.approx(-2.974) and out["flu"]["yaw_deg"] == pytest.approx(-1.933)
    assert out["raw_measures"] == {"accelerometers": [2040, 2036, 2528], "gyroscopes": [-23, 15, 0], "battery_mv": 11686}


def test_inspect_video_json_and_saved_frames(fixtures_dir, tmp_path):
    result = helideck("inspect", "video", str(fixtures_dir / "pave.bin"), "--json", "--save-frames", str(tmp_path / "frames"))
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    frames, summary = lines[:-1], lines[-1]
    assert summary["frames"] == 20 and summary["decoded"] == 17 and len(frames) == 20
    assert frames[0] == {
        "frame_number": 17368, "frame_type": "P", "header_size": 64, "payload_size": 2632,
        "display_width": 640, "display_height": 360, "timestamp_ms": 1792570814, "decoded": False,
    }
    assert [f["decoded"] for f in frames[:4]] == [False, False, False, True] and frames[3]["frame_type"] == "IDR"
    saved = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert len(saved) == 17 and "frame_17565.png" in saved


def test_inspect_video_68_byte_headers(fixtures_dir):
    result = helideck("inspect", "video", str(fixtures_dir / "pave-68.bin"), "--json")
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert result.returncode == 0 and lines[-1]["frames"] == 5 and lines[-1]["decoded"] == 5
    assert all(f["header_size"] == 68 for f in lines[:-1])


@pytest.mark.parametrize(
    "args, message",
    [
        (("inspect", "navdata", "{missing}"), "cannot read"),
        (("inspect", "navdata", "{pave}"), "not a valid navdata packet"),
        (("inspect", "navdata", "{flipped}"), "checksum mismatch"),
        (("inspect", "navdata", "{truncated}"), "not a valid navdata packet"),
        (("inspect", "video", "{navdata}"), "no complete PaVE frame"),
        (("inspect", "video", "{missing}"), "cannot read"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(fixtures_dir, tmp_path, args, message):
    raw = (fixtures_dir / "navdata.bin").read_bytes()
    flipped = bytearray(raw)
    flipped[100] ^= 0x04
    (tmp_path / "flipped.bin").write_bytes(bytes(flipped))
    (tmp_path / "truncated.bin").write_bytes(raw[:1000])
    paths = {
        "missing": str(tmp_path / "nope.bin"), "pave": str(fixtures_dir / "pave.bin"), "navdata": str(fixtures_dir / "navdata.bin"),
        "flipped": str(tmp_path / "flipped.bin"), "truncated": str(tmp_path / "truncated.bin"),
    }
    result = helideck(*(a.format(**paths) for a in args), "--json")
    assert result.returncode != 0
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("helideck: error: ") and message in lines[0]
    assert "Traceback" not in result.stderr


def test_bench_driver_prints_figures(fixtures_dir):
    result = helideck("bench", "driver", "--json", "--passes", "2", "--stream-repeats", "2", "--load", "0", "--keepalive-s", "1.5", "--fixtures", str(fixtures_dir))
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["pave_frames"] == 20 and out["pave_decoded"] == 17
    assert out["loop_stream_pictures"] > 17 and out["loop_stall_ms_p99_threaded"] >= 0 and "loaded_loop_stall_ms_p99_threaded" not in out
    # The keep-alive on the wire (the rate itself is the benchmark's to report, not this test's to judge).
    assert out["keepalive_hz"] > 0 and out["keepalive_gap_ms_max"] > 0 and "loaded_keepalive_hz" not in out
    assert out["video_ms_per_frame"] > 0 and out["navdata_full_parse_us"] > 0 and out["at_pcmd_encode_per_s"] > 0


def test_bench_driver_missing_fixtures_is_an_error(tmp_path):
    result = helideck("bench", "driver", "--json", "--fixtures", str(tmp_path))
    assert result.returncode == 2 and result.stderr.startswith("helideck: error: cannot read fixture")
