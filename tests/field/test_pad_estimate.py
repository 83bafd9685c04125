"""The printed pad works: the generated PNG, photographed by the simulated camera, gives back the pose.

The PNG written by `helideck pad` is laid on the deck plane as a texture at
the scale its pHYs chunk records (as a correctly printed sheet would lie),
cut out along the disc's edge as the sheet instructs (and as the thesis did
with its sticker), rendered through the sim camera from known poses, and the
``helideck estimate`` must recover those poses: proof that print and estimator
share one geometry.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from daemon.cli import main
from daemon.field.png import png_px_per_mm
from daemon.settings import load_settings
from drivers.simulator.render import MipTexture, PlanePose, camera_pose, render_textured_plane
from estimation.frames import body_to_pad
from estimation.pad_drawing import draw_pad
from tests.conftest import REPO

POSES = (((0.0, 0.0, 1.0), 0.0), ((0.12, -0.08, 1.6), 0.7), ((-0.2, 0.15, 2.2), -2.0), ((0.05, 0.3, 3.0), 2.8))


@pytest.fixture(scope="module")
def printed(tmp_path_factory):
    out = tmp_path_factory.mktemp("print") / "pad.png"
    assert main(["pad", "--out", str(out), "--px-per-mm", "2"]) == 0
    return out


DECK_BGR = (98, 96, 92)


def photograph(sheet: MipTexture, cut: MipTexture, camera, position, yaw) -> np.ndarray:
    """The deck with the cut-out print lying on it, as the bottom camera sees it."""
    r_lc, centre = camera_pose(camera, np.array(position), body_to_pad(0.0, 0.0, yaw))
    level = sheet.level_for(position[2] / camera.fx)
    plane = PlanePose.horizontal(0.0)
    paper = np.zeros((camera.height, camera.width, 3), np.uint8)
    alpha = np.zeros_like(paper)
    render_textured_plane(paper, sheet.levels[level], sheet.texel_to_plane(level), plane, camera, r_lc, centre)
    render_textured_plane(alpha, cut.levels[level], cut.texel_to_plane(level), plane, camera, r_lc, centre)
    a = alpha.astype(np.float32) / 255.0
    # ``sheet`` is premultiplied by the cut's coverage, so averaging it into coarse mip levels never
    # lets the trimmed-off white paper bleed into the disc's edge.
    image = (1.0 - a) * np.array(DECK_BGR, np.float32) + paper.astype(np.float32)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def cut_out_mask(shape, layout, px_per_mm: float) -> np.ndarray:
    """Coverage of the sheet that remains after cutting along the disc's edge (anti-aliased, 3 channels)."""
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    r_mm = np.hypot((cols + 0.5) / px_per_mm - layout.centre[0], (rows + 0.5) / px_per_mm - layout.centre[1])
    coverage = np.clip((layout.disc.radius - r_mm) * px_per_mm + 0.5, 0.0, 1.0)
    return np.dstack([np.round(coverage * 255).astype(np.uint8)] * 3)


def test_estimate_on_the_printed_png_recovers_the_pose(printed, tmp_path, capsys):
    settings = load_settings(REPO / "config.toml")
    camera = settings.camera("sim")
    data = printed.read_bytes()
    px_per_mm = png_px_per_mm(data)
    sheet = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    layout = draw_pad(settings.pad)  # where the pad's centre lies on the sheet (the sheet's own layout)
    texel = 1.0 / (px_per_mm * 1000.0)  # metres per PNG pixel at true scale
    # Texel (col, row) centre → pad plane: x up the sheet, y to its left (the print's top view).
    first = (layout.centre[1] / 1000.0 - 0.5 * texel, layout.centre[0] / 1000.0 - 0.5 * texel)
    coverage = cut_out_mask(sheet.shape, layout, px_per_mm)
    premultiplied = np.round(sheet.astype(np.float32) * (coverage.astype(np.float32) / 255.0)).astype(np.uint8)
    texture = MipTexture.build(premultiplied, texel, first, column_axis=(0.0, -1.0), row_axis=(-1.0, 0.0))
    cut = MipTexture.build(coverage, texel, first, column_axis=(0.0, -1.0), row_axis=(-1.0, 0.0))
    paths = []
    for i, (position, yaw) in enumerate(POSES):
        path = tmp_path / f"photo-{i}.png"
        cv2.imwrite(str(path), photograph(texture, cut, camera, position, yaw))
        paths.append(path)
    assert main(["estimate", "--pipeline", "default", "--camera", "sim", "--profile", "sim", "--json", *map(str, paths)]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    assert [line["image"] for line in lines] == [str(p) for p in paths]
    for line, (position, yaw) in zip(lines, POSES):
        assert line["detected"], line
        error = np.linalg.norm(np.array([line["x"], line["y"], line["z"]]) - np.array(position))
        print(f"pose {position} yaw {math.degrees(yaw):.0f}°: position error {1000 * error:.1f} mm "
              f"(z {1000 * (line['z'] - position[2]):+.1f} mm), yaw {line['yaw_deg']}°")
        assert error < 0.003 * position[2] + 0.003  # a few mm: print and estimator share one geometry
        assert line["yaw_deg"] is not None and abs(math.remainder(math.radians(line["yaw_deg"]) - yaw, 2 * math.pi)) < math.radians(1.0)
