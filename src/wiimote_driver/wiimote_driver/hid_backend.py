"""The hid backend: a real (or emulated) Wiimote through a ``Transport`` (ROS-free).

Same frame API as the sim backend: ``set_enabled(enabled, t)`` and
``frames_until(t_now) -> list[Frame]``, called by the node's poll timer.

Connection states (``state``):

* ``disconnected`` -- no device; ``open`` is retried every ``reconnect_interval_s``.
* ``configuring`` -- the IR enable sequence is running (each step acknowledged).
* ``streaming`` -- 0x33 reports arrive and become frames.
* ``sleeping`` -- the disable sequence is running (reporting 0x30, IR camera off).
* ``asleep`` -- IR camera off; nothing is published.
* ``failed`` -- a sequence ran out of retries; it is restarted after
  ``reconnect_interval_s``.

Stamps: ``stamp = host receipt time - nominal_latency_s`` (receipt times come
from the transport, stamped when the report is read from the device). The
capture time is unknown on hardware (``Frame.capture_time`` is NaN).

Going to sleep is immediate on the host side: after ``set_enabled(False)`` no
frame is returned, whatever is still in flight, and the disable sequence is
sent at once.
"""

from __future__ import annotations

from collections import Counter
import math

from wiimote_driver import hid_protocol as hp
from wiimote_driver.hid_transport import Transport, TransportDisconnectedError, TransportError
from wiimote_driver.sim_backend import Frame


class HidWiimote:
    """One Wiimote IR camera over HID (see the module doc).

    Parameters
    ----------
    camera_id : id put into the frames
    transport : HidrawTransport, FakeWiimote, ...
    sensitivity : IR sensitivity level, key of ``hid_protocol.SENSITIVITY_BLOCKS``
    nominal_latency_s : s, subtracted from the receipt time
    ack_timeout_s, max_retries : of each acknowledged step
    reconnect_interval_s : s between attempts to open a missing device / restart a
        failed sequence
    rate_hz : nominal frame rate, for the drop estimate from receipt gaps
    enabled : start awake
    """

    def __init__(self, camera_id: int, transport: Transport, *,
                 sensitivity: int = hp.DEFAULT_SENSITIVITY, nominal_latency_s: float = 0.010,
                 ack_timeout_s: float = 0.1, max_retries: int = 3,
                 reconnect_interval_s: float = 1.0, rate_hz: float = 100.0,
                 enabled: bool = True) -> None:
        hp.ir_enable_steps(sensitivity)  # validates the level
        self.camera_id = camera_id
        self.transport = transport
        self.sensitivity = sensitivity
        self.nominal_latency_s = nominal_latency_s
        self.ack_timeout_s = ack_timeout_s
        self.max_retries = max_retries
        self.reconnect_interval_s = reconnect_interval_s
        self.period_s = 1.0 / rate_hz
        self.enabled = bool(enabled)
        self.state = 'disconnected'
        self.stats: Counter[str] = Counter()
        self.sequence: hp.AckedSequence | None = None
        self.last_error = ''
        self._next_attempt = -math.inf
        self._ever_connected = False
        self._frame_index = 0
        self._last_ir_rx = math.nan

    # ------------------------------------------------------------ commands
    def set_enabled(self, enabled: bool, t: float) -> None:
        """Wake (IR enable sequence) or sleep (IR camera off) at time ``t`` (s)."""
        enabled = bool(enabled)
        if enabled == self.enabled:
            return
        self.enabled = enabled
        if self.transport.is_open and self.state not in ('disconnected',):
            self._start_sequence(t)

    def _start_sequence(self, t: float) -> None:
        steps = hp.ir_enable_steps(self.sensitivity) if self.enabled else hp.ir_disable_steps()
        self._account_sequence()
        self.sequence = hp.AckedSequence(steps, self.ack_timeout_s, self.max_retries)
        self.state = 'configuring' if self.enabled else 'sleeping'
        self._last_ir_rx = math.nan
        self._write(self.sequence.start(t))

    def _account_sequence(self) -> None:
        if self.sequence is not None:
            self.stats['ack_retries'] += self.sequence.total_retries
            self.stats['ack_errors'] += self.sequence.ack_errors
            self.sequence.total_retries = 0
            self.sequence.ack_errors = 0

    # ------------------------------------------------------------ transport
    def _write(self, reports: list[bytes]) -> None:
        for report in reports:
            self.transport.write(report)
            self.stats['reports_sent'] += 1

    def _disconnected(self, t: float, reason: str) -> None:
        if self.state != 'disconnected':
            self.stats['disconnects'] += 1
        self.last_error = reason
        self.state = 'disconnected'
        self._account_sequence()
        self.sequence = None
        self._next_attempt = t + self.reconnect_interval_s
        try:
            self.transport.close()
        except OSError:
            pass

    def _try_connect(self, t: float) -> None:
        if t < self._next_attempt:
            return
        try:
            self.transport.open()
        except TransportError as exc:
            self.last_error = str(exc)
            self.stats['connect_failures'] += 1
            self._next_attempt = t + self.reconnect_interval_s
            return
        if self._ever_connected:
            self.stats['reconnects'] += 1
        self._ever_connected = True
        self.stats['connects'] += 1
        self._start_sequence(t)

    # ------------------------------------------------------------ polling
    def frames_until(self, t_now: float) -> list[Frame]:
        """Process everything the device sent; return the new frames (in order)."""
        frames: list[Frame] = []
        try:
            self._poll(t_now, frames)
        except TransportDisconnectedError as exc:
            self._disconnected(t_now, str(exc))
        self.stats['frames'] += len(frames)
        return frames

    def _poll(self, t_now: float, frames: list[Frame]) -> None:
        if self.state == 'disconnected' or not self.transport.is_open:
            if self.state != 'disconnected':
                self._disconnected(t_now, 'device closed')
                return
            self._try_connect(t_now)
            if self.state == 'disconnected':
                return
        for data, t_rx in self.transport.read_reports():
            self._handle(data, t_rx, frames)
        seq = self.sequence
        if seq is not None and seq.state == 'running':
            self._write(seq.poll(t_now))
        if seq is not None and seq.state == 'failed':
            self.stats['sequence_failures'] += 1
            self.last_error = (f'no acknowledgement for step {seq.steps[seq.index].name!r} '
                               f'after {self.max_retries} retries')
            self._account_sequence()
            self.sequence = None
            self.state = 'failed'
            self._next_attempt = t_now + self.reconnect_interval_s
        if self.state == 'failed' and t_now >= self._next_attempt:
            self._start_sequence(t_now)

    def _handle(self, data: bytes, t_rx: float, frames: list[Frame]) -> None:
        self.stats['reports_received'] += 1
        try:
            report = hp.decode_input_report(data)
        except hp.ReportError as exc:
            self.stats[f'rejected_{exc.kind}'] += 1
            self.stats['rejected_reports'] += 1
            return
        seq = self.sequence
        if isinstance(report, hp.AckReport):
            self.stats['acks'] += 1
            if seq is not None and seq.state == 'running':
                self._write(seq.feed(report, t_rx))
                if seq.state == 'done':
                    self.state = 'streaming' if self.enabled else 'asleep'
            return
        if isinstance(report, hp.StatusReport):
            self.stats['status_reports'] += 1
            if self.state == 'streaming':
                # An unsolicited status report stops data reporting until the
                # mode is set again (WiiBrew, "Status Reporting").
                self.stats['mode_resent'] += 1
                self._write([hp.encode_reporting_mode(hp.IN_BUTTONS_ACCEL_IR12, ack=False)])
            return
        if not isinstance(report, hp.IrReport):
            self.stats['other_reports'] += 1
            return
        self.stats['ir_reports'] += 1
        self.stats['invalid_slots'] += report.invalid_slots
        accepting = self.enabled and (self.state == 'streaming' or (
            self.state == 'configuring' and seq is not None
            and seq.current is not None and seq.current.name == 'reporting_mode'))
        if not accepting:
            self.stats['discarded_reports'] += 1
            return
        if math.isfinite(self._last_ir_rx):
            gap = t_rx - self._last_ir_rx
            if gap > 1.5 * self.period_s:
                self.stats['estimated_drops'] += int(round(gap / self.period_s)) - 1
        self._last_ir_rx = t_rx
        frames.append(Frame(self.camera_id, self._frame_index, t_rx - self.nominal_latency_s,
                            math.nan, t_rx, report.blobs))
        self._frame_index += 1
