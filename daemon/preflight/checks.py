"""Judge the preflight evidence against ``[preflight]``: pure, no I/O, one :class:`PreflightCheck` per question.

Every check names what was measured and the limit it had to meet, and says
what to do when it fails, so a no-go is something the operator can act on.
The names are stable (the console and scripts key on them):

``navdata_rate``, ``navdata_loss``, ``at_round_trip``, ``altitude_max``,
``euler_angle_max``, ``video_channel``, ``battery``, ``camera_fps``,
``camera_calibration``, ``pad_detected``, ``gamepad``, ``recording_space``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from daemon.interface import PreflightCheck, PreflightReport

CHECK_NAMES: tuple[str, ...] = (
    "navdata_rate", "navdata_loss", "at_round_trip", "altitude_max", "euler_angle_max", "video_channel",
    "battery", "camera_fps", "camera_calibration", "pad_detected", "gamepad", "recording_space",
)
BOTTOM_CAMERA = "1"  # video:video_channel: 0 front, 1 bottom (SDK 2.0)
ANGLE_TOLERANCE_RAD = 1e-4  # the drone reports radians to 6 decimals
MB = 1_000_000

Samples = list[tuple[float, float]]  # (t, value) pairs, oldest first


@dataclass(frozen=True)
class Evidence:
    """What :mod:`daemon.preflight.measure` saw on the live link."""

    simulated: bool
    navdata: Samples  # (received t, sequence number) of the valid packets in the window
    frames: Samples  # (received t, frame number) of the decoded frames in the window
    fixes: Samples  # (result t, 1 if the pad's pose was found else 0) of the vision results in the window
    battery_percent: float | None
    altitude_m: float | None  # ultrasound, navdata
    at_round_trips_s: list[float] = field(default_factory=list)
    at_error: str | None = None
    drone_config: dict[str, str] | None = None
    config_error: str | None = None
    worker_alive: bool = False
    gamepad_wanted: bool = False
    gamepad_name: str | None = None  # None: no pad connected
    recording_wanted: bool = False
    recording_dir: Path = Path("recordings")
    free_bytes: int | None = None


def _rate(samples: Samples) -> float:
    if len(samples) < 2 or samples[-1][0] <= samples[0][0]:
        return 0.0
    return (len(samples) - 1) / (samples[-1][0] - samples[0][0])


def _check(name: str, ok: bool, value: str, limit: str, advice: str, caveat: str = "") -> PreflightCheck:
    return PreflightCheck(name=name, ok=ok, value=value, limit=limit, advice=caveat if ok else advice)


def evaluate(evidence: Evidence, settings) -> PreflightReport:  # noqa: ANN001 - daemon.settings.Settings
    """Every check, in :data:`CHECK_NAMES` order; ``go`` when all pass."""
    checks = [
        *_link(evidence, settings),
        *_drone_config(evidence, settings),
        _battery(evidence, settings),
        _camera_fps(evidence, settings),
        _calibration(evidence, settings),
        _pad(evidence, settings),
        _gamepad(evidence),
        _recording(evidence, settings),
    ]
    return PreflightReport(go=all(c.ok for c in checks), checks=checks)


def _link(e: Evidence, settings) -> list[PreflightCheck]:  # noqa: ANN001
    p = settings.preflight
    rate = _rate(e.navdata)
    checks = [_check("navdata_rate", rate >= p.navdata_min_hz, f"{rate:.1f} Hz", f">= {p.navdata_min_hz:g} Hz",
                     "navdata is slow or absent: check the Wi-Fi link (distance, interference) and that nothing else talks to the drone")]
    if len(e.navdata) >= 2:
        span = e.navdata[-1][1] - e.navdata[0][1] + 1
        loss = max(0.0, 1.0 - len(e.navdata) / span)
        value = f"{100 * loss:.1f} % ({int(span) - len(e.navdata)} of {int(span)} packets missing)"
    else:
        loss, value = math.inf, "no navdata"
    checks.append(_check("navdata_loss", loss <= p.navdata_max_loss, value, f"<= {100 * p.navdata_max_loss:g} %",
                         "packets are lost on the link: move closer, change the Wi-Fi channel, or fly where there is less interference"))
    if e.at_error is not None or not e.at_round_trips_s:
        checks.append(_check("at_round_trip", False, e.at_error or "not measured", f"<= {p.at_round_trip_max_s * 1000:.0f} ms",
                             "the drone does not acknowledge commands: check the link, restart the drone"))
    else:
        worst = max(e.at_round_trips_s)
        checks.append(_check("at_round_trip", worst <= p.at_round_trip_max_s, f"{worst * 1000:.0f} ms (slowest of {len(e.at_round_trips_s)})",
                             f"<= {p.at_round_trip_max_s * 1000:.0f} ms", "commands reach the drone late or are lost: move closer or change the Wi-Fi channel"))
    return checks


def _drone_config(e: Evidence, settings) -> list[PreflightCheck]:  # noqa: ANN001
    wanted = settings.driver.drone_config
    altitude_limit = f"= {wanted.altitude_max_mm} mm ([driver.drone_config] altitude_max_mm)"
    angle_limit = f"= {wanted.euler_angle_max_deg:g} deg ([driver.drone_config] euler_angle_max_deg)"
    channel_limit = "bottom camera (video:video_channel = 1)"
    if e.drone_config is None:
        unread = f"not read: {e.config_error or 'no answer'}"
        advice = "the configuration could not be read on TCP 5559: check the link and that no other client holds the control port"
        return [_check(name, False, unread, limit, advice) for name, limit in
                (("altitude_max", altitude_limit), ("euler_angle_max", angle_limit), ("video_channel", channel_limit))]
    cfg = e.drone_config
    reapply = "the drone did not take the limits set at connect: reconnect, or set [driver.drone_config] apply = true"
    altitude = cfg.get("control:altitude_max")
    checks = [_check("altitude_max", altitude is not None and _number(altitude) == wanted.altitude_max_mm,
                     f"{altitude} mm" if altitude is not None else "missing", altitude_limit, reapply)]
    angle = _number(cfg.get("control:euler_angle_max"))
    checks.append(_check("euler_angle_max", abs(angle - wanted.euler_angle_max) <= ANGLE_TOLERANCE_RAD,
                         f"{math.degrees(angle):.2f} deg" if math.isfinite(angle) else "missing", angle_limit, reapply))
    channel = cfg.get("video:video_channel")
    shown = {"0": "front camera (0)", "1": "bottom camera (1)"}.get(channel or "", f"{channel!r}")
    checks.append(_check("video_channel", channel == BOTTOM_CAMERA, shown, channel_limit,
                         "the landing needs the bottom camera: set [driver] video_channel = 1 and reconnect"))
    return checks


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None else math.nan
    except ValueError:
        return math.nan


def _battery(e: Evidence, settings) -> PreflightCheck:  # noqa: ANN001
    reserve = settings.landing.battery_min_percent
    need = reserve + settings.preflight.battery_flight_percent
    value = f"{e.battery_percent:.0f} %" if e.battery_percent is not None else "unknown (no navdata)"
    return _check("battery", e.battery_percent is not None and e.battery_percent >= need, value,
                  f">= {need:g} % (landing reserve {reserve:g} % + {settings.preflight.battery_flight_percent:g} % for the flight)",
                  "charge or change the battery")


def _camera_fps(e: Evidence, settings) -> PreflightCheck:  # noqa: ANN001
    fps = _rate(e.frames)
    limit = settings.preflight.camera_min_fps
    return _check("camera_fps", fps >= limit, f"{fps:.1f} fps decoded", f">= {limit:g} fps",
                  "the camera stream is slow or absent: check the link; the video needs more bandwidth than navdata")


def _calibration(e: Evidence, settings) -> PreflightCheck:  # noqa: ANN001
    name = settings.vision.camera
    limit = "a calibrated profile ([vision] camera): distortion measured, not the simulator's pinhole"
    if e.simulated:
        return _check("camera_calibration", True, f"simulator ({name})", limit, "", "a real drone needs a profile from `helideck calibrate`")
    camera = settings.camera(name)
    sim_camera = settings.camera(settings.sim.camera.profile)
    defaults = (camera.fx, camera.fy, camera.cx, camera.cy) == (sim_camera.fx, sim_camera.fy, sim_camera.cx, sim_camera.cy)
    calibrated = name != settings.sim.camera.profile and bool(camera.distortion) and not defaults
    return _check("camera_calibration", calibrated, f"profile {name!r}" + ("" if calibrated else " (default values)"), limit,
                  "calibrate the bottom camera: `helideck calibrate --drone HOST --board 9x6 --square-mm 25`, then set [vision] camera to that profile")


def _pad(e: Evidence, settings) -> PreflightCheck:  # noqa: ANN001
    p = settings.preflight
    profile = settings.vision.profile
    limit = f">= {100 * p.pad_min_detected:g} % of >= {p.pad_min_results} vision results ({settings.vision.pipeline} pipeline, profile {profile!r})"
    standing = e.altitude_m is not None and e.altitude_m < p.pad_check_min_height_m
    if standing:
        # A bottom camera a few centimetres above the deck sees a few centimetres of it: no pad can be found there.
        ok = e.worker_alive and len(e.fixes) >= p.pad_min_results
        value = f"standing ({e.altitude_m:.2f} m): too close to see the pad; {len(e.fixes)} vision results"
        return _check("pad_detected", ok, value, limit, "the vision worker produces no results: see the console's warnings",
                      f"not checked standing: hold the drone >= {p.pad_check_min_height_m:g} m over the printed pad to check the colour profile")
    found = sum(1 for _, hit in e.fixes if hit)
    share = found / len(e.fixes) if e.fixes else 0.0
    ok = len(e.fixes) >= p.pad_min_results and share >= p.pad_min_detected
    return _check("pad_detected", ok, f"{100 * share:.0f} % of {len(e.fixes)} vision results", limit,
                  "the pad is not found: put it below the camera, or tune a colour profile for this light in the console's Tuning tab and select it")


def _gamepad(e: Evidence) -> PreflightCheck:
    limit = "connected, or --no-gamepad (the simulator needs none)"
    if not e.gamepad_wanted:
        return _check("gamepad", True, "not wanted (--no-gamepad)", limit, "")
    if e.gamepad_name is None and e.simulated:  # nobody can get hurt: the console's buttons are enough to rehearse
        return _check("gamepad", True, "none connected (simulator)", limit, "", "a real flight needs the gamepad (emergency stop on R1) or --no-gamepad")
    return _check("gamepad", e.gamepad_name is not None, e.gamepad_name or "none connected", limit,
                  "plug in the gamepad (the emergency stop is on R1), or pass --no-gamepad to fly without one")


def _recording(e: Evidence, settings) -> PreflightCheck:  # noqa: ANN001
    need = settings.preflight.recording_min_free_mb
    if not e.recording_wanted:
        return _check("recording_space", True, "not recording (--no-record)", f">= {need:g} MB free", "")
    value = f"{e.free_bytes / MB:.0f} MB free in {e.recording_dir}" if e.free_bytes is not None else f"{e.recording_dir}: not writable"
    return _check("recording_space", e.free_bytes is not None and e.free_bytes >= need * MB, value, f">= {need:g} MB free",
                  "free disk space or point [recorder] directory elsewhere")
