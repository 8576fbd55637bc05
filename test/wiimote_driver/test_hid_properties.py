"""Property tests of the extended IR decoder and of the hid backend's robustness."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from wiimote_driver import hid_protocol as hp
from wiimote_driver.fake_wiimote import FakeWiimote
from wiimote_driver.hid_backend import HidWiimote

blob = st.tuples(st.integers(0, 1023), st.integers(0, 767), st.integers(0, 15))


@settings(max_examples=500, deadline=None)
@given(st.lists(blob, max_size=4), st.integers(0, 0xFFFF),
       st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255)))
def test_ir_report_round_trip(blobs, buttons, accel):
    report = hp.encode_ir_report(blobs, buttons=buttons, accel=accel)
    assert len(report) == 18
    decoded = hp.decode_input_report(report)
    assert isinstance(decoded, hp.IrReport)
    assert decoded.buttons == buttons and decoded.accel == accel
    assert decoded.invalid_slots == 0
    np.testing.assert_array_equal(decoded.blobs, np.array(blobs, dtype=float).reshape(-1, 3))


@settings(max_examples=1000, deadline=None)
@given(st.binary(max_size=40))
def test_arbitrary_bytes_never_crash_the_decoder(data):
    try:
        report = hp.decode_input_report(data)
    except hp.ReportError as exc:
        assert exc.kind in ('empty', 'short', 'unknown')
        return
    if isinstance(report, hp.IrReport):
        b = report.blobs
        assert b.shape[1] == 3 and len(b) + report.invalid_slots <= 4
        assert ((b[:, 0] >= 0) & (b[:, 0] <= 1023) & (b[:, 1] >= 0) & (b[:, 1] <= 767)
                & (b[:, 2] >= 0) & (b[:, 2] <= 15)).all()


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=12, max_size=12))
def test_ir_objects_reencode(data):
    blobs, invalid = hp.decode_ir_objects(data)
    # What decodes re-encodes to the same slot bytes (empty slots move to the end).
    again, invalid2 = hp.decode_ir_objects(hp.encode_ir_objects(blobs))
    np.testing.assert_array_equal(again, blobs)
    assert invalid2 == 0 and len(blobs) + invalid <= 4


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=30), max_size=20))
def test_backend_survives_garbage(garbage):
    clock = [0.0]
    fake = FakeWiimote(lambda t: np.array([[10.0, 20.0, 1.0]]), clock=lambda: clock[0])
    hid = HidWiimote(1, fake)
    frames = []
    for i in range(150):
        clock[0] = i * 0.002
        if i == 100:
            for g in garbage:
                fake.inject(g)
        frames += hid.frames_until(clock[0])
    assert hid.state == 'streaming'
    assert all(np.isfinite(f.blobs).all() and len(f.blobs) <= 4 for f in frames)
    assert hid.stats['rejected_reports'] <= len(garbage)
