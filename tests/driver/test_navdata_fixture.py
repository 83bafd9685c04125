"""Decode the real AR.Drone 2.0 capture navdata.bin field by field.

The expected values are the ones node-ar-drone's own test suite lists for
this very capture (test/unit/navdata/test-parseNavdata.js), an independent
parser of the same bytes.
"""

from __future__ import annotations

import math

import pytest

from drivers.ardrone2.navdata import (
    NAVDATA_HEADER,
    OPTION_NAMES,
    CtrlState,
    DroneState,
    GpsOption,
    Navdata,
    encode_navdata,
    parse_navdata,
)


@pytest.fixture(scope="module")
def raw(fixtures_dir) -> bytes:
    return (fixtures_dir / "navdata.bin").read_bytes()


@pytest.fixture(scope="module")
def nav(raw) -> Navdata:
    return parse_navdata(raw)


def f32(value: float) -> float:
    """The float32 nearest to value, as JavaScript printed it from the same bytes."""
    import struct

    return struct.unpack("<f", struct.pack("<f", value))[0]


def test_header_sequence_and_vision_flag(nav):
    assert nav.header == NAVDATA_HEADER
    assert nav.sequence == 300711
    assert nav.vision_flag == 1


def test_all_32_state_bits(nav):
    expected_set = {
        DroneState.ALTITUDE_CONTROL, DroneState.COMMAND_ACK, DroneState.CAMERA_READY, DroneState.PIC_VERSION_OK,
        DroneState.AT_CODEC_THREAD, DroneState.NAVDATA_THREAD, DroneState.VIDEO_THREAD, DroneState.ACQUISITION_THREAD,
        DroneState.COM_WATCHDOG,
    }
    assert len(DroneState) == 32
    for flag in DroneState:
        assert (flag in nav.state) == (flag in expected_set), flag.name
    assert nav.state.names() == [f.name for f in sorted(expected_set, key=int)]


def test_every_sdk_option_is_present(nav):
    assert list(nav.options) == [OPTION_NAMES[tag] for tag in range(27)] + ["gps"]
    assert len(OPTION_NAMES) == 28


def test_demo_option_raw_and_si(nav):
    demo = nav.demo
    assert demo is not None
    assert demo.major_state == CtrlState.LANDED and nav.ctrl_state is CtrlState.LANDED
    assert demo.minor_state == 0 and nav.fly_state == 0
    assert nav.battery_percent == 50
    assert demo.theta == 2974.0 and demo.phi == 550.0 and demo.psi == 1933.0
    assert demo.altitude == 0
    assert demo.vx == 0.0585307739675045 and demo.vy == -0.8817979097366333 and demo.vz == 0.0
    # SI + FLU: roll = phi, pitch = -theta, yaw = -psi; vy, vz flip
    assert nav.flu.roll == pytest.approx(math.radians(0.550))
    assert nav.flu.pitch == pytest.approx(math.radians(-2.974))
    assert nav.flu.yaw == pytest.approx(math.radians(-1.933))
    assert nav.flu.vx == pytest.approx(0.0585307739675045e-3)
    assert nav.flu.vy == pytest.approx(0.8817979097366333e-3)
    assert nav.flu.altitude == 0.0


def test_time_option(nav):
    assert nav.time_s == pytest.approx(362.979125, abs=1e-9)


def test_raw_measures(nav):
    raw = nav.options["raw_measures"]
    assert raw.raw_accs == (2040, 2036, 2528)
    assert raw.raw_gyros == (-23, 15, 0)
    assert raw.raw_gyros_110 == (0, 0)
    assert raw.vbat_raw == 11686
    assert (raw.us_debut_echo, raw.us_fin_echo, raw.us_association_echo, raw.us_distance_echo) == (0, 0, 3758, 0)
    assert (raw.us_courbe_temps, raw.us_courbe_valeur, raw.us_courbe_ref) == (21423, 0, 120)
    assert (raw.flag_echo_ini, raw.nb_echo, raw.sum_echo) == (1, 1, 3539193)
    assert raw.alt_temp_raw == 243


def test_phys_measures_and_offsets(nav):
    phys = nav.options["phys_measures"]
    assert phys.accs_temp == 45.309303283691406
    assert phys.gyro_temp == 55738
    assert phys.phys_accs == (80.2970962524414, -33.318603515625, -942.5283203125)
    assert phys.phys_gyros == (-0.11236488074064255, 0.06872134655714035, 0.06200997903943062)
    assert (phys.alim3v3, phys.vref_epson, phys.vref_idg) == (0, 0, 0)
    assert nav.options["gyros_offsets"].offset_g == (-0.5329172611236572, 0.1788240224123001, 0.0)
    euler = nav.options["euler_angles"]
    assert (euler.theta_a, euler.phi_a) == (4866.0, 2024.0)
    trims = nav.options["trims"]
    assert (trims.angular_rates_trim_r, trims.euler_angles_trim_theta, trims.euler_angles_trim_phi) == (0.0, 3028.916015625, 1544.318359375)


def test_zero_options(nav):
    for name in ("references", "rc_references", "vision_of", "vision_perf", "trackers_send", "games", "hdvideo_stream"):
        values = nav.options[name].as_dict()
        flat = [x for v in values.values() for x in (v if isinstance(v, list) else [v])]
        assert all(x == 0 for x in flat), name
    pwm = nav.options["pwm"]
    assert pwm.motors == (0, 0, 0, 0) and pwm.sat_motors == (255, 255, 255, 255) and pwm.current_motors == (0, 0, 0, 0)


def test_altitude_and_vision(nav):
    altitude = nav.options["altitude"]
    assert (altitude.altitude_vision, altitude.altitude_vz, altitude.altitude_ref, altitude.altitude_raw) == (243, 0.0, 0, 243)
    assert nav.options["vision_raw"].vision_tx_raw == 1.3266397714614868
    assert nav.options["vision_raw"].vision_ty_raw == -0.7230937480926514
    vision = nav.options["vision"]
    assert vision.vision_state == 2
    assert (vision.theta_capture, vision.phi_capture, vision.psi_capture) == (0.05190306529402733, 0.009620788507163525, 0.033727407455444336)
    assert vision.altitude_capture == 243
    # node-ar-drone prints the capture time in ms: 362.969
    assert (vision.time_capture >> 21) * 1000 + (vision.time_capture & 0x1FFFFF) / 1000 == pytest.approx(362.969)
    assert vision.body_v == (0.05845191329717636, -0.8817280530929565, 0.011505687609314919)
    assert nav.options["vision_detect"].nb_detected == 0


def test_watchdog_video_pressure_magneto(nav):
    assert nav.options["watchdog"].watchdog == 4822
    assert nav.options["adc_data_frame"].version == 0
    video = nav.options["video_stream"]
    assert (video.quant, video.frame_size, video.frame_number) == (0, 4597, 46105)
    pressure = nav.options["pressure_raw"]
    assert (pressure.up, pressure.ut, pressure.temperature, pressure.pressure) == (39148, 32556, 435, 101586)
    magneto = nav.options["magneto"]
    assert (magneto.mx, magneto.my, magneto.mz) == (30, -56, 80)
    assert magneto.magneto_raw == (189.0, -100.8984375, -278.4375)
    assert magneto.magneto_rectified == (145.08058166503906, -84.93736267089844, -287.18157958984375)
    assert magneto.magneto_offset == (29.21237564086914, -13.282999038696289, 0.0)
    assert magneto.heading_gyro_unwrapped == 0.00041322660399600863
    assert magneto.heading_fusion_unwrapped == 1.933355689048767
    assert (magneto.magneto_calibration_ok, magneto.magneto_state) == (1, 2)
    assert magneto.magneto_radius == 387.31146240234375
    assert (magneto.error_mean, magneto.error_var) == (-211.51361083984375, 79.3671875)


def test_wind_kalman_wifi(nav):
    wind = nav.options["wind_speed"]
    assert wind.state_x == (0.05845191329717636, -0.8817280530929565, 0.0, 0.0, 305.5962829589844, -236.80516052246094)
    kalman = nav.options["kalman_pressure"]
    assert kalman.offset_pressure == 101580.0
    assert (kalman.cov_alt, kalman.cov_pwm, kalman.cov_vitesse) == (0.0005193915567360818, 0.6806257367134094, 0.025059189647436142)
    assert kalman.effet_sol == 1 and kalman.flag_rejet_us == 0
    assert nav.options["wifi"].link_quality == 0  # node-ar-drone reports 1 - 0.0


def test_gps_option_27(nav):
    gps = nav.options["gps"]
    assert isinstance(gps, GpsOption)
    assert (gps.latitude, gps.longitude, gps.elevation, gps.hdop) == (34.0905016, -118.2766877, 122.64, 1.0)
    assert (gps.data_available, gps.zero_validated, gps.wpt_validated) == (7, 1, 0)
    assert (gps.lat_fused, gps.long_fused, gps.gps_state) == (34.0904833, -118.2766982, 1)
    assert gps.speed == f32(0.1) and gps.degree == f32(141.01)
    assert gps.nb_satellites == 9
    assert gps.channels[:6] == (10, 26, 5, 21, 8, 27) and gps.channels[-2:] == (138, 0)
    assert (gps.is_gps_plugged, gps.ephemeris_status, gps.firmware_status) == (1, 73, 1)


def test_checksum_and_byte_exact_rebuild(nav, raw):
    assert nav.checksum == sum(raw[:-8]) & 0xFFFFFFFF
    rebuilt = encode_navdata(nav.state, nav.sequence, nav.options.values(), nav.vision_flag, nav.header)
    assert rebuilt == raw


def test_si_flu_views_of_the_sensor_options(nav):
    raw = nav.options["raw_measures"]
    assert raw.battery_v == 11.686 and raw.ultrasound_altitude_m == 0.243
    phys = nav.options["phys_measures"]
    fx, fy, fz = phys.specific_force_flu
    # standing almost level: about +1 g up in FLU; nose-up pitch puts a positive share on x,
    # right-side-down roll a positive share on the left (y) axis
    assert 9.0 < fz < 9.9 and fx > 0 and fy > 0
    p, q, r = phys.angular_rate_flu
    assert p == pytest.approx(math.radians(-0.11236488074064255)) and q == pytest.approx(-math.radians(0.06872134655714035))
    altitude = nav.options["altitude"]
    assert altitude.altitude_vision_m == 0.243 and altitude.altitude_raw_m == 0.243
    vx, vy, vz = nav.options["vision"].body_velocity_flu
    assert vx == pytest.approx(0.05845191329717636e-3) and vy == pytest.approx(0.8817280530929565e-3)
    assert nav.options["pressure_raw"].temperature_c == 43.5
