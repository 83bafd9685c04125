"""Navdata packets exactly as an AR.Drone 2.0 sends them, built from the simulator's readings.

Three shapes, as on the drone: *bootstrap* (before any ``general:navdata_demo``
CONFIG: header, state word with the bootstrap bit, checksum), *demo* (the
demo and vision-detect options, 15 Hz) and *full* (options 0–27 in tag
order, 200 Hz). Layouts, units and the FLU → drone sign conversion all come
from :mod:`drivers.ardrone2.navdata` — one place for each fact. Options
whose content never changes in the simulator are encoded once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.ardrone2 import navdata as nd
from drivers.ardrone2.navdata import CtrlState, FluState

_MDEG_PER_RAD = 180_000.0 / math.pi


class _Encoded:
    """A pre-encoded option (same ``encode()`` interface as the option dataclasses)."""

    __slots__ = ("data",)

    def __init__(self, option: nd.NavdataOption) -> None:
        self.data = option.encode()

    def encode(self) -> bytes:
        return self.data


_STATIC = {
    name: _Encoded(option)
    for name, option in (
        ("gyros_offsets", nd.GyrosOffsetsOption()),
        ("references", nd.ReferencesOption()),
        ("trims", nd.TrimsOption()),
        ("rc_references", nd.RcReferencesOption()),
        ("vision_raw", nd.VisionRawOption()),
        ("vision_of", nd.VisionOfOption()),
        ("vision_perf", nd.VisionPerfOption()),
        ("trackers_send", nd.TrackersSendOption()),
        ("vision_detect", nd.VisionDetectOption()),
        ("watchdog", nd.WatchdogOption()),
        ("adc_data_frame", nd.AdcDataFrameOption()),
        ("games", nd.GamesOption()),
        ("kalman_pressure", nd.KalmanPressureOption()),
        ("hdvideo_stream", nd.HdvideoStreamOption()),
        ("wifi", nd.WifiOption(link_quality=1)),
        ("zimmu_3000", nd.Zimmu3000Option()),
    )
}


@dataclass(frozen=True, slots=True)
class PacketInputs:
    """Everything a packet reports, already in FLU/SI (readings) plus the drone's bookkeeping."""

    state_bits: int
    sequence: int
    time_s: float
    flu: FluState
    ctrl_state: CtrlState
    minor_state: int
    battery_percent: int
    battery_mv: int
    accel_mg: tuple[float, float, float]  # FLU
    gyro_deg_s: tuple[float, float, float]  # FLU
    motors_on: bool
    frame_number: int
    wind_speed: float
    wind_angle_deg: float


def bootstrap_packet(state_bits: int, sequence: int) -> bytes:
    return nd.encode_navdata(state_bits, sequence, (), vision_flag=1)


def demo_packet(p: PacketInputs) -> bytes:
    demo = nd.demo_from_flu(p.flu, p.ctrl_state, p.battery_percent, p.minor_state, p.frame_number)
    return nd.encode_navdata(p.state_bits, p.sequence, (demo, _STATIC["vision_detect"]), vision_flag=1)


def full_packet(p: PacketInputs) -> bytes:
    demo = nd.demo_from_flu(p.flu, p.ctrl_state, p.battery_percent, p.minor_state, p.frame_number)
    drone = nd.from_flu(p.flu)
    # The drone's body axes are x forward, y right, z down: FLU y and z flip.
    accs = (p.accel_mg[0], -p.accel_mg[1], -p.accel_mg[2])
    gyros = (p.gyro_deg_s[0], -p.gyro_deg_s[1], -p.gyro_deg_s[2])
    altitude_mm = drone.altitude_mm
    motors = (200, 200, 200, 200) if p.motors_on else (0, 0, 0, 0)
    options = (
        demo,
        nd.TimeOption(nd.TimeOption.pack_time(p.time_s)),
        nd.RawMeasuresOption(vbat_raw=p.battery_mv, us_distance_echo=min(65535, max(0, altitude_mm)), alt_temp_raw=altitude_mm),
        nd.PhysMeasuresOption(accs_temp=45.0, phys_accs=accs, phys_gyros=gyros),
        _STATIC["gyros_offsets"],
        nd.EulerAnglesOption(theta_a=drone.theta_mdeg, phi_a=drone.phi_mdeg),
        _STATIC["references"],
        _STATIC["trims"],
        _STATIC["rc_references"],
        nd.PwmOption(motors=motors, sat_motors=(255, 255, 255, 255)),
        nd.AltitudeOption(altitude_vision=altitude_mm, altitude_vz=drone.vz_mmps, altitude_raw=altitude_mm),
        _STATIC["vision_raw"],
        _STATIC["vision_of"],
        nd.VisionOption(
            vision_state=2,
            theta_capture=-p.flu.pitch,
            phi_capture=p.flu.roll,
            psi_capture=-p.flu.yaw,
            altitude_capture=altitude_mm,
            time_capture=nd.TimeOption.pack_time(p.time_s),
            body_v=(drone.vx_mmps / 1000.0, drone.vy_mmps / 1000.0, drone.vz_mmps / 1000.0),
        ),
        _STATIC["vision_perf"],
        _STATIC["trackers_send"],
        _STATIC["vision_detect"],
        _STATIC["watchdog"],
        _STATIC["adc_data_frame"],
        nd.VideoStreamOption(frame_number=p.frame_number),
        _STATIC["games"],
        nd.PressureRawOption(temperature=250, pressure=101325),
        nd.MagnetoOption(heading_fusion_unwrapped=drone.psi_mdeg / 1000.0, magneto_calibration_ok=1),
        nd.WindSpeedOption(wind_speed=p.wind_speed, wind_angle=p.wind_angle_deg),
        _STATIC["kalman_pressure"],
        _STATIC["hdvideo_stream"],
        _STATIC["wifi"],
        _STATIC["zimmu_3000"],
    )
    return nd.encode_navdata(p.state_bits, p.sequence, options, vision_flag=1)
