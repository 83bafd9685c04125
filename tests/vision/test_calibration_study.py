"""``helideck eval calibration``: its JSON shape, and no detection on sea, bare deck and deck markings."""

from __future__ import annotations

import argparse

from daemon.eval import calibration


def test_study_shape_and_no_detection_without_the_pad():
    args = argparse.Namespace(frames=4, negatives=100, conditions="noon,hard_shadow", seed=3, pipeline="default", config=None)
    result = calibration.run(args)
    assert set(result["conditions"]) == {"noon", "hard_shadow"}
    for c in result["conditions"].values():
        assert {"frames", "reported", "coverage_3sigma", "nees_per_dof", "p90_horizontal_m", "p90_height_rel", "wrong_yaw"} <= set(c)
        assert set(c["coverage_3sigma"]) == {"x", "y", "z", "yaw"}
        assert c["frames"] == 4 and 0 <= c["reported"] <= 4
    # The sea, the bare deck and its markings never become a detection, in any of the light conditions.
    assert result["negatives"] == {"frames": 100, "detections": 0, "by_kind": {"sea": 0, "deck": 0, "markings": 0}}
    assert "| noon |" in calibration.markdown(result)


def test_a_subset_of_conditions_draws_the_frames_the_full_study_does():
    """``--conditions X`` repeats X's figures of the full run (its frames were once keyed by X's place in the subset)."""
    common = dict(frames=3, negatives=0, seed=2, pipeline="default", config=None)
    alone = calibration.run(argparse.Namespace(conditions="hard_shadow", **common))["conditions"]["hard_shadow"]
    among = calibration.run(argparse.Namespace(conditions="noon,hard_shadow", **common))["conditions"]["hard_shadow"]
    assert alone == among


def test_every_light_condition_is_listed():
    assert len(calibration._conditions()) >= 6


def test_no_wrong_yaw_on_a_seed_the_pipeline_was_not_tuned_on():
    """Seed 6's ropes and feet (held out): a pad mostly out of view with a rope across it matched one leg end of
    the H to a yaw 74° off and reported it with σ 1°. One corner confirms no yaw: the H has eight leg ends alike."""
    args = argparse.Namespace(frames=64, negatives=0, conditions="rope_and_foot", seed=6, pipeline="default", config=None)
    result = calibration.run(args)["conditions"]["rope_and_foot"]
    assert result["reported"] > 40
    assert result["wrong_yaw"] == 0
