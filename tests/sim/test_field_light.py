"""Field light in the renderer and the scenarios: hard shadows, tone curve, colour casts, extra blur, coloured occluders."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.simulator.render import Lighting, Scene
from drivers.simulator.scenario import ScenarioError, parse_scenario
from estimation.frames import body_to_pad


@pytest.fixture(scope="module")
def scene(settings):
    return Scene.build(settings.pad)


def _view(scene, camera, **lighting):
    return scene.render(camera, np.array([0.0, 0.0, 2.0]), body_to_pad(0.0, 0.0, 0.0), lighting=Lighting(**lighting)).astype(float)


def test_a_hard_shadow_darkens_one_side_of_its_edge_only(scene, settings):
    camera = settings.camera("sim")
    # The shadow covers x < 0 of the pad frame (the image's lower half: the nose is at the top).
    shadow = ((0.0, -20.0), (0.0, 20.0), (-20.0, 20.0), (-20.0, -20.0))
    lit = _view(scene, camera, ambient=0.4)
    shaded = _view(scene, camera, ambient=0.4, shadows_l=(shadow,))
    ratio = shaded.sum(axis=2) / np.maximum(lit.sum(axis=2), 1.0)
    bottom, top = ratio[-60:, :], ratio[:60, :]
    assert np.allclose(top, 1.0, atol=0.02)
    assert abs(float(np.median(bottom)) - Lighting(ambient=0.4).shadow_factor) < 0.03


def test_tone_curve_and_colour_cast(scene, settings):
    camera = settings.camera("sim")
    plain = _view(scene, camera)
    washed = _view(scene, camera, exposure=1.6, gamma=0.6)
    assert washed.mean() > plain.mean() + 40 and (washed >= 254).mean() > (plain >= 254).mean()
    dark = _view(scene, camera, exposure=0.3, gamma=1.5)
    assert dark.mean() < 0.3 * plain.mean()
    cast = _view(scene, camera, tint_bgr=(1.3, 1.0, 0.7))
    assert cast[..., 0].mean() > plain[..., 0].mean() * 1.1 and cast[..., 2].mean() < plain[..., 2].mean() * 0.9


def test_scenario_keys_for_field_light_are_validated():
    base = {"name": "field"}
    ok = parse_scenario({**base, "lighting": {"gamma": 1.4, "tint_bgr": [1.2, 1.0, 0.8], "shadows": [[[0, 0], [1, 0], [1, 1]]]}, "camera": {"blur_px": [9.0, 0.0]}})
    assert ok.lighting.shadows[0][1] == (1.0, 0.0) and ok.camera.blur_px == (9.0, 0.0)
    with pytest.raises(ScenarioError, match="tint_bgr"):
        parse_scenario({**base, "lighting": {"tint_bgr": [1.0, 0.0, 1.0]}})
    with pytest.raises(ScenarioError, match="shadows"):
        parse_scenario({**base, "lighting": {"shadows": [[[0, 0], [1, 0]]]}})
    with pytest.raises(ScenarioError, match="gamma"):
        parse_scenario({**base, "lighting": {"gamma": 9.0}})


def test_extra_blur_reaches_the_frame(settings):
    from drivers.simulator.simulation import Simulation

    scenario = parse_scenario({"name": "blur", "start": {"flying": True, "position": [0.0, 0.0, 2.0]}, "camera": {"blur_px": [9.0, 0.0], "motion_blur": False}})
    sim = Simulation(settings, scenario, seed=1)
    sim.link.video_channel = 1
    assert sim.capture().effects.blur_px == (9.0, 0.0)
