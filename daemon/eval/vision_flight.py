"""Fly the in-process simulator and run vision pipelines on what the drone would really send.

Every frame goes the real way: rendered by the simulator, H.264-encoded and
PaVE-framed at the simulator's video settings, then decoded by the driver's
decoder; the attitude comes from the simulator's noisy navdata packet parsed
by the driver's parser. Ground truth is used only to score (and, for the
step and rotate manoeuvres, to fly the drone like the thesis' pilot did).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drivers.ardrone2.at import AtEncoder, pcmd_from_flu
from drivers.ardrone2.navdata import parse_navdata
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.video import H264Decoder
from drivers.simulator.scenario import parse_scenario
from drivers.simulator.simulation import Simulation
from drivers.simulator.video import PaveEncoder
from estimation.vision_types import VisionResult

VARIABLES: tuple[str, ...] = ("x", "y", "z", "yaw")


@dataclass
class Sample:
    """One evaluation instant: truth (x, y, z, yaw in L) and each pipeline's result (None: not run on this frame)."""

    time_s: float
    truth: np.ndarray
    results: dict[str, VisionResult | None] = field(default_factory=dict)


def calm_scenario(name: str = "eval-calm") -> dict:
    """The drone on the pad of a ship at rest in a calm sea, bottom camera selected, altitude limit 20 m."""
    return {
        "name": name,
        "description": "vision evaluation: over the pad of a ship at rest in a calm sea",
        "start": {"position": [0.0, 0.0, 0.0], "yaw_deg": 0.0, "flying": False},
        "ship": {"surge_speed": 0.0, "freeboard": 3.0, "heave_amplitude": 0.0},
        "wind": {"speed": 1.0, "gust_std": 0.3},
        "lighting": {"sun_elevation_deg": 60.0},
        "drone_config": {"video:video_channel": "1", "general:navdata_demo": "TRUE", "control:altitude_max": "20000"},
    }


class VisionFlight:
    """A simulated flight whose camera frames go through H.264 and into the given pipelines."""

    def __init__(self, settings, scenario: dict, seed: int, pipelines: dict, every: dict[str, int] | None = None) -> None:  # noqa: ANN001
        self.sim = Simulation(settings, parse_scenario(scenario, scenario.get("name", "eval")), seed=seed)
        video = settings.sim.video
        camera = self.sim.camera
        self.rate_hz = 20.0
        self.encoder = PaveEncoder(camera.width, camera.height, self.rate_hz, max(1, round(video.idr_interval_s * self.rate_hz)), video.crf, video.preset)
        self.decoder = H264Decoder()
        self.framer = PaveFramer()
        self.at = AtEncoder()
        self.pipelines = pipelines
        self.every = every or {}
        self.frame_number = 0
        self._integral = np.zeros(2)

    def command(self, roll: float = 0.0, pitch: float = 0.0, gaz: float = 0.0, yaw: float = 0.0, hover: bool = False) -> None:
        """Send one PCMD (FLU-normalised values) as a ground station would."""
        values = [max(-1.0, min(1.0, v)) for v in pcmd_from_flu(roll, pitch, gaz, yaw)]
        self.sim.apply_datagram(self.at.pcmd(*values, hover=hover))

    def take_off_to(self, target: tuple[float, float, float], yaw: float = 0.0, settle_s: float = 3.0, timeout_s: float = 60.0) -> None:
        """Flat-trim on the pad, take off and fly to ``target`` (no frames rendered meanwhile).

        FTRIM first, as a pilot does, so the navdata attitude has no standing bias.
        """
        self.sim.apply_datagram(self.at.ftrim())
        self.sim.step(0.1)
        self.sim.apply_datagram(self.at.ref(takeoff=True))
        elapsed = 0.0
        while elapsed < timeout_s:
            self.hold(target, yaw)
            self.sim.step(0.05)
            elapsed += 0.05
            pos = self.truth()
            if np.linalg.norm(pos[:3] - np.asarray(target)) < 0.03:
                break
        for _ in range(int(settle_s / 0.05)):
            self.hold(target, yaw)
            self.sim.step(0.05)

    def hold(self, target: tuple[float, float, float], yaw: float = 0.0, yaw_rate: float | None = None) -> None:
        """The evaluation's pilot: a P/D set-point hold on the simulator's truth (the thesis flew its tests with
        a PID and a joystick). It only flies the drone; no estimator ever sees the truth."""
        t = self.sim.truth
        pos = np.array(t.body_position_l)
        vel = np.array(t.body_velocity_l)
        psi = t.body_rpy_l[2]
        c, s_ = math.cos(psi), math.sin(psi)
        err = np.asarray(target, float) - pos
        e_fwd, e_left = c * err[0] + s_ * err[1], -s_ * err[0] + c * err[1]
        v_fwd, v_left = c * vel[0] + s_ * vel[1], -s_ * vel[0] + c * vel[1]
        # Integral on the pad-frame error so steady wind does not leave an offset.
        self._integral = np.clip(self._integral + err[:2] * 0.05, -3.0, 3.0)
        i_fwd, i_left = c * self._integral[0] + s_ * self._integral[1], -s_ * self._integral[0] + c * self._integral[1]
        pitch = 0.5 * e_fwd + 0.25 * i_fwd - 0.6 * v_fwd
        roll = -(0.5 * e_left + 0.25 * i_left - 0.6 * v_left)
        gaz = 1.2 * err[2] - 0.3 * vel[2]
        turn = yaw_rate if yaw_rate is not None else 1.5 * math.remainder(yaw - psi, 2 * math.pi)
        self.command(roll, pitch, gaz, turn)

    def truth(self) -> np.ndarray:
        t = self.sim.truth
        return np.array([*t.body_position_l, t.body_rpy_l[2]], dtype=float)

    def sample(self, dt: float) -> Sample:
        """Advance ``dt`` seconds, take one frame and run the due pipelines on it."""
        self.sim.step(dt)
        image = self.sim.render_frame()
        navdata = parse_navdata(self.sim.navdata_packet())
        attitude = (navdata.flu.roll, navdata.flu.pitch) if navdata.flu is not None else None
        decoded = []
        for packed in self.encoder.encode(image, self.frame_number, int(self.sim.time_s * 1000)):
            for frame in self.framer.feed(packed):  # the TCP byte stream's framing, as the driver does it
                decoded += self.decoder.decode(frame)
        index = self.frame_number
        self.frame_number += 1
        sample = Sample(self.sim.time_s, self.truth())
        if not decoded:
            sample.results = {name: None for name in self.pipelines}
            return sample
        frame = decoded[-1].image
        for name, pipeline in self.pipelines.items():
            if index % self.every.get(name, 1) == 0:
                sample.results[name] = pipeline.process(frame, attitude, self.sim.time_s)
            else:
                sample.results[name] = None
        return sample

    def close(self) -> None:
        self.encoder.close()


# --------------------------------------------------------------------------- scoring


def errors(samples: list[Sample], pipeline: str, method: str) -> dict[str, np.ndarray]:
    """Error series (estimate − truth, m and rad) of one pipeline's method ('fused' = its output) over the frames it ran on."""
    out: dict[str, list[float]] = {v: [] for v in VARIABLES}
    for s in samples:
        result = s.results.get(pipeline)
        if result is None:
            continue
        est = result.estimate if method == "output" else result.per_method.get(method)
        if est is None:
            continue
        for k, v in enumerate(("x", "y", "z")):
            value = getattr(est, v)
            if value is not None:  # x, y are null when the frame showed no yaw, or only modulo 180°
                out[v].append(value - s.truth[k])
        if est.yaw is not None:
            out["yaw"].append(math.remainder(est.yaw - s.truth[3], 2 * math.pi))
    return {k: np.array(v) for k, v in out.items()}


def evaluated(samples: list[Sample], pipeline: str) -> int:
    """How many frames the pipeline was run on (the thesis pipeline may be subsampled)."""
    return sum(1 for s in samples if s.results.get(pipeline) is not None)


def statistics(series: np.ndarray, frames: int, angular: bool) -> dict:
    """Thesis Tables 5.1–5.4 columns: min, max, mean, std (mm or deg) and availability (share of frames)."""
    scale = math.degrees(1.0) if angular else 1000.0
    if frames == 0 or len(series) == 0:
        return {"min": None, "max": None, "mean": None, "std": None, "availability": 0.0 if frames else None}
    v = series * scale
    return {
        "min": float(v.min()),
        "max": float(v.max()),
        "mean": float(v.mean()),
        "std": float(v.std()),
        "availability": len(series) / frames,
    }


# --------------------------------------------------------------------------- shared command-line pieces


def pipeline_names(text: str) -> list[str]:
    """``"default,thesis"`` → names, checked."""
    from daemon.errors import CommandError

    names = [n.strip() for n in text.split(",") if n.strip()]
    for n in names:
        if n not in ("default", "thesis"):
            raise CommandError(f"--pipeline: unknown pipeline {n!r} (default, thesis)")
    if not names:
        raise CommandError("--pipeline: name at least one pipeline")
    return names


def build_pipelines(settings, names: list[str]) -> dict:  # noqa: ANN001
    from estimation.pipeline import build_pipeline

    camera = settings.camera(settings.vision.camera)
    return {n: build_pipeline(n, settings.vision, settings.pad, camera) for n in names}


def series(samples: list[Sample], pipeline: str, method: str, index: int) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of one estimated variable (0..3 = x, y, z, yaw) where available, for plots."""
    times, values = [], []
    for s in samples:
        result = s.results.get(pipeline)
        if result is None:
            continue
        est = result.estimate if method == "output" else result.per_method.get(method)
        if est is None:
            continue
        value = (est.x, est.y, est.z, est.yaw)[index]
        if value is None:
            continue
        times.append(s.time_s)
        values.append(value)
    return np.array(times), np.array(values)
