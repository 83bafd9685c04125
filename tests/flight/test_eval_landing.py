"""`helideck eval landing`: one seeded run in the lock-step simulator lands on the pad."""

from __future__ import annotations

import json

import pytest

from daemon.cli import main


@pytest.mark.timeout(240)
def test_one_run_lands_on_the_pad(capsys):
    assert main(["eval", "landing", "--runs", "1", "--seed", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    run = result["runs"][0]
    assert result["start"] == {"position": [1.0, 2.0, 3.5], "yaw_deg": -90.0}
    assert run["landed"] and run["on_pad"] and run["surface"] == "deck"
    assert run["touchdown_error_m"] < 0.15
    phases = [tr["to"] for tr in run["transitions"] if tr["kind"] == "planner"]
    assert "DESCEND" in phases and "FINAL" in phases
    assert any("commit" in tr["reason"] for tr in run["transitions"])
    assert run["vision_fixes"] > 0.5 * run["vision_frames"]
    summary = result["summary"]
    assert summary["runs"] == 1 and summary["on_pad"] == 1
    assert summary["median_error_m"] == pytest.approx(run["touchdown_error_m"])


def test_bad_arguments_are_one_line_errors(capsys):
    assert main(["eval", "landing", "--runs", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "helideck: error: --runs must be at least 1"
