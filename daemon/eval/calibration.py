"""Calibration: is the vision's stated σ honest? Single frames under field light, errors against their σ.

Every frame is a fresh render at a random pose (heights 0.3–10 m log-uniform, tilts to ±12°, the pad
anywhere in the picture, so partial views too), with sensor noise, JPEG compression and the navdata
tilt's own error (bias and noise as the simulator's sensors have them), under one light condition
(:data:`CONDITIONS`). A fresh pipeline sees each frame: nothing is tracked, so every answer is what one
frame shows. Reported fixes are scored by kind: a full pose on (x, y, z, yaw); an ambiguous one on the
hypothesis the true yaw supports (as the filter would pick with a yaw of its own); a relative one on the
pad's position relative to the body. Frames of sea, bare deck and deck markings must give nothing.

The study is run on one seed and judged on another: ``--seed`` picks the frames.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from daemon.settings import load_settings
from estimation.frames import body_to_pad, wrap_angle

HEIGHT_RANGE_M = (0.3, 10.0)
TILT_MAX_DEG = 12.0
BAND_M = (0.8, 6.0)  # the acceptance's heights: availability and accuracy over frames with the whole disc in view
WRONG_YAW_DEG = 10.0


@dataclass(frozen=True)
class Conditions:
    """What one frame is rendered under (see ``drivers.simulator.render``)."""

    lighting: object
    effects: object
    occluders: tuple = ()
    jpeg_quality: int = 85


def _base(rng: np.random.Generator, **lighting) -> dict:
    return dict(sun_elevation_rad=math.radians(rng.uniform(40.0, 80.0)), sun_azimuth_rad=rng.uniform(-math.pi, math.pi), ambient=0.55, **lighting)


def _shadow_edge(rng: np.random.Generator, pad_radius: float) -> tuple[tuple[float, float], ...]:
    """A straight hard shadow edge somewhere across the pad (a mast's or a railing's), the shadow on one side."""
    angle = rng.uniform(-math.pi, math.pi)
    offset = rng.uniform(-0.7, 0.7) * pad_radius
    n = np.array([math.cos(angle), math.sin(angle)])
    t = np.array([-n[1], n[0]])
    near, far, half = offset, offset + 30.0, 30.0
    corners = [near * n + half * t, far * n + half * t, far * n - half * t, near * n - half * t]
    return tuple((float(c[0]), float(c[1])) for c in corners)


def _rope(rng: np.random.Generator, pad_radius: float) -> tuple[tuple[float, float], ...]:
    """A 15 mm rope lying straight across the pad."""
    angle = rng.uniform(-math.pi, math.pi)
    offset = rng.uniform(-0.8, 0.8) * pad_radius
    n = np.array([math.cos(angle), math.sin(angle)])
    t = np.array([-n[1], n[0]])
    w, half = 0.0075, 3.0
    corners = [(offset - w) * n + half * t, (offset + w) * n + half * t, (offset + w) * n - half * t, (offset - w) * n - half * t]
    return tuple((float(c[0]), float(c[1])) for c in corners)


def _foot(rng: np.random.Generator, pad_radius: float) -> tuple[tuple[float, float], ...]:
    """A boot (0.11 × 0.30 m) standing on the pad's edge."""
    angle = rng.uniform(-math.pi, math.pi)
    centre = np.array([math.cos(angle), math.sin(angle)]) * pad_radius * rng.uniform(0.85, 1.1)
    heading = rng.uniform(-math.pi, math.pi)
    u, v = np.array([math.cos(heading), math.sin(heading)]), np.array([-math.sin(heading), math.cos(heading)])
    outline = [(0.15, 0.0), (0.12, 0.05), (-0.1, 0.055), (-0.15, 0.03), (-0.15, -0.03), (-0.1, -0.055), (0.12, -0.05)]
    return tuple((float(p[0]), float(p[1])) for p in (centre + a * u + b * v for a, b in outline))


def _conditions() -> dict[str, Callable[[np.random.Generator, float], Conditions]]:
    from drivers.simulator.render import CameraEffects, Lighting, Occluder

    def effects(rng, sigma=(1.0, 3.0), blur=0.0):
        angle = rng.uniform(-math.pi, math.pi)
        return CameraEffects(noise_sigma=float(rng.uniform(*sigma)), blur_px=(blur * math.cos(angle), blur * math.sin(angle)))

    def jpeg(rng):
        return int(rng.integers(60, 95))

    return {
        "noon": lambda rng, r: Conditions(Lighting(**_base(rng)), effects(rng), (), jpeg(rng)),
        "overexposed_glare": lambda rng, r: Conditions(
            Lighting(**{**_base(rng, exposure=float(rng.uniform(1.3, 1.8)), gamma=float(rng.uniform(0.55, 0.8)), glare=float(rng.uniform(80, 180)), glare_radius_px=float(rng.uniform(40, 120))), "sun_elevation_rad": math.radians(rng.uniform(78.0, 90.0))}),
            effects(rng), (), jpeg(rng)),
        "hard_shadow": lambda rng, r: Conditions(
            Lighting(**{**_base(rng), "ambient": float(rng.uniform(0.3, 0.45)), "shadows_l": (_shadow_edge(rng, r),)}), effects(rng), (), jpeg(rng)),
        "dusk_dim": lambda rng, r: Conditions(Lighting(**_base(rng, exposure=float(rng.uniform(0.35, 0.5)))), effects(rng, (2.0, 4.0)), (), jpeg(rng)),
        "dusk_dark": lambda rng, r: Conditions(
            Lighting(**_base(rng, exposure=float(rng.uniform(0.2, 0.3)), gamma=float(rng.uniform(1.3, 1.7)))), effects(rng, (2.5, 5.0)), (), jpeg(rng)),
        "colour_cast": lambda rng, r: Conditions(
            Lighting(**_base(rng, tint_bgr=tuple(float(g) for g in rng.uniform(0.7, 1.35, 3)))), effects(rng), (), jpeg(rng)),
        "motion_blur": lambda rng, r: Conditions(Lighting(**_base(rng)), effects(rng, blur=float(rng.uniform(3.0, 9.0))), (), jpeg(rng)),
        "rope_and_foot": lambda rng, r: Conditions(
            Lighting(**_base(rng)), effects(rng), (Occluder(_rope(rng, r), (40, 120, 170)), Occluder(_foot(rng, r), (25, 25, 30))) if rng.random() < 0.5 else (Occluder(_rope(rng, r), (200, 200, 190)),), jpeg(rng)),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=150, help="frames per light condition")
    parser.add_argument("--negatives", type=int, default=100, help="frames of sea, bare deck and deck markings (no pad)")
    parser.add_argument("--conditions", default=None, help="comma-separated subset of the light conditions (default: all)")
    parser.add_argument("--seed", type=int, default=2, help="which frames: the pipeline was tuned on seed 1, report on others")
    parser.add_argument("--pipeline", default="default", choices=("default", "thesis"))


def run(args: argparse.Namespace) -> dict:
    from drivers.simulator.render import Scene

    settings = load_settings(getattr(args, "config", None))
    cv2.setNumThreads(1)
    camera = settings.camera(settings.vision.camera)
    scene = Scene.build(settings.pad)
    conditions = _conditions()
    names = list(conditions) if not args.conditions else [n.strip() for n in args.conditions.split(",")]
    unknown = [n for n in names if n not in conditions]
    if unknown:
        from daemon.errors import CommandError

        raise CommandError(f"unknown light condition(s) {', '.join(unknown)}; known: {', '.join(conditions)}")
    sensors = settings.sim.sensors
    out: dict = {"conditions": {}, "seed": args.seed, "pipeline": args.pipeline, "frames_per_condition": args.frames}
    for name in names:
        rng = np.random.default_rng([args.seed, list(conditions).index(name)])  # a subset draws the full run's frames
        scores = _Scores()
        for _ in range(args.frames):
            frame = _frame(rng, scene, camera, settings, conditions[name], sensors)
            pipeline = _pipeline(settings, camera, args.pipeline)
            result = pipeline.process(frame.image, frame.attitude, 0.0)
            scores.add(frame, result.estimate)
        out["conditions"][name] = scores.summary()
    out["negatives"] = _negatives(args, settings, scene, camera, conditions, sensors)
    return out


@dataclass(frozen=True)
class _Frame:
    image: np.ndarray
    attitude: tuple[float, float]
    truth: np.ndarray  # body x, y, z, yaw in the pad frame
    disc_in_view: bool


def _pipeline(settings, camera, name: str):  # noqa: ANN001
    from estimation.pipeline import build_pipeline

    return build_pipeline(name, settings.vision, settings.pad, camera)


def _frame(rng, scene, camera, settings, condition, sensors) -> _Frame:  # noqa: ANN001
    """One random pose with the pad somewhere in the picture (its centre up to 10 % outside), rendered and JPEG'd."""
    from estimation.pose import project_pad_points

    z = float(math.exp(rng.uniform(*np.log(HEIGHT_RANGE_M))))
    roll, pitch = (math.radians(a) for a in rng.uniform(-TILT_MAX_DEG, TILT_MAX_DEG, 2))
    yaw = float(rng.uniform(-math.pi, math.pi))
    r_lb = body_to_pad(roll, pitch, yaw)
    u = rng.uniform(-0.1, 1.1) * camera.width if rng.random() < 0.3 else rng.uniform(0.15, 0.85) * camera.width
    v = rng.uniform(-0.1, 1.1) * camera.height if rng.random() < 0.3 else rng.uniform(0.15, 0.85) * camera.height
    ray = r_lb @ camera.r_bc @ np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0])
    lever = r_lb @ camera.offset_vector
    cam_height = z + lever[2]
    if ray[2] >= -1e-3 or cam_height <= 0.05:
        return _frame(rng, scene, camera, settings, condition, sensors)
    centre = -ray * (cam_height / -ray[2])
    body = centre - lever
    cond = condition(rng, settings.pad.disc_radius)
    image = scene.render(camera, body, r_lb, lighting=cond.lighting, effects=cond.effects, occluders=cond.occluders, rng=rng)
    ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, cond.jpeg_quality])
    image = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
    rim = np.column_stack((np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False)))) * settings.pad.disc_radius
    pix = project_pad_points(rim, camera, body, r_lb)
    in_view = bool(np.all((pix[:, 0] >= 0) & (pix[:, 0] < camera.width) & (pix[:, 1] >= 0) & (pix[:, 1] < camera.height)))
    # The navdata tilt: the sensors' per-run bias and per-sample noise.
    err = rng.normal(0.0, math.radians(sensors.attitude_bias_deg), 2) + rng.normal(0.0, math.radians(sensors.attitude_noise_deg), 2)
    return _Frame(image, (roll + float(err[0]), pitch + float(err[1])), np.array([body[0], body[1], body[2], yaw]), in_view)


class _Scores:
    """Errors against stated σ over one condition's frames."""

    def __init__(self) -> None:
        self.frames = 0
        self.reported = 0
        self.within = {axis: [] for axis in ("x", "y", "z", "yaw")}
        self.nees: list[float] = []
        self.horizontal: list[float] = []
        self.height_rel: list[float] = []
        self.wrong_yaw = 0
        self.kinds = {"pose": 0, "ambiguous": 0, "relative": 0}
        self.band_frames = 0
        self.band_reported = 0
        self.band_horizontal_norm: list[float] = []
        self.band_height_rel: list[float] = []
        self.band_yaw_deg: list[float] = []

    def add(self, frame: _Frame, estimate) -> None:  # noqa: ANN001
        self.frames += 1
        x, y, z, yaw = (float(v) for v in frame.truth)
        in_band = bool(frame.disc_in_view and BAND_M[0] <= z <= BAND_M[1])  # a plain bool: the counts go out as JSON
        self.band_frames += in_band
        if estimate is None:
            return
        self.reported += 1
        self.band_reported += in_band
        self.kinds[estimate.kind] += 1
        if estimate.kind == "relative":
            c, s = math.cos(yaw), math.sin(yaw)
            true_rel = np.array([-(c * x + s * y), s * x - c * y, -z])
            err = np.asarray(estimate.relative_position_body, dtype=float) - true_rel
            cov = np.asarray(estimate.relative_covariance, dtype=float)
            axes = ("x", "y", "z")
            yaw_err = None
        else:
            pose = estimate if estimate.kind == "pose" else min(estimate.hypotheses, key=lambda h: abs(wrap_angle(h.yaw - yaw)))
            err = np.array([pose.x - x, pose.y - y, pose.z - z])
            cov = np.asarray(pose.covariance, dtype=float)
            axes = ("x", "y", "z", "yaw")
            yaw_err = wrap_angle(pose.yaw - yaw) if pose.yaw is not None else None
            if yaw_err is not None:
                err = np.append(err, yaw_err)
            else:
                cov, axes = cov[:3, :3], axes[:3]
            if yaw_err is not None and abs(math.degrees(yaw_err)) > WRONG_YAW_DEG:
                self.wrong_yaw += 1
        std = np.sqrt(np.clip(np.diag(cov), 1e-30, None))
        for axis, e, sd in zip(axes, err, std):
            self.within[axis].append(abs(e) <= 3.0 * sd)
        try:
            self.nees.append(float(err @ np.linalg.solve(cov, err)) / len(err))
        except np.linalg.LinAlgError:
            self.nees.append(math.inf)
        horizontal = float(math.hypot(err[0], err[1]))
        self.horizontal.append(horizontal)
        self.height_rel.append(abs(float(err[2])) / z)
        if in_band:
            self.band_horizontal_norm.append(horizontal / max(0.01, 0.01 * z))
            self.band_height_rel.append(abs(float(err[2])) / z)
            if yaw_err is not None:
                self.band_yaw_deg.append(abs(math.degrees(yaw_err)))

    def summary(self) -> dict:
        def share(values: list) -> float | None:
            return float(np.mean(values)) if values else None

        def p90(values: list) -> float | None:
            return float(np.percentile(values, 90)) if values else None

        nees = np.array(self.nees)
        return {
            "frames": self.frames,
            "reported": self.reported,
            "coverage_3sigma": {axis: share(v) for axis, v in self.within.items()},
            "nees_per_dof": float(np.mean(nees[np.isfinite(nees)])) if np.isfinite(nees).any() else None,
            "p90_horizontal_m": p90(self.horizontal),
            "p90_height_rel": p90(self.height_rel),
            "wrong_yaw": self.wrong_yaw,
            "kinds": self.kinds,
            "band": {
                "heights_m": list(BAND_M),
                "frames": self.band_frames,
                "availability": self.band_reported / self.band_frames if self.band_frames else None,
                "p90_horizontal_over_limit": p90(self.band_horizontal_norm),  # error / max(1 cm, 1 % of height): ≤ 1 passes
                "p90_height_rel": p90(self.band_height_rel),
                "max_yaw_error_deg": float(max(self.band_yaw_deg)) if self.band_yaw_deg else None,
            },
        }


def _negatives(args, settings, scene, camera, conditions, sensors) -> dict:  # noqa: ANN001
    """Frames of sea, bare deck (with its yellow markings) and the touch-down circle, the pad out of view."""
    rng = np.random.default_rng([args.seed, 99])
    names = list(conditions)
    detections, kinds = 0, {"sea": 0, "deck": 0, "markings": 0}
    deck = scene.deck
    for k in range(args.negatives):
        what = ("sea", "deck", "markings")[k % 3]
        cond = conditions[names[k % len(names)]](rng, settings.pad.disc_radius)
        yaw = float(rng.uniform(-math.pi, math.pi))
        roll, pitch = (math.radians(a) for a in rng.uniform(-TILT_MAX_DEG, TILT_MAX_DEG, 2))
        if what == "sea":
            xy, z = np.array([deck.length / 2 + rng.uniform(6.0, 30.0), rng.uniform(-20.0, 20.0)]), rng.uniform(1.0, 10.0)
        elif what == "deck":
            z = rng.uniform(0.3, 2.5)
            while True:  # anywhere on the deck, far enough from the pad that it is out of view
                xy = np.array([rng.uniform(-0.45, 0.45) * deck.length, rng.uniform(-0.45, 0.45) * deck.width]) - deck.pad_offset
                if np.hypot(*xy) > settings.pad.disc_radius + 1.2 * z + 0.3:
                    break
        else:  # the touch-down circle and the perimeter line, from above
            z = rng.uniform(0.5, 2.0)
            angle = rng.uniform(-math.pi, math.pi)
            radius = settings.pad.disc_radius + 0.6 if rng.random() < 0.5 else 0.5 * min(deck.length, deck.width) - 0.3
            xy = radius * np.array([math.cos(angle), math.sin(angle)])
            if np.hypot(*xy) < settings.pad.disc_radius + 1.2 * z + 0.3:
                xy = xy * (settings.pad.disc_radius + 1.2 * z + 0.3) / np.hypot(*xy)
        image = scene.render(camera, np.array([xy[0], xy[1], z]), body_to_pad(roll, pitch, yaw), lighting=cond.lighting, effects=cond.effects, rng=rng)
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, cond.jpeg_quality])
        found = _pipeline(settings, camera, args.pipeline).process(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), (roll, pitch), 0.0).estimate is not None
        detections += found
        kinds[what] += found
    return {"frames": args.negatives, "detections": detections, "by_kind": kinds}


def markdown(result: dict) -> str:
    lines = [
        f"# Vision calibration (pipeline {result['pipeline']}, seed {result['seed']}, {result['frames_per_condition']} frames per condition)",
        "",
        "| condition | frames | reported | pose/ambiguous/relative | 3σ x | 3σ y | 3σ z | 3σ yaw | NEES/dof | p90 horiz (m) | p90 height | wrong yaw |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def pct(v):
        return "—" if v is None else f"{100 * v:.1f} %"

    def num(v, fmt=".3f"):
        return "—" if v is None else format(v, fmt)

    for name, c in result["conditions"].items():
        cov, k = c["coverage_3sigma"], c["kinds"]
        lines.append(
            f"| {name} | {c['frames']} | {c['reported']} | {k['pose']}/{k['ambiguous']}/{k['relative']} | {pct(cov['x'])} | {pct(cov['y'])} | {pct(cov['z'])} | {pct(cov['yaw'])} | "
            f"{num(c['nees_per_dof'], '.2f')} | {num(c['p90_horizontal_m'], '.4f')} | {pct(c['p90_height_rel'])} | {c['wrong_yaw']} |"
        )
    lines += ["", f"## Pad fully in view at {BAND_M[0]}–{BAND_M[1]} m", "", "| condition | frames | availability | p90 horiz / max(1 cm, 1 % h) | p90 height | max yaw error (°) |", "|---|---|---|---|---|---|"]
    for name, c in result["conditions"].items():
        b = c["band"]
        lines.append(f"| {name} | {b['frames']} | {pct(b['availability'])} | {num(b['p90_horizontal_over_limit'], '.2f')} | {pct(b['p90_height_rel'])} | {num(b['max_yaw_error_deg'], '.1f')} |")
    n = result["negatives"]
    lines += ["", f"No pad in view (sea, bare deck, deck markings): {n['detections']} detections in {n['frames']} frames {n['by_kind']}"]
    return "\n".join(lines)
