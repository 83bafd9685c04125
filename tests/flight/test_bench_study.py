"""`helideck bench study`: a run's time, billed stage by stage, adds up to the whole and counts every frame."""

from __future__ import annotations

import json

import pytest

from daemon.cli import main


@pytest.mark.timeout(180)
def test_the_stages_add_up_to_the_run_and_the_frames_to_the_simulated_time(capsys):
    assert main(["bench", "study", "--cells", "low-calm", "--seed", "5", "--max-time", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    (run,) = result["runs"]
    assert run["cell"] == "low-calm" and run["seed"] == 5
    assert result["simulated_s"] == pytest.approx(2.0, abs=0.01)  # the run was cut at --max-time
    assert result["frames"] == pytest.approx(30 * 2.0, abs=2)  # every camera frame of [sim.video] fps was rendered
    stages = result["stages"]
    assert {"physics", "navdata", "core", "render", "encode", "decode", "vision", "commands", "textures"} <= set(stages)
    total = sum(stage["cpu_ms_per_simulated_s"] for stage in stages.values())
    assert total == pytest.approx(result["cpu_ms_per_simulated_s"], rel=0.01)  # nothing left unbilled
    assert sum(stage["cpu_percent"] for stage in stages.values()) == pytest.approx(100.0, abs=0.5)
    for stage in ("render", "encode", "decode", "vision"):
        assert stages[stage]["cpu_ms_per_frame"] > 0


def test_an_unknown_cell_is_a_one_line_error(capsys):
    assert main(["bench", "study", "--cells", "no-such-cell"]) == 2
    assert capsys.readouterr().err.strip().startswith("helideck: error: --cells: 'no-such-cell' is not a cell")
