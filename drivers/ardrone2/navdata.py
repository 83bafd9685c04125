"""Navdata of the AR.Drone 2.0 (UDP 5554), both ways: parse for the driver, build for the simulator.

The packet is ``header, state, sequence, vision_flag`` followed by options
``{uint16 tag, uint16 size, payload}`` and a final checksum option (tag
0xFFFF) holding the unsigned 32-bit sum of every byte before it. Options 0–27
are laid out as in the SDK's ``navdata_common.h`` (packed, little-endian);
each layout is declared exactly once, as the fields of a frozen dataclass, and
that declaration drives both the decoder and the encoder so the simulator
emits byte-exact packets.

Options keep the drone's raw units (documented per field); the packet-level
:class:`Navdata` carries the SI, FLU-frame values the rest of helideck uses,
converted by the single pair :func:`to_flu` / :func:`from_flu`.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Final, TypeAlias

from drivers.ardrone2.errors import NavdataError

NAVDATA_HEADER: Final = 0x55667788
NAVDATA_HEADER_ALT: Final = 0x55667789  # seen from some firmware versions; same layout
CHECKSUM_TAG: Final = 0xFFFF
CHECKSUM_OPTION_SIZE: Final = 8
HEADER_SIZE: Final = 16
OPTION_HEADER_SIZE: Final = 4
MAX_PACKET: Final = 4096  # full navdata with every option is ~2.1 kB; anything bigger is not navdata
NAVDATA_START: Final = b"\x01\x00\x00\x00"  # what a client sends to UDP 5554 to start (and keep) the stream

_HEADER = struct.Struct("<IIII")
_OPTION_HEADER = struct.Struct("<HH")
_U32 = struct.Struct("<I")


class DroneState(enum.IntFlag):
    """The 32 bits of the navdata state word (SDK ``config.h``, SPEC §4)."""

    FLYING = 1 << 0
    VIDEO = 1 << 1
    VISION = 1 << 2
    CONTROL_ALGO = 1 << 3  # 0 euler-angle control, 1 angular-speed control
    ALTITUDE_CONTROL = 1 << 4
    START_BUTTON = 1 << 5
    COMMAND_ACK = 1 << 6
    CAMERA_READY = 1 << 7
    TRAVELLING = 1 << 8
    USB_READY = 1 << 9
    NAVDATA_DEMO = 1 << 10
    NAVDATA_BOOTSTRAP = 1 << 11
    MOTORS_PROBLEM = 1 << 12
    COMMUNICATION_LOST = 1 << 13
    SOFTWARE_FAULT = 1 << 14
    BATTERY_LOW = 1 << 15
    USER_EMERGENCY_LANDING = 1 << 16
    TIMER_ELAPSED = 1 << 17
    MAGNETO_NEEDS_CALIBRATION = 1 << 18
    ANGLES_OUT_OF_RANGE = 1 << 19
    TOO_MUCH_WIND = 1 << 20
    ULTRASOUND_DEAF = 1 << 21
    CUTOUT = 1 << 22
    PIC_VERSION_OK = 1 << 23
    AT_CODEC_THREAD = 1 << 24
    NAVDATA_THREAD = 1 << 25
    VIDEO_THREAD = 1 << 26
    ACQUISITION_THREAD = 1 << 27
    CONTROL_WATCHDOG = 1 << 28
    ADC_WATCHDOG = 1 << 29
    COM_WATCHDOG = 1 << 30
    EMERGENCY = 1 << 31

    def names(self) -> list[str]:
        """Names of the set bits, lowest bit first."""
        return [flag.name for flag in DroneState if flag in self and flag.name]


class CtrlState(enum.IntEnum):
    """Major control state: the high 16 bits of the demo option's ``ctrl_state``."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TAKEOFF = 6
    GOTOFIX = 7
    LANDING = 8
    LOOPING = 9


def _scalar(fmt: str, default: int | float = 0) -> Any:
    return field(default=default, metadata={"fmt": fmt, "count": 1})


def _array(fmt: str, count: int) -> Any:
    zero = 0.0 if fmt in "fd" else 0
    return field(default=(zero,) * count, metadata={"fmt": fmt, "count": count})


def u8() -> Any: return _scalar("B")
def i16() -> Any: return _scalar("h")
def u16() -> Any: return _scalar("H")
def i32() -> Any: return _scalar("i")
def u32() -> Any: return _scalar("I")
def f32() -> Any: return _scalar("f", 0.0)
def f64() -> Any: return _scalar("d", 0.0)
def boolean() -> Any: return _scalar("i")  # SDK bool_t is a 32-bit integer


class NavdataOption:
    """Base of the option dataclasses; :func:`_layout` fills the class-level wire description."""

    TAG: ClassVar[int]
    NAME: ClassVar[str]
    STRUCT: ClassVar[struct.Struct]
    COUNTS: ClassVar[tuple[int, ...]]
    INDICES: ClassVar[tuple[int | slice, ...]]  # where each field sits in the flat unpacked tuple

    @classmethod
    def decode(cls, payload: bytes | memoryview) -> NavdataOption:
        if len(payload) != cls.STRUCT.size:
            raise NavdataError(f"option {cls.NAME} ({cls.TAG}) has {len(payload)} payload bytes, expected {cls.STRUCT.size}", "option_size")
        flat = cls.STRUCT.unpack(payload)
        return cls(*[flat[index] for index in cls.INDICES])

    def encode_payload(self) -> bytes:
        flat: list[Any] = []
        for item, count in zip((getattr(self, f.name) for f in fields(self)), self.COUNTS):  # type: ignore[arg-type]
            if count == 1:
                flat.append(item)
            else:
                if len(item) != count:
                    raise NavdataError(f"option {self.NAME}: an array field needs {count} values, got {len(item)}")
                flat.extend(item)
        try:
            return self.STRUCT.pack(*flat)
        except struct.error as error:
            raise NavdataError(f"option {self.NAME}: value does not fit its field: {error}") from None

    def encode(self) -> bytes:
        payload = self.encode_payload()
        return _OPTION_HEADER.pack(self.TAG, OPTION_HEADER_SIZE + len(payload)) + payload

    def as_dict(self) -> dict[str, Any]:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}  # type: ignore[arg-type]


OPTION_CLASSES: dict[int, type[NavdataOption]] = {}


def _layout(tag: int, name: str):
    """Class decorator: derive the packed struct from the dataclass fields and register the tag."""

    def wrap(cls: type[NavdataOption]) -> type[NavdataOption]:
        cls = dataclass(frozen=True, slots=True)(cls)
        meta = [f.metadata for f in fields(cls)]  # type: ignore[arg-type]
        cls.TAG = tag
        cls.NAME = name
        cls.STRUCT = struct.Struct("<" + "".join(f"{m['count']}{m['fmt']}" for m in meta))
        cls.COUNTS = tuple(m["count"] for m in meta)
        starts = [sum(cls.COUNTS[:i]) for i in range(len(cls.COUNTS))]
        cls.INDICES = tuple(start if count == 1 else slice(start, start + count) for start, count in zip(starts, cls.COUNTS))
        if name != "gps":  # tag 27 has two layouts, chosen by size in _option_class
            OPTION_CLASSES[tag] = cls
        return cls

    return wrap


@_layout(0, "demo")
class DemoOption(NavdataOption):
    """navdata_demo_t: angles in milli-degrees (drone signs), altitude in mm, velocities in mm/s."""

    ctrl_state: int = u32()  # major << 16 | minor
    vbat_flying_percentage: int = u32()
    theta: float = f32()  # pitch, mdeg, positive nose up
    phi: float = f32()  # roll, mdeg, positive right side down
    psi: float = f32()  # yaw, mdeg, positive clockwise from above
    altitude: int = i32()  # mm
    vx: float = f32()  # mm/s, body forward
    vy: float = f32()  # mm/s, body right
    vz: float = f32()  # mm/s, down
    num_frames: int = u32()
    detection_camera_rot: tuple[float, ...] = _array("f", 9)
    detection_camera_trans: tuple[float, ...] = _array("f", 3)
    detection_tag_index: int = u32()
    detection_camera_type: int = u32()
    drone_camera_rot: tuple[float, ...] = _array("f", 9)
    drone_camera_trans: tuple[float, ...] = _array("f", 3)

    @property
    def major_state(self) -> int:
        return self.ctrl_state >> 16

    @property
    def minor_state(self) -> int:
        return self.ctrl_state & 0xFFFF


@_layout(1, "time")
class TimeOption(NavdataOption):
    """navdata_time_t: seconds in the high 11 bits, microseconds in the low 21."""

    time: int = u32()

    @property
    def seconds(self) -> float:
        return (self.time >> 21) + (self.time & 0x1FFFFF) / 1e6

    @staticmethod
    def pack_time(seconds: float) -> int:
        """The drone's 11+21-bit encoding of a non-negative time (wraps after 2048 s like the drone's)."""
        whole = int(seconds)
        micro = min(int(round((seconds - whole) * 1e6)), 999_999)
        return ((whole & 0x7FF) << 21) | micro


@_layout(2, "raw_measures")
class RawMeasuresOption(NavdataOption):
    """navdata_raw_measures_t: raw sensor counts (LSB) and the battery voltage in mV."""

    raw_accs: tuple[int, ...] = _array("H", 3)
    raw_gyros: tuple[int, ...] = _array("h", 3)
    raw_gyros_110: tuple[int, ...] = _array("h", 2)
    vbat_raw: int = u32()  # mV
    us_debut_echo: int = u16()
    us_fin_echo: int = u16()
    us_association_echo: int = u16()
    us_distance_echo: int = u16()
    us_courbe_temps: int = u16()
    us_courbe_valeur: int = u16()
    us_courbe_ref: int = u16()
    flag_echo_ini: int = u16()
    nb_echo: int = u16()
    sum_echo: int = u32()
    alt_temp_raw: int = i32()  # mm
    gradient: int = i16()

    @property
    def battery_v(self) -> float:
        return self.vbat_raw / 1000.0

    @property
    def ultrasound_altitude_m(self) -> float:
        return self.alt_temp_raw / 1000.0


@_layout(3, "phys_measures")
class PhysMeasuresOption(NavdataOption):
    """navdata_phys_measures_t: accelerations in mg, angular rates in deg/s."""

    accs_temp: float = f32()
    gyro_temp: int = u16()
    phys_accs: tuple[float, ...] = _array("f", 3)  # mg
    phys_gyros: tuple[float, ...] = _array("f", 3)  # deg/s
    alim3v3: int = u32()
    vref_epson: int = u32()
    vref_idg: int = u32()

    @property
    def specific_force_flu(self) -> tuple[float, float, float]:
        """Accelerometer reading in m/s², FLU body axes (the drone's y and z point right and down)."""
        ax, ay, az = self.phys_accs
        return ax * _MG, -ay * _MG, -az * _MG

    @property
    def angular_rate_flu(self) -> tuple[float, float, float]:
        """Gyroscope reading in rad/s about the FLU body axes."""
        p, q, r = self.phys_gyros
        return math.radians(p), -math.radians(q), -math.radians(r)


@_layout(4, "gyros_offsets")
class GyrosOffsetsOption(NavdataOption):
    offset_g: tuple[float, ...] = _array("f", 3)


@_layout(5, "euler_angles")
class EulerAnglesOption(NavdataOption):
    theta_a: float = f32()
    phi_a: float = f32()


@_layout(6, "references")
class ReferencesOption(NavdataOption):
    ref_theta: int = i32()
    ref_phi: int = i32()
    ref_theta_i: int = i32()
    ref_phi_i: int = i32()
    ref_pitch: int = i32()
    ref_roll: int = i32()
    ref_yaw: int = i32()
    ref_psi: int = i32()
    vx_ref: float = f32()
    vy_ref: float = f32()
    theta_mod: float = f32()
    phi_mod: float = f32()
    k_v_x: float = f32()
    k_v_y: float = f32()
    k_mode: int = u32()
    ui_time: float = f32()
    ui_theta: float = f32()
    ui_phi: float = f32()
    ui_psi: float = f32()
    ui_psi_accuracy: float = f32()
    ui_seq: int = i32()


@_layout(7, "trims")
class TrimsOption(NavdataOption):
    angular_rates_trim_r: float = f32()
    euler_angles_trim_theta: float = f32()
    euler_angles_trim_phi: float = f32()


@_layout(8, "rc_references")
class RcReferencesOption(NavdataOption):
    rc_ref_pitch: int = i32()
    rc_ref_roll: int = i32()
    rc_ref_yaw: int = i32()
    rc_ref_gaz: int = i32()
    rc_ref_ag: int = i32()


@_layout(9, "pwm")
class PwmOption(NavdataOption):
    motors: tuple[int, ...] = _array("B", 4)
    sat_motors: tuple[int, ...] = _array("B", 4)
    gaz_feed_forward: float = f32()
    gaz_altitude: float = f32()
    altitude_integral: float = f32()
    vz_ref: float = f32()
    u_pitch: int = i32()
    u_roll: int = i32()
    u_yaw: int = i32()
    yaw_u_i: float = f32()
    u_pitch_planif: int = i32()
    u_roll_planif: int = i32()
    u_yaw_planif: int = i32()
    u_gaz_planif: float = f32()
    current_motors: tuple[int, ...] = _array("H", 4)  # mA
    altitude_prop: float = f32()
    altitude_der: float = f32()


@_layout(10, "altitude")
class AltitudeOption(NavdataOption):
    altitude_vision: int = i32()  # mm
    altitude_vz: float = f32()  # mm/s
    altitude_ref: int = i32()  # mm
    altitude_raw: int = i32()  # mm
    obs_acc_z: float = f32()
    obs_alt: float = f32()
    obs_x: tuple[float, ...] = _array("f", 3)
    obs_state: int = u32()
    est_vb: tuple[float, ...] = _array("f", 2)
    est_state: int = u32()

    @property
    def altitude_vision_m(self) -> float:
        return self.altitude_vision / 1000.0

    @property
    def altitude_raw_m(self) -> float:
        return self.altitude_raw / 1000.0


@_layout(11, "vision_raw")
class VisionRawOption(NavdataOption):
    vision_tx_raw: float = f32()
    vision_ty_raw: float = f32()
    vision_tz_raw: float = f32()


@_layout(12, "vision_of")
class VisionOfOption(NavdataOption):
    of_dx: tuple[float, ...] = _array("f", 5)
    of_dy: tuple[float, ...] = _array("f", 5)


@_layout(13, "vision")
class VisionOption(NavdataOption):
    vision_state: int = u32()
    vision_misc: int = i32()
    vision_phi_trim: float = f32()
    vision_phi_ref_prop: float = f32()
    vision_theta_trim: float = f32()
    vision_theta_ref_prop: float = f32()
    new_raw_picture: int = i32()
    theta_capture: float = f32()
    phi_capture: float = f32()
    psi_capture: float = f32()
    altitude_capture: int = i32()
    time_capture: int = u32()  # 11+21-bit drone time
    body_v: tuple[float, ...] = _array("f", 3)  # mm/s
    delta_phi: float = f32()
    delta_theta: float = f32()
    delta_psi: float = f32()
    gold_defined: int = u32()
    gold_reset: int = u32()
    gold_x: float = f32()
    gold_y: float = f32()

    @property
    def body_velocity_flu(self) -> tuple[float, float, float]:
        """The vision estimate of body velocity in m/s, FLU."""
        vx, vy, vz = self.body_v
        return vx / 1000.0, -vy / 1000.0, -vz / 1000.0


@_layout(14, "vision_perf")
class VisionPerfOption(NavdataOption):
    time_szo: float = f32()
    time_corners: float = f32()
    time_compute: float = f32()
    time_tracking: float = f32()
    time_trans: float = f32()
    time_update: float = f32()
    time_custom: tuple[float, ...] = _array("f", 20)


@_layout(15, "trackers_send")
class TrackersSendOption(NavdataOption):
    locked: tuple[int, ...] = _array("i", 30)
    point: tuple[int, ...] = _array("i", 60)  # 30 screen points, x then y


@_layout(16, "vision_detect")
class VisionDetectOption(NavdataOption):
    nb_detected: int = u32()
    type: tuple[int, ...] = _array("I", 4)
    xc: tuple[int, ...] = _array("I", 4)
    yc: tuple[int, ...] = _array("I", 4)
    width: tuple[int, ...] = _array("I", 4)
    height: tuple[int, ...] = _array("I", 4)
    dist: tuple[int, ...] = _array("I", 4)
    orientation_angle: tuple[float, ...] = _array("f", 4)
    rotation: tuple[float, ...] = _array("f", 36)  # 4 row-major 3×3 matrices
    translation: tuple[float, ...] = _array("f", 12)  # 4 vectors
    camera_source: tuple[int, ...] = _array("I", 4)


@_layout(17, "watchdog")
class WatchdogOption(NavdataOption):
    watchdog: int = u32()


@_layout(18, "adc_data_frame")
class AdcDataFrameOption(NavdataOption):
    version: int = u32()
    data_frame: tuple[int, ...] = _array("B", 32)


@_layout(19, "video_stream")
class VideoStreamOption(NavdataOption):
    quant: int = u8()
    frame_size: int = u32()
    frame_number: int = u32()
    atcmd_ref_seq: int = u32()
    atcmd_mean_ref_gap: int = u32()
    atcmd_var_ref_gap: float = f32()
    atcmd_ref_quality: int = u32()
    out_bitrate: int = u32()
    desired_bitrate: int = u32()
    data: tuple[int, ...] = _array("i", 5)
    tcp_queue_level: int = u32()
    fifo_queue_level: int = u32()


@_layout(20, "games")
class GamesOption(NavdataOption):
    double_tap_counter: int = u32()
    finish_line_counter: int = u32()


@_layout(21, "pressure_raw")
class PressureRawOption(NavdataOption):
    up: int = i32()
    ut: int = i16()
    temperature: int = i32()  # 0.1 °C
    pressure: int = i32()  # Pa

    @property
    def temperature_c(self) -> float:
        return self.temperature / 10.0


@_layout(22, "magneto")
class MagnetoOption(NavdataOption):
    mx: int = i16()
    my: int = i16()
    mz: int = i16()
    magneto_raw: tuple[float, ...] = _array("f", 3)  # mG
    magneto_rectified: tuple[float, ...] = _array("f", 3)
    magneto_offset: tuple[float, ...] = _array("f", 3)
    heading_unwrapped: float = f32()  # deg
    heading_gyro_unwrapped: float = f32()
    heading_fusion_unwrapped: float = f32()
    magneto_calibration_ok: int = u8()
    magneto_state: int = u32()
    magneto_radius: float = f32()
    error_mean: float = f32()
    error_var: float = f32()


@_layout(23, "wind_speed")
class WindSpeedOption(NavdataOption):
    wind_speed: float = f32()  # m/s
    wind_angle: float = f32()  # deg
    wind_compensation_theta: float = f32()
    wind_compensation_phi: float = f32()
    state_x: tuple[float, ...] = _array("f", 6)
    magneto_debug: tuple[float, ...] = _array("f", 3)


@_layout(24, "kalman_pressure")
class KalmanPressureOption(NavdataOption):
    offset_pressure: float = f32()
    est_z: float = f32()
    est_zdot: float = f32()
    est_bias_pwm: float = f32()
    est_biais_pression: float = f32()
    offset_us: float = f32()
    prediction_us: float = f32()
    cov_alt: float = f32()
    cov_pwm: float = f32()
    cov_vitesse: float = f32()
    effet_sol: int = boolean()
    somme_inno: float = f32()
    flag_rejet_us: int = boolean()
    u_multisinus: float = f32()
    gaz_altitude: float = f32()
    flag_multisinus: int = boolean()
    flag_multisinus_debut: int = boolean()


@_layout(25, "hdvideo_stream")
class HdvideoStreamOption(NavdataOption):
    hdvideo_state: int = u32()
    storage_fifo_nb_packets: int = u32()
    storage_fifo_size: int = u32()
    usbkey_size: int = u32()
    usbkey_freespace: int = u32()
    frame_number: int = u32()
    usbkey_remaining_time: int = u32()


@_layout(26, "wifi")
class WifiOption(NavdataOption):
    link_quality: int = u32()


@_layout(27, "zimmu_3000")
class Zimmu3000Option(NavdataOption):
    """SDK 2.0's option 27 (12 bytes); later firmware sends the GPS block under the same tag."""

    vzimmu_lsb: int = i32()
    vzfind: float = f32()


@_layout(27, "gps")
class GpsOption(NavdataOption):
    """Option 27 as firmware ≥ 2.4 with the flight recorder sends it (216 bytes, as in the real capture)."""

    latitude: float = f64()
    longitude: float = f64()
    elevation: float = f64()
    hdop: float = f64()
    data_available: int = i32()
    zero_validated: int = i32()
    wpt_validated: int = i32()
    lat0: float = f64()
    long0: float = f64()
    lat_fused: float = f64()
    long_fused: float = f64()
    gps_state: int = u32()
    x_traj: float = f32()
    x_ref: float = f32()
    y_traj: float = f32()
    y_ref: float = f32()
    theta_p: float = f32()
    phi_p: float = f32()
    theta_i: float = f32()
    phi_i: float = f32()
    theta_d: float = f32()
    phi_d: float = f32()
    vdop: float = f64()
    pdop: float = f64()
    speed: float = f32()
    last_frame_timestamp: int = u32()
    degree: float = f32()
    degree_magnetic: float = f32()
    ehpe: float = f32()
    ehve: float = f32()
    c_n0: float = f32()
    nb_satellites: int = u32()
    channels: tuple[int, ...] = _array("B", 24)  # 12 × (satellite, C/N0)
    is_gps_plugged: int = i32()
    ephemeris_status: int = u32()
    vx_traj: float = f32()
    vy_traj: float = f32()
    firmware_status: int = u32()


@dataclass(frozen=True, slots=True)
class UnknownOption:
    """An option tag the SDK does not define; kept verbatim (and re-encoded verbatim)."""

    tag: int
    payload: bytes

    NAME: ClassVar[str] = "unknown"

    def encode(self) -> bytes:
        return _OPTION_HEADER.pack(self.tag, OPTION_HEADER_SIZE + len(self.payload)) + self.payload

    def as_dict(self) -> dict[str, Any]:
        return {"tag": self.tag, "size": len(self.payload)}


AnyOption: TypeAlias = NavdataOption | UnknownOption

OPTION_NAMES: Final[dict[int, str]] = {tag: cls.NAME for tag, cls in sorted(OPTION_CLASSES.items())}


def _option_class(tag: int, payload_size: int) -> type[NavdataOption] | None:
    if tag == 27 and payload_size == GpsOption.STRUCT.size:
        return GpsOption
    return OPTION_CLASSES.get(tag)


# --- frame conversion: the drone's convention ↔ SPEC §1 FLU ---


@dataclass(frozen=True, slots=True)
class FluState:
    """Attitude (rad) and body-frame velocity (m/s) in FLU, altitude above ground (m)."""

    roll: float
    pitch: float
    yaw: float
    vx: float
    vy: float
    vz: float
    altitude: float


@dataclass(frozen=True, slots=True)
class DroneKinematics:
    """The same quantities as the drone reports them in the demo option (mdeg, mm/s, mm; FRD-style signs)."""

    theta_mdeg: float
    phi_mdeg: float
    psi_mdeg: float
    vx_mmps: float
    vy_mmps: float
    vz_mmps: float
    altitude_mm: int


_MDEG = math.pi / 180_000.0
_MG = 9.80665 / 1000.0  # milli-g → m/s²


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def to_flu(drone: DroneKinematics) -> FluState:
    """The drone's x-forward, y-right, z-down signs → FLU: pitch, yaw, vy and vz flip; roll keeps its sign.

    The drone reports theta positive nose-up and psi positive clockwise from
    above; FLU pitch is positive nose-down and yaw counter-clockwise.
    """
    return FluState(
        roll=drone.phi_mdeg * _MDEG,
        pitch=-drone.theta_mdeg * _MDEG,
        yaw=_wrap(-drone.psi_mdeg * _MDEG),
        vx=drone.vx_mmps / 1000.0,
        vy=-drone.vy_mmps / 1000.0,
        vz=-drone.vz_mmps / 1000.0,
        altitude=drone.altitude_mm / 1000.0,
    )


def from_flu(state: FluState) -> DroneKinematics:
    """Inverse of :func:`to_flu` (the simulator builds its demo option with it)."""
    return DroneKinematics(
        theta_mdeg=-state.pitch / _MDEG,
        phi_mdeg=state.roll / _MDEG,
        psi_mdeg=-_wrap(state.yaw) / _MDEG,
        vx_mmps=state.vx * 1000.0,
        vy_mmps=-state.vy * 1000.0,
        vz_mmps=-state.vz * 1000.0,
        altitude_mm=int(round(state.altitude * 1000.0)),
    )


# --- the packet ---


@dataclass(frozen=True, slots=True)
class Navdata:
    """One parsed navdata packet. ``flu`` and the other SI fields are None when the packet had no demo option."""

    header: int
    state: DroneState
    sequence: int
    vision_flag: int
    options: Mapping[str, AnyOption]
    checksum: int
    received_at: float = 0.0  # monotonic clock of the receiver (s); 0 for parsed files
    flu: FluState | None = None
    ctrl_state: CtrlState | int | None = None
    fly_state: int | None = None  # minor state
    battery_percent: int | None = None
    time_s: float | None = None  # drone clock, from the time option

    @property
    def demo(self) -> DemoOption | None:
        option = self.options.get("demo")
        return option if isinstance(option, DemoOption) else None


def checksum(data: bytes | memoryview) -> int:
    """Unsigned 32-bit sum of the bytes (the SDK's navdata checksum)."""
    return sum(data) & 0xFFFFFFFF


def parse_navdata(packet: bytes | bytearray | memoryview, received_at: float = 0.0) -> Navdata:
    """Decode and verify one packet; raise :class:`NavdataError` naming the first problem found.

    Checks, in order: minimum size, header, every option fitting the packet,
    exact payload size of known options, a checksum option that ends the
    packet, and the checksum itself. A packet passing all of them is
    byte-for-byte what :func:`encode_navdata` would build from the result.
    """
    data = bytes(packet)
    size = len(data)
    if size < HEADER_SIZE + CHECKSUM_OPTION_SIZE:
        raise NavdataError(f"navdata packet of {size} bytes is shorter than header + checksum ({HEADER_SIZE + CHECKSUM_OPTION_SIZE})", "truncated")
    if size > MAX_PACKET:
        raise NavdataError(f"navdata packet of {size} bytes exceeds {MAX_PACKET}", "oversized")
    header, state, sequence, vision_flag = _HEADER.unpack_from(data, 0)
    if header not in (NAVDATA_HEADER, NAVDATA_HEADER_ALT):
        raise NavdataError(f"bad navdata header 0x{header:08x} (expected 0x{NAVDATA_HEADER:08x})", "header")
    options: dict[str, AnyOption] = {}
    offset = HEADER_SIZE
    received_checksum: int | None = None
    while offset + OPTION_HEADER_SIZE <= size:
        tag, option_size = _OPTION_HEADER.unpack_from(data, offset)
        if option_size < OPTION_HEADER_SIZE:
            raise NavdataError(f"option {tag} at byte {offset} has impossible size {option_size}", "option_size")
        end = offset + option_size
        if end > size:
            raise NavdataError(f"option {tag} at byte {offset} (size {option_size}) runs past the packet end ({size})", "truncated")
        if tag == CHECKSUM_TAG:
            if option_size != CHECKSUM_OPTION_SIZE:
                raise NavdataError(f"checksum option has size {option_size}, expected {CHECKSUM_OPTION_SIZE}", "option_size")
            if end != size:
                raise NavdataError(f"{size - end} bytes after the checksum option", "trailing")
            received_checksum = _U32.unpack_from(data, offset + OPTION_HEADER_SIZE)[0]
            expected = checksum(memoryview(data)[:offset])
            if received_checksum != expected:
                raise NavdataError(f"checksum mismatch: packet says 0x{received_checksum:08x}, bytes sum to 0x{expected:08x}", "checksum")
            break
        payload = data[offset + OPTION_HEADER_SIZE:end]
        option_class = _option_class(tag, len(payload))
        option: AnyOption = option_class.decode(payload) if option_class else UnknownOption(tag, payload)
        name = option.NAME if option_class else f"unknown_{tag}"
        if name in options:
            raise NavdataError(f"option {name} appears twice", "duplicate_option")
        options[name] = option
        offset = end
    if received_checksum is None:
        raise NavdataError("navdata packet has no checksum option (truncated?)", "truncated")
    demo = options.get("demo")
    time_option = options.get("time")
    flu = ctrl_state = fly_state = battery = None
    if isinstance(demo, DemoOption):
        flu = to_flu(DroneKinematics(demo.theta, demo.phi, demo.psi, demo.vx, demo.vy, demo.vz, demo.altitude))
        major = demo.major_state
        ctrl_state = CtrlState(major) if major in CtrlState._value2member_map_ else major
        fly_state = demo.minor_state
        battery = demo.vbat_flying_percentage
    return Navdata(
        header=header,
        state=DroneState(state),
        sequence=sequence,
        vision_flag=vision_flag,
        options=options,
        checksum=received_checksum,
        received_at=received_at,
        flu=flu,
        ctrl_state=ctrl_state,
        fly_state=fly_state,
        battery_percent=battery,
        time_s=time_option.seconds if isinstance(time_option, TimeOption) else None,
    )


def encode_navdata(
    state: int,
    sequence: int,
    options: Iterable[AnyOption] = (),
    vision_flag: int = 0,
    header: int = NAVDATA_HEADER,
) -> bytes:
    """Build a packet exactly as the drone does: header, options in the given order, checksum option."""
    try:
        body = bytearray(_HEADER.pack(header, int(state), sequence, vision_flag))
    except struct.error as error:
        raise NavdataError(f"navdata header field out of range: {error}") from None
    for option in options:
        body += option.encode()
    body += _OPTION_HEADER.pack(CHECKSUM_TAG, CHECKSUM_OPTION_SIZE)
    body += _U32.pack(checksum(body[:-OPTION_HEADER_SIZE]))
    return bytes(body)


def demo_from_flu(state: FluState, ctrl_state: CtrlState, battery_percent: int, minor_state: int = 0, num_frames: int = 0) -> DemoOption:
    """A demo option reporting ``state`` in the drone's own units and signs (for the simulator)."""
    drone = from_flu(state)
    return DemoOption(
        ctrl_state=(int(ctrl_state) << 16) | (minor_state & 0xFFFF),
        vbat_flying_percentage=battery_percent,
        theta=drone.theta_mdeg,
        phi=drone.phi_mdeg,
        psi=drone.psi_mdeg,
        altitude=drone.altitude_mm,
        vx=drone.vx_mmps,
        vy=drone.vy_mmps,
        vz=drone.vz_mmps,
        num_frames=num_frames,
    )
