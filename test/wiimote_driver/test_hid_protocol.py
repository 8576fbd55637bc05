"""The Wiimote HID protocol, byte for byte, against the emulated Wiimote."""

import numpy as np
import pytest

from wiimote_driver import hid_protocol as hp
from wiimote_driver.fake_wiimote import FakeWiimote
from wiimote_driver.hid_backend import HidWiimote
from wiimote_driver.hid_transport import find_wiimote_hidraw, TransportDisconnectedError

ENABLE_SEQUENCE_HEX = [
    '1306',                                              # IR pixel clock on, ack requested
    '1a06',                                              # IR logic on, ack requested
    '1604b00030' '01' '08' + '00' * 15,                  # 0x08 -> 0xB00030
    '1604b00000' '09' '020000710100aa0064' + '00' * 7,   # sensitivity block 1 (level 3)
    '1604b0001a' '02' '6303' + '00' * 14,                # sensitivity block 2 (level 3)
    '1604b00033' '01' '03' + '00' * 15,                  # mode 3 = extended
    '1604b00030' '01' '08' + '00' * 15,                  # 0x08 -> 0xB00030 again
    '120633',                                            # continuous reports 0x33, ack
]
DISABLE_SEQUENCE_HEX = ['120230', '1302', '1a02']


class ManualClock:
    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def square_blobs(t):
    return np.array([[100.0, 200.0, 3.0], [900.0, 700.0, 2.0], [512.0, 384.0, 15.0]])


def make_rig(source=square_blobs, **kwargs):
    clock = ManualClock()
    fake = FakeWiimote(source, clock=clock)
    hid = HidWiimote(7, fake, **kwargs)
    return clock, fake, hid


def run(clock, hid, until, step=0.001):
    frames = []
    while clock.t < until - 1e-12:
        clock.t = round(clock.t + step, 9)
        frames += hid.frames_until(clock.t)
    return frames


# ---------------------------------------------------------------- encoders
def test_output_report_bytes():
    assert hp.encode_ir_enable(True).hex() == '1306'
    assert hp.encode_ir_enable(False).hex() == '1302'
    assert hp.encode_ir_enable(True, ack=False, rumble=True).hex() == '1305'
    assert hp.encode_ir_enable2(True).hex() == '1a06'
    assert hp.encode_reporting_mode(0x33).hex() == '120633'
    assert hp.encode_reporting_mode(0x30, continuous=False, ack=False).hex() == '120030'
    report = hp.encode_write_registers(0xB00030, b'\x08')
    assert len(report) == 22
    assert report.hex() == '1604b000300108' + '00' * 15
    with pytest.raises(ValueError):
        hp.encode_write_registers(0xB00000, bytes(17))
    with pytest.raises(ValueError):
        hp.encode_write_registers(0xB00000, b'')


def test_ir_object_bytes_by_hand():
    # x = 600 = 0x258, y = 700 = 0x2bc, size 5: 58 bc (2<<6 | 2<<4 | 5 = 0xa5)
    data = hp.encode_ir_objects([[600, 700, 5]])
    assert data.hex() == '58bca5' + 'ff' * 9
    report = bytes.fromhex('33' '0000' '808098' '58bca5' 'ffffff' '0102f0' 'ffffff')
    decoded = hp.decode_input_report(report)
    assert isinstance(decoded, hp.IrReport)
    # third slot: x = 0x01 | 3<<8 = 769, y = 0x02 | 3<<8 = 770 > 767 -> invalid
    assert decoded.invalid_slots == 1
    np.testing.assert_array_equal(decoded.blobs, [[600, 700, 5]])
    report = bytes.fromhex('33' '0000' '808098' 'ffffff' '000000' 'ff03ff' 'ffffff')
    decoded = hp.decode_input_report(report)
    # slot 2 is x=0, y=0, size 0 (a real blob); slot 3 is not all 0xFF: x = 0xff | 3<<8 = 1023,
    # y = 0x03 | 3<<8 = 771 -> invalid
    np.testing.assert_array_equal(decoded.blobs, [[0, 0, 0]])
    assert decoded.invalid_slots == 1


def test_ack_and_status_decoding():
    ack = hp.decode_input_report(bytes.fromhex('2200001600'))
    assert ack == hp.AckReport(report_id=0x16, error=0, buttons=0)
    status = hp.decode_input_report(hp.encode_status(ir_on=True, battery=0x95))
    assert isinstance(status, hp.StatusReport) and status.ir_on and status.battery == 0x95
    assert isinstance(hp.decode_input_report(bytes.fromhex('300000')), hp.OtherReport)


@pytest.mark.parametrize('data, kind', [
    (b'', 'empty'),
    (bytes.fromhex('3300'), 'short'),
    (bytes.fromhex('33') + bytes(16), 'short'),
    (bytes.fromhex('220000'), 'short'),
    (bytes.fromhex('99') + bytes(21), 'unknown'),
    (bytes.fromhex('13') + bytes(21), 'unknown'),    # an output report id
])
def test_malformed_reports_raise(data, kind):
    with pytest.raises(hp.ReportError) as info:
        hp.decode_input_report(data)
    assert info.value.kind == kind


def test_padded_report_accepted():
    report = hp.encode_ir_report([[1, 2, 3]]) + bytes(4)
    np.testing.assert_array_equal(hp.decode_input_report(report).blobs, [[1, 2, 3]])


# ---------------------------------------------------------------- sequence vs emulator
def test_enable_sequence_byte_for_byte():
    clock, fake, hid = make_rig()
    frames = run(clock, hid, 0.3)
    assert [r.hex() for r in fake.written] == ENABLE_SEQUENCE_HEX
    assert hid.state == 'streaming'
    assert fake.camera_ready and fake.streaming
    assert bytes(fake.registers[0xB00000 + i] for i in range(9)).hex() == '020000710100aa0064'
    assert bytes(fake.registers[0xB0001A + i] for i in range(2)).hex() == '6303'
    assert fake.registers[0xB00033] == 3 and fake.registers[0xB00030] == 8
    assert hid.stats['acks'] == 8
    assert frames, 'no frames after the enable sequence'
    np.testing.assert_array_equal(frames[-1].blobs, square_blobs(0))


def test_each_step_waits_for_its_ack():
    clock, fake, hid = make_rig()
    clock.t = 0.001
    hid.frames_until(clock.t)
    assert [r.hex() for r in fake.written] == ['1306']
    clock.t = 0.003                 # ack arrives after ack_latency_s = 4 ms
    hid.frames_until(clock.t)
    assert len(fake.written) == 1
    clock.t = 0.0051
    hid.frames_until(clock.t)
    assert [r.hex() for r in fake.written] == ['1306', '1a06']


def test_lost_ack_is_retried_after_timeout():
    clock, fake, hid = make_rig(ack_timeout_s=0.05)
    fake.drop_acks(1)
    run(clock, hid, 0.04)
    assert [r.hex() for r in fake.written] == ['1306']
    run(clock, hid, 0.5)
    assert [r.hex() for r in fake.written] == ['1306'] + ENABLE_SEQUENCE_HEX
    assert hid.state == 'streaming'
    assert hid.stats['ack_retries'] + hid.sequence.total_retries == 1


def test_ack_error_exhausts_retries_then_restarts():
    clock, fake, hid = make_rig(ack_timeout_s=0.02, max_retries=2, reconnect_interval_s=0.2)
    fake.error_on_address[hp.REG_IR_MODE] = 0x03
    run(clock, hid, 0.15)
    assert hid.state == 'failed'
    assert hid.stats['sequence_failures'] == 1
    assert hid.stats['ack_errors'] == 3         # first try + 2 retries, all refused
    mode_writes = [r for r in fake.written if r[:5] == bytes.fromhex('1604b00033')]
    assert len(mode_writes) == 3
    assert hid.frames_until(clock.t) == []
    del fake.error_on_address[hp.REG_IR_MODE]
    frames = run(clock, hid, 0.6)
    assert hid.state == 'streaming' and frames
    assert fake.written[-8:] == [bytes.fromhex(h) for h in ENABLE_SEQUENCE_HEX]


def test_ir_reports_at_100_hz_with_receipt_stamps():
    clock, fake, hid = make_rig(nominal_latency_s=0.005)
    frames = run(clock, hid, 2.0)
    stamps = np.array([f.stamp for f in frames])
    arrivals = np.array([f.arrival_time for f in frames])
    np.testing.assert_allclose(stamps, arrivals - 0.005)
    np.testing.assert_allclose(np.diff(stamps), 0.01, atol=1e-9)
    # the fake's frames are captured at k * 10 ms and received latency_s = 5 ms later
    np.testing.assert_allclose(stamps / 0.01, np.round(stamps / 0.01), atol=1e-6)
    assert hid.stats['estimated_drops'] == 0


def test_empty_slots_and_unconfigured_camera_give_no_blobs():
    clock, fake, hid = make_rig(source=lambda t: np.zeros((0, 3)))
    frames = run(clock, hid, 0.3)
    assert frames and all(f.blobs.shape == (0, 3) for f in frames)
    # A device set to 0x33 without the IR enable sequence reports empty slots only.
    clock2 = ManualClock()
    fake2 = FakeWiimote(square_blobs, clock=clock2)
    fake2.open()
    fake2.write(hp.encode_reporting_mode(0x33, ack=False))
    clock2.t = 0.1
    reports = [hp.decode_input_report(d) for d, _ in fake2.read_reports()]
    assert len(reports) >= 9
    assert all(isinstance(r, hp.IrReport) and len(r.blobs) == 0 for r in reports)


def test_malformed_and_short_reports_counted_and_dropped():
    clock, fake, hid = make_rig()
    run(clock, hid, 0.2)
    before = len(run(clock, hid, 0.3))
    fake.inject(b'')
    fake.inject(bytes.fromhex('33000080'))                         # short 0x33
    fake.inject(bytes.fromhex('2200'))                             # short ack
    fake.inject(bytes.fromhex('7f') + bytes(21))                   # unknown id
    fake.inject(bytes.fromhex('33000080809858bca5') + bytes.fromhex('ff') * 9)  # good
    frames = run(clock, hid, 0.4)
    assert hid.stats['rejected_reports'] == 4
    assert hid.stats['rejected_short'] == 2
    assert hid.stats['rejected_empty'] == 1
    assert hid.stats['rejected_unknown'] == 1
    assert hid.state == 'streaming'
    assert len(frames) == before + 1        # 10 regular frames + the injected good one
    assert any(np.array_equal(f.blobs, [[600, 700, 5]]) for f in frames)


def test_disconnect_then_reconnect_reruns_the_sequence():
    clock, fake, hid = make_rig(reconnect_interval_s=0.1)
    assert run(clock, hid, 0.3)
    fake.unplug()
    assert run(clock, hid, 0.5) == []
    assert hid.state == 'disconnected'
    assert hid.stats['disconnects'] == 1
    assert hid.stats['connect_failures'] >= 1
    fake.plug()
    frames = run(clock, hid, 1.0)
    assert hid.state == 'streaming'
    assert hid.stats['reconnects'] == 1
    assert frames and frames[0].arrival_time > 0.5
    assert [r.hex() for r in fake.written] == ENABLE_SEQUENCE_HEX * 2


def test_sleep_switches_the_camera_off_and_silences_at_once():
    clock, fake, hid = make_rig()
    run(clock, hid, 0.3)
    hid.set_enabled(False, clock.t)
    # the first report of the disable sequence goes out with the command
    assert [r.hex() for r in fake.written] == ENABLE_SEQUENCE_HEX + DISABLE_SEQUENCE_HEX[:1]
    frames = run(clock, hid, 0.6)
    assert frames == []
    assert [r.hex() for r in fake.written] == ENABLE_SEQUENCE_HEX + DISABLE_SEQUENCE_HEX
    assert hid.state == 'asleep'
    assert not fake.ir_clock and not fake.ir_logic and not fake.streaming
    # wake again: the full enable sequence, then frames
    hid.set_enabled(True, clock.t)
    frames = run(clock, hid, 0.9)
    assert hid.state == 'streaming' and frames
    assert [r.hex() for r in fake.written[-8:]] == ENABLE_SEQUENCE_HEX


def test_start_asleep_sends_camera_off():
    clock, fake, hid = make_rig(enabled=False)
    assert run(clock, hid, 0.2) == []
    assert [r.hex() for r in fake.written] == DISABLE_SEQUENCE_HEX
    assert hid.state == 'asleep'


def test_unsolicited_status_makes_driver_reset_the_mode():
    clock, fake, hid = make_rig()
    run(clock, hid, 0.2)
    fake.inject(hp.encode_status(ir_on=True))
    run(clock, hid, 0.25)
    assert hid.stats['mode_resent'] == 1
    assert fake.written[-1].hex() == '120433'


def test_write_after_unplug_raises():
    fake = FakeWiimote(square_blobs, clock=ManualClock())
    fake.open()
    fake.unplug()
    with pytest.raises(TransportDisconnectedError):
        fake.write(b'\x15\x00')
    with pytest.raises(OSError):
        fake.open()


def test_find_wiimote_hidraw(tmp_path):
    for name, uevent in [
        ('hidraw0', 'HID_ID=0003:0000046D:0000C52B\nHID_NAME=Logitech USB Receiver\n'),
        ('hidraw3', 'HID_ID=0005:0000057E:00000306\nHID_NAME=Nintendo RVL-CNT-01\n'),
        ('hidraw5', 'HID_ID=0005:0000057E:00000330\nHID_NAME=Nintendo RVL-CNT-01-TR\n'),
    ]:
        (tmp_path / name / 'device').mkdir(parents=True)
        (tmp_path / name / 'device' / 'uevent').write_text(uevent)
    assert find_wiimote_hidraw(tmp_path) == ['/dev/hidraw3', '/dev/hidraw5']
    assert find_wiimote_hidraw(tmp_path / 'missing') == []
