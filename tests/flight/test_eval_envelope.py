"""`helideck eval envelope`: the same seeds give the same runs in local processes, on a Dask cluster and replayed alone.

The cheapest cell (a low start over a calm sea lands in ~10 s simulated)
with two runs keeps this to a few landings; the full study is a command.
"""

from __future__ import annotations

import json
import socket

import pytest

from daemon.cli import main

CELL = "low-calm"


def _study(capsys, *arguments: str) -> dict:
    assert main(["eval", "envelope", "--cells", CELL, "--json", *arguments]) == 0
    captured = capsys.readouterr()
    return {"result": json.loads(captured.out), "stderr": captured.err}


def _runs(result: dict) -> list[dict]:
    """Everything a run reports but its wall time, which is the machine's, not the run's."""
    return [{k: v for k, v in run.items() if k != "wall_s"} for cell in result["cells"] for run in cell["run_results"]]


@pytest.mark.timeout(600)
def test_local_processes_a_dask_cluster_and_a_replay_give_the_same_runs(capsys, tmp_path):
    distributed = pytest.importorskip("distributed")
    plots = tmp_path / "plots"
    local = _study(capsys, "--runs-per-cell", "2", "--seed", "5", "--jobs", "2", "--plots", str(plots))
    result = local["result"]
    assert f"{CELL}: " in local["stderr"] and "2 runs on 2 local processes" in local["stderr"]  # per-cell progress on stderr
    cell = result["cells"][0]
    assert cell["name"] == CELL and cell["runs"] == 2 and not cell["outside_envelope"]
    assert [r["seed"] for r in cell["run_results"]] == [5, 6]
    assert cell["run_results"][0]["parameters"] != cell["run_results"][1]["parameters"]  # each seed draws its own run
    for key in ("on_pad", "on_pad_percent", "median_error_m", "p95_error_m", "max_error_m", "left_ship", "failures"):
        assert key in cell
    assert set(result["summary"]) >= {"on_pad_percent", "median_error_m", "left_ship", "hovered_until_battery_empty"}
    assert all(r["landed"] for r in cell["run_results"])
    assert (plots / "envelope-heatmap.png").stat().st_size > 10_000

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, scheduler_port=0) as cluster:
        remote = _study(capsys, "--runs-per-cell", "2", "--seed", "5", "--scheduler", cluster.scheduler_address)
    assert "on the Dask cluster at tcp://" in remote["stderr"]
    assert _runs(remote["result"]) == _runs(result)

    replay = _study(capsys, "--seed", "6")  # --cells NAME --seed S alone: that one run
    assert _runs(replay["result"]) == _runs(result)[1:]


@pytest.mark.timeout(120)
def test_a_run_that_never_lands_ends_as_a_failure_with_its_last_transitions(capsys):
    result = _study(capsys, "--seed", "5", "--max-time", "3")["result"]
    cell = result["cells"][0]
    assert cell["runs"] == 1 and cell["on_pad"] == 0 and cell["on_pad_percent"] == 0.0
    (failure,) = cell["failures"]
    assert failure["seed"] == 5 and failure["outcome"].startswith("never landed")
    assert failure["last_transitions"] and failure["replay"] == f"helideck eval envelope --cells {CELL} --seed 5"
    assert result["summary"]["hovered_until_battery_empty"] == 1 and cell["never_landed"] == 1


@pytest.mark.timeout(120)
def test_a_run_whose_code_raises_is_a_failure_naming_the_error_and_the_study_goes_on(capsys, monkeypatch):
    from daemon.eval import envelope

    def broken(*args, **kwargs):
        raise ValueError("math domain error")

    monkeypatch.setattr(envelope, "run_once", broken)
    result = _study(capsys, "--runs-per-cell", "2", "--seed", "5")["result"]
    cell = result["cells"][0]
    assert cell["runs"] == 2 and cell["on_pad"] == 0 and cell["crashed"] == 2 and result["summary"]["crashed"] == 2
    assert all(f["outcome"].startswith("crashed: ValueError: math domain error at test_eval_envelope.py:") for f in cell["failures"])


@pytest.mark.timeout(300)
def test_rough_sea_seed_2_lands_where_the_heave_update_once_drove_w2_negative(capsys):
    # The EKF's update stepped the heave's w2 below zero and the next prediction's sqrt raised (run crashed).
    result = json.loads(_json_of(capsys, ["eval", "envelope", "--cells", "thesis-rough-sea", "--seed", "2", "--json"]))
    (run,) = result["cells"][0]["run_results"]
    assert not run["crashed"] and run["landed"], run["outcome"]


def _json_of(capsys, argv: list[str]) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_outside_cells_are_listed_with_their_reason_and_not_run_unless_asked(capsys):
    # The tilt pinned, so which cells are outside does not move with config.toml: at 25° strong wind on a ship underway.
    pinned = ["--set", "driver.drone_config.euler_angle_max_deg=25"]
    assert main(["eval", "envelope", "--cells", "thesis-rough-*,hidden-strong-underway", "--runs-per-cell", "1", "--json", "--max-time", "0.5", *pinned]) == 0
    result = json.loads(capsys.readouterr().out)
    names = {c["name"]: c for c in result["cells"]}
    named = names["hidden-strong-underway"]  # named exactly: run (here for half a simulated second), reported apart
    matched = names["thesis-rough-storm"]  # matched by a pattern only: listed, not run
    assert named["outside_envelope"] and named["runs"] == 1 and "top airspeed 9.1 m/s at 25.0° tilt" in named["outside_reasons"][0]
    assert matched["outside_envelope"] and matched["runs"] == 0 and matched["outside_reasons"]
    assert not names["thesis-rough-sea"]["outside_envelope"] and names["thesis-rough-sea"]["runs"] == 1
    assert result["summary"]["runs"] == 1 and result["outside_summary"]["runs"] == 1


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--runs-per-cell", "0"], "--runs-per-cell must be at least 1"),
        (["--cells", "no-such-cell"], "--cells: 'no-such-cell' matches no cell"),
        (["--jobs", "0"], "--jobs must be at least 1"),
    ],
)
def test_bad_arguments_are_one_line_errors(capsys, arguments, message):
    assert main(["eval", "envelope", *arguments]) == 2
    assert capsys.readouterr().err.strip().startswith(f"helideck: error: {message}")


def test_an_unreachable_scheduler_is_one_line_error(capsys):
    dask = pytest.importorskip("dask")
    with socket.socket() as probe:  # a free port with nobody listening on it
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["eval", "envelope", "--cells", CELL, "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"helideck: error: cannot reach the Dask scheduler at tcp://127.0.0.1:{port}")


def _ended(on_pad: bool, surface: str | None, end_surface: str, start: float, furthest: float, end: float):
    from daemon.eval.landing import RunResult

    result = RunResult(7, 0.0, surface is not None, on_pad, end if surface else None, 30.0 if surface else None, surface, None, "LANDED" if surface else "FALLBACK")
    result.start_offset_m, result.max_offset_m, result.end_offset_m, result.end_surface = start, furthest, end, end_surface
    return result


@pytest.mark.parametrize(
    ("run", "left", "strayed"),
    [
        (_ended(True, "deck", "deck", 1.0, 4.5, 0.05), None, True),  # swung out in a gust, landed on the pad: strayed, not lost
        (_ended(False, None, "deck", 1.0, 4.5, 4.5), "ended 4.5 m from the pad", True),  # time up hovering 4.5 m out
        (_ended(False, "sea", "sea", 1.0, 2.0, 2.0), "ended in the sea", False),
        (_ended(False, None, "sea", 1.0, 2.0, 2.0), "ended off the deck", False),
        (_ended(True, "deck", "deck", 1.0, 3.9, 0.02), None, False),  # within the 3 m margin all along
    ],
)
def test_left_ship_is_where_a_run_ended_and_strayed_where_it_went(run, left, strayed):
    from daemon.eval.envelope import score
    from tests.conftest import shipped_settings

    line = score(run, "cell", {}, shipped_settings())
    assert (line["left_ship"] is None) == (left is None) and (left is None or line["left_ship"].startswith(left))
    assert line["strayed"] is strayed
