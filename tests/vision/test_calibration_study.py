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


def test_every_light_condition_is_listed():
    assert len(calibration._conditions()) >= 6
