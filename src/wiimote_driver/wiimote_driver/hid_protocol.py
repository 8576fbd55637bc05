"""The Wiimote's HID protocol for the IR camera (ROS-free, pure bytes).

Sources: WiiBrew "Wiimote" (IR Camera, Output/Input reports, Data Reporting),
the Wiimote Project wiki (IR Sensor registers, command status report 0x22), and
the report layouts the Linux hid-wiimote driver and Dolphin use. Bytes below are
as seen on Linux hidraw: the first byte is the report id (the Bluetooth HIDP
transaction header 0xa2 / 0xa1 is added / removed by the kernel).

Output reports used (host -> Wiimote)::

    13 FF            IR camera enable (pixel clock): FF bit 2 (0x04) on, bit 1 (0x02)
                     acknowledge requested, bit 0 rumble
    1a FF            IR camera enable 2 (camera logic), same flag bits
    16 MM AA AA AA SS DD*16   write memory: MM 0x04 = control registers, AA address
                     (big endian), SS size 1..16, data padded with zeros (22 bytes)
    12 TT MM         data reporting mode: TT bit 2 continuous, bit 1 acknowledge;
                     MM the input report to send (0x33 buttons + accel + 12 IR bytes)
    15 00            status request

Input reports used (Wiimote -> host)::

    20 BB BB LF 00 00 VV   status (LF bit 3 = IR camera on); unsolicited after an
                           extension change: reporting mode must be set again
    22 BB BB RR EE         acknowledge output report RR, error code EE (0 = ok)
    33 BB BB AA AA AA I*12 buttons, accelerometer, 4 x 3-byte extended IR objects

Extended IR object (3 bytes)::

    X[7:0]  Y[7:0]  Y[9:8]<<6 | X[9:8]<<4 | S[3:0]      X 0..1023, Y 0..767, size 0..15

An empty slot is 0xFF 0xFF 0xFF.

The IR enable sequence (WiiBrew "IR Camera", "Initialization"): 0x13 on, 0x1a on,
write 0x08 to 0xB00030, sensitivity block 1 (9 bytes) to 0xB00000, sensitivity
block 2 (2 bytes) to 0xB0001A, mode 3 (extended) to 0xB00033, 0x08 to 0xB00030
again, then reporting mode 0x33. Every step waits for its 0x22 acknowledgement
and is re-sent when it does not come in time (``AckedSequence``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

# ---------------------------------------------------------------- report ids
OUT_LEDS = 0x11
OUT_REPORTING_MODE = 0x12
OUT_IR_ENABLE = 0x13
OUT_STATUS_REQUEST = 0x15
OUT_WRITE_MEMORY = 0x16
OUT_IR_ENABLE2 = 0x1A

IN_STATUS = 0x20
IN_READ_DATA = 0x21
IN_ACK = 0x22
IN_BUTTONS = 0x30
IN_BUTTONS_ACCEL = 0x31
IN_BUTTONS_ACCEL_IR12 = 0x33

#: Length (bytes, report id included) of each input report the Wiimote can send.
INPUT_REPORT_LENGTHS = {
    0x20: 7, 0x21: 22, 0x22: 5, 0x30: 3, 0x31: 6, 0x32: 11, 0x33: 18, 0x34: 22, 0x35: 22,
    0x36: 22, 0x37: 22, 0x3D: 22, 0x3E: 22, 0x3F: 22,
}

# ---------------------------------------------------------------- flags, registers
FLAG_RUMBLE = 0x01
FLAG_ACK = 0x02
FLAG_ENABLE = 0x04          # 0x13 / 0x1a: on; 0x12: continuous reporting
MEMORY_REGISTERS = 0x04     # first byte of 0x16: control-register space

REG_IR_CONTROL = 0xB00030
REG_IR_SENSITIVITY_1 = 0xB00000
REG_IR_SENSITIVITY_2 = 0xB0001A
REG_IR_MODE = 0xB00033
IR_CONTROL_ENABLE = 0x08
IR_MODE_BASIC = 1
IR_MODE_EXTENDED = 3
IR_MODE_FULL = 5

STATUS_FLAG_IR_ON = 0x08

#: Sensitivity blocks (block 1: 9 bytes at 0xB00000, block 2: 2 bytes at 0xB0001A).
#: Levels 1-5 are the Wii's (WiiBrew); 6 is marcan's "max sensitivity" setting.
SENSITIVITY_BLOCKS: dict[int, tuple[bytes, bytes]] = {
    1: (bytes.fromhex('0200007101006400fe'), bytes.fromhex('fd05')),
    2: (bytes.fromhex('0200007101009600b4'), bytes.fromhex('b304')),
    3: (bytes.fromhex('020000710100aa0064'), bytes.fromhex('6303')),
    4: (bytes.fromhex('020000710100c80036'), bytes.fromhex('3503')),
    5: (bytes.fromhex('070000710100720020'), bytes.fromhex('1f03')),
    6: (bytes.fromhex('0000000000009000c0'), bytes.fromhex('4000')),
}
DEFAULT_SENSITIVITY = 3

IR_OBJECT_BYTES = 3
IR_SLOTS = 4
IR_MAX_X = 1023
IR_MAX_Y = 767


class ReportError(ValueError):
    """An input report is malformed; ``kind`` is 'empty', 'short', 'unknown' or 'invalid'."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


# ---------------------------------------------------------------- encoders (host -> device)
def _flags(on: bool, ack: bool, rumble: bool) -> int:
    return (FLAG_ENABLE if on else 0) | (FLAG_ACK if ack else 0) | (FLAG_RUMBLE if rumble else 0)


def encode_ir_enable(on: bool, *, ack: bool = True, rumble: bool = False) -> bytes:
    """Output report 0x13 (IR pixel clock) switching the camera on or off."""
    return bytes([OUT_IR_ENABLE, _flags(on, ack, rumble)])


def encode_ir_enable2(on: bool, *, ack: bool = True, rumble: bool = False) -> bytes:
    """Output report 0x1a (IR camera logic) switching the camera on or off."""
    return bytes([OUT_IR_ENABLE2, _flags(on, ack, rumble)])


def encode_write_registers(address: int, data: bytes, *, rumble: bool = False) -> bytes:
    """Output report 0x16 writing 1..16 bytes to the control registers at ``address``."""
    data = bytes(data)
    if not 1 <= len(data) <= 16:
        raise ValueError(f'a register write carries 1..16 bytes, got {len(data)}')
    if not 0 <= address <= 0xFFFFFF:
        raise ValueError(f'register address {address:#x} does not fit in 24 bits')
    head = bytes([OUT_WRITE_MEMORY, MEMORY_REGISTERS | (FLAG_RUMBLE if rumble else 0),
                  (address >> 16) & 0xFF, (address >> 8) & 0xFF, address & 0xFF, len(data)])
    return head + data + bytes(16 - len(data))


def encode_reporting_mode(mode: int = IN_BUTTONS_ACCEL_IR12, *, continuous: bool = True,
                          ack: bool = True, rumble: bool = False) -> bytes:
    """Output report 0x12 selecting the data report ``mode`` (e.g. 0x33)."""
    return bytes([OUT_REPORTING_MODE, _flags(continuous, ack, rumble), mode & 0xFF])


def encode_status_request(*, rumble: bool = False) -> bytes:
    """Output report 0x15 (the Wiimote answers with input report 0x20)."""
    return bytes([OUT_STATUS_REQUEST, FLAG_RUMBLE if rumble else 0])


# ---------------------------------------------------------------- encoders (device -> host)
def encode_ir_objects(blobs: np.ndarray | Sequence[Sequence[int]]) -> bytes:
    """12 bytes of extended IR data for up to 4 blobs (rows x, y, size; integers).

    Raises ValueError for more than 4 blobs or values out of range
    (x 0..1023, y 0..767, size 0..15). Missing slots are 0xFF 0xFF 0xFF.
    """
    rows = np.asarray(blobs, dtype=float).reshape(-1, 3)
    if len(rows) > IR_SLOTS:
        raise ValueError(f'the Wiimote reports at most 4 blobs, got {len(rows)}')
    out = bytearray(b'\xff' * (IR_SLOTS * IR_OBJECT_BYTES))
    for i, (x, y, s) in enumerate(rows):
        x, y, s = int(round(x)), int(round(y)), int(round(s))
        if not (0 <= x <= IR_MAX_X and 0 <= y <= IR_MAX_Y and 0 <= s <= 15):
            raise ValueError(f'blob ({x}, {y}, {s}) out of range')
        out[3 * i:3 * i + 3] = bytes([x & 0xFF, y & 0xFF,
                                      ((y >> 8) & 3) << 6 | ((x >> 8) & 3) << 4 | s])
    return bytes(out)


def encode_ir_report(blobs: np.ndarray | Sequence[Sequence[int]], *, buttons: int = 0,
                     accel: tuple[int, int, int] = (0x80, 0x80, 0x98)) -> bytes:
    """Input report 0x33 (18 bytes) as the Wiimote sends it."""
    return (bytes([IN_BUTTONS_ACCEL_IR12, (buttons >> 8) & 0xFF, buttons & 0xFF])
            + bytes(a & 0xFF for a in accel) + encode_ir_objects(blobs))


def encode_ack(report_id: int, error: int = 0, *, buttons: int = 0) -> bytes:
    """Input report 0x22 acknowledging output report ``report_id``."""
    return bytes([IN_ACK, (buttons >> 8) & 0xFF, buttons & 0xFF, report_id & 0xFF,
                  error & 0xFF])


def encode_status(*, ir_on: bool, battery: int = 0xC0, buttons: int = 0,
                  leds: int = 0x10) -> bytes:
    """Input report 0x20 (status)."""
    flags = (leds & 0xF0) | (STATUS_FLAG_IR_ON if ir_on else 0)
    return bytes([IN_STATUS, (buttons >> 8) & 0xFF, buttons & 0xFF, flags, 0, 0,
                  battery & 0xFF])


# ---------------------------------------------------------------- decoders
@dataclass(frozen=True)
class AckReport:
    """Input report 0x22: ``report_id`` acknowledged with ``error`` (0 = success)."""

    report_id: int
    error: int
    buttons: int


@dataclass(frozen=True)
class StatusReport:
    """Input report 0x20."""

    buttons: int
    flags: int
    battery: int

    @property
    def ir_on(self) -> bool:
        """The status says the IR camera is on."""
        return bool(self.flags & STATUS_FLAG_IR_ON)


@dataclass(frozen=True)
class IrReport:
    """Input report 0x33: ``blobs`` (K, 3) float64 rows (x px, y px, size), K 0..4."""

    buttons: int
    accel: tuple[int, int, int]
    blobs: np.ndarray
    invalid_slots: int = 0


@dataclass(frozen=True)
class OtherReport:
    """A well-formed input report the driver does not use (e.g. 0x30, 0x21)."""

    report_id: int
    data: bytes = field(repr=False)


InputReport = AckReport | StatusReport | IrReport | OtherReport


def decode_ir_objects(data: bytes) -> tuple[np.ndarray, int]:
    """Decode 12 bytes of extended IR data.

    Returns ((K, 3) float64 rows (x, y, size) of the non-empty slots in slot order,
    number of invalid slots). A slot is empty when its 3 bytes are 0xFF; a slot whose
    y exceeds 767 (impossible on the 1024 x 768 grid) is invalid and dropped.
    Raises ReportError('short') when fewer than 12 bytes are given.
    """
    if len(data) < IR_SLOTS * IR_OBJECT_BYTES:
        raise ReportError('short', f'extended IR data needs 12 bytes, got {len(data)}')
    rows = []
    invalid = 0
    for i in range(IR_SLOTS):
        b0, b1, b2 = data[3 * i], data[3 * i + 1], data[3 * i + 2]
        if b0 == 0xFF and b1 == 0xFF and b2 == 0xFF:
            continue
        x = b0 | ((b2 >> 4) & 0x03) << 8
        y = b1 | ((b2 >> 6) & 0x03) << 8
        if y > IR_MAX_Y:
            invalid += 1
            continue
        rows.append((float(x), float(y), float(b2 & 0x0F)))
    return np.array(rows, dtype=float).reshape(-1, 3), invalid


def decode_input_report(data: bytes) -> InputReport:
    """Decode one input report (report id first).

    Raises ReportError: 'empty' (no bytes), 'unknown' (id not an input report of the
    Wiimote), 'short' (fewer bytes than the report's length). Longer reports are
    accepted (hidraw may pad); the extra bytes are ignored.
    """
    if not data:
        raise ReportError('empty', 'empty input report')
    rid = data[0]
    expected = INPUT_REPORT_LENGTHS.get(rid)
    if expected is None:
        raise ReportError('unknown', f'unknown input report id {rid:#04x}')
    if len(data) < expected:
        raise ReportError('short', f'input report {rid:#04x} has {len(data)} bytes, '
                          f'needs {expected}')
    buttons = (data[1] << 8) | data[2]
    if rid == IN_ACK:
        return AckReport(report_id=data[3], error=data[4], buttons=buttons)
    if rid == IN_STATUS:
        return StatusReport(buttons=buttons, flags=data[3], battery=data[6])
    if rid == IN_BUTTONS_ACCEL_IR12:
        blobs, invalid = decode_ir_objects(data[6:18])
        return IrReport(buttons=buttons, accel=(data[3], data[4], data[5]), blobs=blobs,
                        invalid_slots=invalid)
    return OtherReport(report_id=rid, data=bytes(data))


# ---------------------------------------------------------------- acknowledged sequences
@dataclass(frozen=True)
class Step:
    """One output report of a sequence and the report id whose 0x22 acknowledges it."""

    name: str
    report: bytes
    ack_id: int


def ir_enable_steps(sensitivity: int = DEFAULT_SENSITIVITY,
                    mode: int = IR_MODE_EXTENDED) -> list[Step]:
    """The IR enable sequence (module doc), ending with reporting mode 0x33."""
    if sensitivity not in SENSITIVITY_BLOCKS:
        raise ValueError(f'sensitivity level must be one of {sorted(SENSITIVITY_BLOCKS)}, '
                         f'got {sensitivity!r}')
    block1, block2 = SENSITIVITY_BLOCKS[sensitivity]
    return [
        Step('ir_enable', encode_ir_enable(True), OUT_IR_ENABLE),
        Step('ir_enable2', encode_ir_enable2(True), OUT_IR_ENABLE2),
        Step('control_on', encode_write_registers(REG_IR_CONTROL, bytes([IR_CONTROL_ENABLE])),
             OUT_WRITE_MEMORY),
        Step('sensitivity_1', encode_write_registers(REG_IR_SENSITIVITY_1, block1),
             OUT_WRITE_MEMORY),
        Step('sensitivity_2', encode_write_registers(REG_IR_SENSITIVITY_2, block2),
             OUT_WRITE_MEMORY),
        Step('mode', encode_write_registers(REG_IR_MODE, bytes([mode])), OUT_WRITE_MEMORY),
        Step('control_again', encode_write_registers(REG_IR_CONTROL,
                                                     bytes([IR_CONTROL_ENABLE])),
             OUT_WRITE_MEMORY),
        Step('reporting_mode', encode_reporting_mode(IN_BUTTONS_ACCEL_IR12), OUT_REPORTING_MODE),
    ]


def ir_disable_steps() -> list[Step]:
    """Sleep: back to non-continuous button reports (0x30), then IR camera off (0x13, 0x1a)."""
    return [
        Step('reporting_mode_off', encode_reporting_mode(IN_BUTTONS, continuous=False),
             OUT_REPORTING_MODE),
        Step('ir_enable_off', encode_ir_enable(False), OUT_IR_ENABLE),
        Step('ir_enable2_off', encode_ir_enable2(False), OUT_IR_ENABLE2),
    ]


class AckedSequence:
    """Sends ``steps`` one at a time, each after the previous one was acknowledged.

    Usage: ``out = seq.start(t)``; for every decoded input report ``out += seq.feed(r, t)``;
    periodically ``out += seq.poll(t)``; write every returned report to the device.
    A step not acknowledged within ``ack_timeout_s`` (s), or acknowledged with a
    non-zero error code, is sent again, at most ``max_retries`` times; then the
    sequence is ``failed``. ``state`` is 'idle', 'running', 'done' or 'failed'.
    """

    def __init__(self, steps: Sequence[Step], ack_timeout_s: float = 0.1,
                 max_retries: int = 3) -> None:
        if not steps:
            raise ValueError('an acknowledged sequence needs at least one step')
        self.steps = list(steps)
        self.ack_timeout_s = float(ack_timeout_s)
        self.max_retries = int(max_retries)
        self.state = 'idle'
        self.index = 0
        self.retries = 0
        self.total_retries = 0
        self.ack_errors = 0
        self.started_at = float('nan')
        self.finished_at = float('nan')
        self._sent_at = 0.0
        self._attempts = 0

    @property
    def current(self) -> Step | None:
        """The step waiting for its acknowledgement (None when not running)."""
        return self.steps[self.index] if self.state == 'running' else None

    def start(self, t: float) -> list[bytes]:
        """Begin at time ``t`` (s): returns the first report to send."""
        self.state = 'running'
        self.index = 0
        self.started_at = t
        return self._send(t)

    def _send(self, t: float) -> list[bytes]:
        self._sent_at = t
        self._attempts = 1
        return [self.steps[self.index].report]

    def _retry(self, t: float) -> list[bytes]:
        if self._attempts > self.max_retries:
            self.state = 'failed'
            self.finished_at = t
            return []
        self._attempts += 1
        self.total_retries += 1
        self._sent_at = t
        return [self.steps[self.index].report]

    def feed(self, report: InputReport, t: float) -> list[bytes]:
        """Process one input report; returns the reports to send next (maybe none)."""
        if self.state != 'running' or not isinstance(report, AckReport):
            return []
        step = self.steps[self.index]
        if report.report_id != step.ack_id:
            return []
        if report.error != 0:
            self.ack_errors += 1
            return self._retry(t)
        self.index += 1
        if self.index == len(self.steps):
            self.state = 'done'
            self.finished_at = t
            return []
        return self._send(t)

    def poll(self, t: float) -> list[bytes]:
        """Re-send the current step when its acknowledgement is overdue."""
        if self.state != 'running' or t - self._sent_at < self.ack_timeout_s:
            return []
        return self._retry(t)
