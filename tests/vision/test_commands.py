"""``helideck estimate``, ``bench vision`` and ``eval hover|step|rotate`` end to end (short versions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from tests.conftest import REPO


def helideck(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "daemon.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def images(tmp_path_factory, render):
    folder = tmp_path_factory.mktemp("frames")
    pad, _ = render(0.1, -0.05, 2.0, 3.0, -2.0, yaw_deg=-120.0, seed=21)
    empty, _ = render(4.0, 2.5, 2.0, seed=22)
    paths = [folder / "pad.png", folder / "empty.png"]
    cv2.imwrite(str(paths[0]), pad)
    cv2.imwrite(str(paths[1]), empty)
    return paths


def test_estimate_prints_one_object_per_image_in_order(images):
    done = helideck("estimate", "--attitude", "3,-2", "--json", *map(str, images))
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    assert [line["image"] for line in lines] == [str(p) for p in images]
    pad, empty = lines
    assert pad["detected"] is True and pad["method"] == "fused"
    assert abs(pad["x"] - 0.1) < 0.01 and abs(pad["y"] + 0.05) < 0.01 and abs(pad["z"] - 2.0) < 0.01
    assert abs(pad["yaw_deg"] + 120.0) < 1.0
    assert set(pad["methods"]) == {"ellipse", "arrow", "corners"}
    assert pad["methods"]["ellipse"]["yaw_deg"] is None
    assert empty["detected"] is False and empty["x"] is None and empty["method"] is None


def test_estimate_thesis_pipeline(images):
    done = helideck("estimate", "--pipeline", "thesis", "--camera", "sim", "--json", str(images[0]))
    assert done.returncode == 0, done.stderr
    line = json.loads(done.stdout)
    assert line["pipeline"] == "thesis" and line["detected"] is True
    assert abs(line["z"] - 2.0) < 0.1


@pytest.mark.parametrize(
    "args, words",
    [
        (["--attitude", "3"], "ROLL_DEG,PITCH_DEG"),
        (["--attitude", "a,b"], "two numbers"),
        (["--attitude", "90,0"], "within ±60°"),
        (["--camera", "nope"], "unknown camera profile"),
    ],
)
def test_estimate_bad_arguments_are_one_line_errors(images, args, words):
    done = helideck("estimate", *args, "--json", str(images[0]))
    assert done.returncode == 2
    assert done.stderr.startswith("helideck: error:") and words in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_estimate_missing_or_unreadable_image(tmp_path):
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    for path, words in ((tmp_path / "missing.png", "no such image"), (junk, "not an image")):
        done = helideck("estimate", "--json", str(path))
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr


def test_bench_vision_prints_both_pipelines():
    done = helideck("bench", "vision", "--frames", "3", "--repeat", "1", "--thesis-frames", "1", "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["frames"] == 3
    for name in ("default", "thesis"):
        assert result["ms_per_frame"][name]["median"] > 0 and result["ms_per_frame"][name]["p99"] >= result["ms_per_frame"][name]["median"]
    assert result["speedup"] == pytest.approx(result["ms_per_frame"]["thesis"]["median"] / result["ms_per_frame"]["default"]["median"])


def test_eval_hover_short(tmp_path):
    plots = tmp_path / "plots"
    md = tmp_path / "hover.md"
    done = helideck("eval", "hover", "--pipeline", "default", "--heights", "1,4", "--duration", "1", "--json", "--plots", str(plots), "--markdown", str(md))
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert set(result["tables"]) == {"1", "4"}
    out = result["tables"]["4"]["default"]["output"]
    assert out["z"]["availability"] == 1.0 and abs(out["z"]["mean"]) < 30.0
    assert set(out) == {"x", "y", "z", "yaw"} and set(out["x"]) == {"min", "max", "mean", "std", "availability"}
    assert set(result["acceptance"]["heights"]) == {"1", "4"}
    assert (plots / "hover-default-z.png").is_file()
    assert "| height (m) | pipeline | method |" in md.read_text()


def test_eval_hover_rejects_bad_heights():
    done = helideck("eval", "hover", "--heights", "0,abc", "--json")
    assert done.returncode == 2 and "--heights" in done.stderr


def test_eval_step_and_rotate_short(tmp_path):
    step = helideck("eval", "step", "--pipeline", "default", "--duration", "1.5", "--step-at", "0.5", "--to-height", "1.5", "--json")
    assert step.returncode == 0, step.stderr
    result = json.loads(step.stdout)
    assert result["z_m"][0]["truth"] == pytest.approx(1.0, abs=0.1)
    assert result["summary"]["default"]["output"]["z"]["availability"] > 0.9
    rotate = helideck("eval", "rotate", "--pipeline", "default", "--duration", "2", "--turn-deg", "40", "--json", "--plots", str(tmp_path))
    assert rotate.returncode == 0, rotate.stderr
    result = json.loads(rotate.stdout)
    assert result["turned_deg"] > 10.0
    assert result["summary"]["default"]["output"]["yaw"]["std"] < 2.0
    assert (tmp_path / "rotate-default.png").is_file()
