"""VN-100 protocol core: CRC and checksum vectors, register 75, baud, frames, stream parser."""
import math
import random
import struct

import numpy as np
import pytest

from nabi_hw.core import vn100_protocol as vn
from nabi_model.errors import NabiError


def test_crc_check_vector_and_table_agree_with_fast_path():
    assert vn.crc16_xmodem(b"123456789") == 0x31C3
    assert vn.crc16_xmodem_reference(b"123456789") == 0x31C3
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 80)))
        assert vn.crc16_xmodem(data) == vn.crc16_xmodem_reference(data)
    # CRC over a packet including its (big-endian) CRC is 0
    body = b"\x01\x31\x01" + bytes(range(48))
    assert vn.crc16_xmodem(body + struct.pack(">H", vn.crc16_xmodem(body))) == 0


@pytest.mark.parametrize("command, expected", [
    (vn.encode_read_register(5), b"$VNRRG,5*46\r\n"),
    (vn.encode_write_register(5, 9600), b"$VNWRG,5,9600*60\r\n"),
    (vn.encode_write_settings(), b"$VNWNV*57\r\n"),
    (vn.encode_restore_factory(), b"$VNRFS*5F\r\n"),
    (vn.encode_reset(), b"$VNRST*4D\r\n"),
])
def test_ascii_check_vectors(command, expected):
    assert command == expected


def test_parse_ascii_checks_and_skips():
    msg = vn.parse_ascii(b"$VNRRG,5*46\r\n")
    assert msg.command == "RRG" and msg.fields == ("5",)
    assert vn.parse_ascii(b"$VNRRG,05,921600*XX").fields == ("05", "921600")
    body = b"VNRRG,05,115200"
    crc_form = b"$" + body + b"*%04X" % vn.crc16_xmodem(body)
    assert vn.parse_ascii(crc_form).fields == ("05", "115200")
    with pytest.raises(vn.Vn100ChecksumError) as e:
        vn.parse_ascii(b"$VNRRG,5*47\r\n")
    assert e.value.data == b"$VNRRG,5*47\r\n"
    for bad in (b"VNRRG,5*46", b"$VNRRG,5", b"$VNrrg*00", b"$VNRRG*4"):
        with pytest.raises(vn.Vn100FormatError):
            vn.parse_ascii(bad)
    with pytest.raises(ValueError):
        vn.encode_command("RRG", "a*b")


def test_vnerr_decodes_to_typed_error():
    line = b"$VNERR,0C*" + b"%02X" % vn.ascii_checksum(b"VNERR,0C") + b"\r\n"
    err = vn.device_error(vn.parse_ascii(line))
    assert isinstance(err, vn.Vn100DeviceError) and isinstance(err, NabiError)
    assert err.code == vn.Vn100ErrorCode.INSUFFICIENT_BAUD_RATE and err.data == line
    assert vn.device_error(vn.parse_ascii(b"$VNRRG,5*46")) is None
    with pytest.raises(vn.Vn100DeviceError):
        vn.register_reply_values(vn.parse_ascii(line), 5)
    assert vn.Vn100DeviceError(0x42).code == 0x42  # unknown codes survive
    with pytest.raises(vn.Vn100FormatError):
        vn.register_reply_values(vn.parse_ascii(b"$VNRRG,06,0*XX"), 5)


def test_register_75_for_400_and_800_hz():
    c400 = vn.BinaryOutputConfig(rate_hz=400)
    c800 = vn.BinaryOutputConfig(rate_hz=800)
    # divisor from 800 Hz, not 1000; common group; TimeStartup|Quaternion|AngularRate|Accel
    assert c400.register_fields() == ("1", "2", "01", "0131")
    assert c800.register_fields() == ("1", "1", "01", "0131")
    assert c400.command().startswith(b"$VNWRG,75,1,2,01,0131*")
    assert vn.parse_ascii(c800.command()).fields == ("75", "1", "1", "01", "0131")
    assert c400.packet_length == 1 + 1 + 2 + (8 + 16 + 12 + 12) + 2
    assert [vn.rate_divisor(r) for r in (800, 400, 200, 100, 50)] == [1, 2, 4, 8, 16]
    for bad in (1000, 300, 0, -1, math.nan):
        with pytest.raises(ValueError):
            vn.rate_divisor(bad)
    with pytest.raises(ValueError, match="unknown"):
        vn.BinaryOutputConfig(fields=("TimeStartup", "Nope"))
    ypr = vn.BinaryOutputConfig(fields=("TimeStartup", "YawPitchRoll", "Imu"))
    assert ypr.register_fields()[3] == f"{(1 << 0) | (1 << 3) | (1 << 9):04X}"


def test_minimum_baud_and_refusal():
    c800 = vn.BinaryOutputConfig(rate_hz=800)
    c400 = vn.BinaryOutputConfig(rate_hz=400)
    assert vn.minimum_baud(c800.packet_length, 800) == 921600  # protocols.md: 800 Hz needs it
    assert vn.minimum_baud(c400.packet_length, 400) == 460800
    vn.check_baud(921600, c800)
    with pytest.raises(vn.InsufficientBaudError, match="at least 921600") as e:
        vn.check_baud(460800, c800)
    assert e.value.baud == 460800 and e.value.required_bps == 54 * 10 * 800
    big = vn.BinaryOutputConfig(fields=tuple(f.name for f in vn.COMMON_GROUP_FIELDS),
                                rate_hz=800)
    with pytest.raises(vn.InsufficientBaudError, match="fewer fields"):
        vn.check_baud(921600, big)
    with pytest.raises(ValueError):
        vn.check_baud(1_000_000, c400)


def test_baud_search_order():
    order = vn.baud_search_order(921600, last_known=230400)
    assert order[:3] == (230400, 921600, 115200)
    assert sorted(order) == sorted(vn.STANDARD_BAUDS)


def test_binary_round_trip_all_fields():
    names = tuple(f.name for f in vn.COMMON_GROUP_FIELDS)
    table = vn.BinaryFieldTable()
    groups, masks = table.masks_for(names)
    layout = vn.BinaryLayout(groups, masks, table)
    assert layout.payload_length == sum((8, 8, 8, 12, 16, 12, 24, 12, 12, 24, 20, 28, 2, 4, 8))
    values = {"time_startup_ns": 123456789, "quaternion_xyzw": (0.0, 0.5, 0.5, 0.70710677),
              "imu_gyro_rad_per_s": (0.25, -0.5, 1.0), "temperature_c": 21.5,
              "ins_status": 7, "sync_in_count": 42, "delta_theta_deg": (1.0, 2.0, 3.0)}
    pkt = layout.encode(values)
    p = vn.Vn100StreamParser()
    (sample,) = p.feed(pkt)
    assert sample.time_startup_ns == 123456789
    assert sample.quaternion_xyzw == pytest.approx(values["quaternion_xyzw"])
    assert sample.imu_gyro_rad_per_s == (0.25, -0.5, 1.0)
    assert sample.temperature_c == 21.5 and sample.ins_status == 7
    assert sample.sync_in_count == 42 and sample.delta_theta_deg == (1.0, 2.0, 3.0)


def _default_packet(t_ns=1, q=(0.0, 0.0, 0.0, 1.0)):
    return vn.BinaryOutputConfig().layout().encode(
        {"time_startup_ns": t_ns, "quaternion_xyzw": q, "angular_rate_rad_per_s": (0.1, 0.2, 0.3),
         "accel_m_per_s2": (0.0, 0.0, -9.81)})


def test_stream_interleaved_binary_and_ascii_any_chunking():
    pkts = [_default_packet(t) for t in range(1, 4)]
    ymr = b"$VNYMR,+010.000,-002.000,+001.000*XX\r\n"
    err = b"$VNERR,03*72\r\n"
    stream = b"\x00\xfa\x07junk" + pkts[0] + ymr + pkts[1] + err + b"\xfa" + pkts[2]
    for chunk in (1, 3, 11, len(stream)):
        p = vn.Vn100StreamParser()
        events = []
        for k in range(0, len(stream), chunk):
            events += p.feed(stream[k:k + chunk])
        events += p.flush()
        samples = [e for e in events if isinstance(e, vn.Vn100Sample)]
        assert [s.time_startup_ns for s in samples] == [1, 2, 3]
        assert [e.command for e in events if isinstance(e, vn.AsciiMessage)] == ["YMR"]
        assert [e.code for e in events if isinstance(e, vn.Vn100DeviceError)] == [3]
        garbage = [e for e in events if isinstance(e, vn.Vn100ProtocolError)]
        assert all(isinstance(e, vn.Vn100GarbageError) for e in garbage)
        assert sum(len(e.data) for e in garbage) == len(b"\x00\xfa\x07junk") + 1


def test_stream_malformed_classes():
    pkt = _default_packet(5)
    bad = bytearray(pkt)
    bad[20] ^= 0x01
    p = vn.Vn100StreamParser()
    ev = p.feed(bytes(bad) + pkt)
    assert isinstance(ev[0], vn.Vn100CrcError) and isinstance(ev[-1], vn.Vn100Sample)
    # dropped byte: costs that packet only
    ev = p.feed(pkt[:30] + pkt[31:] + pkt) + p.flush()
    assert sum(isinstance(e, vn.Vn100Sample) for e in ev) == 1
    # ascii checksum
    ev = p.feed(b"$VNRRG,5*47\r\n")
    assert isinstance(ev[0], vn.Vn100ChecksumError)
    # ascii cut by a binary packet (lost line end)
    ev = p.feed(b"$VNYMR,1,2,3" + pkt)
    assert isinstance(ev[0], vn.Vn100GarbageError) and isinstance(ev[1], vn.Vn100Sample)
    ev = p.feed(b"$VNYMR,1,2*3" + b"$VNRRG,5*46\r\n")
    assert isinstance(ev[0], vn.Vn100TruncatedError) and ev[1].command == "RRG"
    # truncated at end of input
    assert p.feed(pkt[:20]) == []
    (t,) = p.flush()
    assert isinstance(t, vn.Vn100TruncatedError) and t.data == pkt[:20]
    # unknown group / extension bits are not packets
    ev = p.feed(b"\xfa\x02\x01\x00" + pkt)
    assert isinstance(ev[-1], vn.Vn100Sample)
    ev = p.feed(b"\xfa\x01\x00\x80" + pkt)
    assert isinstance(ev[-1], vn.Vn100Sample)
    # overlong ascii
    ev = p.feed(b"$" + b"A" * 300 + pkt)
    assert isinstance(ev[0], vn.Vn100GarbageError) and isinstance(ev[-1], vn.Vn100Sample)


def _rot(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


R_ENU_NED = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], dtype=float)
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def test_frames_identity_ned_is_yaw_90_enu():
    q = vn.quaternion_ned_frd_to_enu_flu((0.0, 0.0, 0.0, 1.0))  # level, nose north
    s = math.sqrt(0.5)
    assert q == pytest.approx([0.0, 0.0, s, s])  # ENU: nose north is +90 deg yaw


def test_frames_heading_east_is_zero_yaw_enu():
    q = vn.quaternion_ned_frd_to_enu_flu(vn.ypr_deg_to_quaternion_ned_frd((90.0, 0.0, 0.0)))
    assert q == pytest.approx([0.0, 0.0, 0.0, 1.0], abs=1e-12)


def test_frames_nose_up_is_negative_pitch_flu():
    q = vn.quaternion_ned_frd_to_enu_flu(vn.ypr_deg_to_quaternion_ned_frd((90.0, 30.0, 0.0)))
    nose = _rot(q) @ np.array([1.0, 0.0, 0.0])
    assert nose == pytest.approx([math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))])


def test_frames_right_side_down_roll():
    # NED roll +20 deg: right wing down. In ENU/FLU the body's left axis (+y) tilts up.
    q = vn.quaternion_ned_frd_to_enu_flu(vn.ypr_deg_to_quaternion_ned_frd((90.0, 0.0, 20.0)))
    left = _rot(q) @ np.array([0.0, 1.0, 0.0])
    assert left[2] == pytest.approx(math.sin(math.radians(20)))


def test_frames_matrix_cross_check_random():
    rng = np.random.default_rng(3)
    for _ in range(100):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        expected = R_ENU_NED @ _rot(q) @ R_FRD_FLU
        assert _rot(vn.quaternion_ned_frd_to_enu_flu(q)) == pytest.approx(expected, abs=1e-12)
        v = rng.normal(size=3)
        assert vn.vector_frd_to_flu(v) == pytest.approx(R_FRD_FLU @ v)


def test_to_enu_flu_gravity_and_rates():
    sample = vn.Vn100Sample(quaternion_xyzw=(0, 0, 0, 1), angular_rate_rad_per_s=(0.1, 0.2, 0.3),
                            accel_m_per_s2=(0.0, 0.0, -9.81), host_time_ns=5)
    r = vn.to_enu_flu(sample)
    assert r.linear_acceleration_m_per_s2 == pytest.approx([0, 0, 9.81])  # REP-103 at rest
    assert r.angular_velocity_rad_per_s == pytest.approx([0.1, -0.2, -0.3])
    assert r.stamp_ns == 5
    assert vn.to_enu_flu(vn.Vn100Sample(accel_m_per_s2=(0, 0, -9.8))).orientation_xyzw is None
