"""An emulated Wiimote behind the ``Transport`` interface (ROS-free).

It behaves the way the real device does for everything the driver uses:

* output reports 0x13 / 0x1a switch the IR pixel clock / camera logic (flag 0x04)
  and are acknowledged with input report 0x22 when flag 0x02 is set;
* 0x16 writes to the control registers (first byte 0x04) are stored and always
  acknowledged (error 0 on success, 0x03 when malformed or when a test asked
  for an error on that address);
* 0x12 selects the data report and continuous reporting (acknowledged on 0x02);
* 0x15 is answered with status 0x20 (bit 3: IR camera on);
* while report 0x33 is selected, one 0x33 report per camera frame at ``rate_hz``
  on the fake's own clock. The IR bytes hold the blobs of ``blob_source`` only
  when the camera is fully configured (0x13 and 0x1a on, 0x08 in 0xB00030 and
  mode 3 in 0xB00033); otherwise every slot is empty (0xFF), as on the device.

Test hooks: ``inject`` (raw, possibly malformed bytes), ``unplug`` / ``plug``
(disconnect; a plugged-in device starts from power-on state), ``drop_acks``
(lose the next N acknowledgements), ``error_on_address`` (acknowledge a write
with an error code), ``written`` (every output report received, in order).
"""

from __future__ import annotations

import errno
import heapq
import math
import time
from typing import Callable

import numpy as np

from lsvls_core.camera import PinholeCamera
from wiimote_driver import hid_protocol as hp
from wiimote_driver.hid_transport import TransportDisconnectedError, TransportError
from wiimote_driver.sim_backend import render_blobs, SimParams, TruthProvider

#: t (s, the fake's clock) -> (K, 3) blob rows (x, y, size).
BlobSource = Callable[[float], np.ndarray]

ACK_ERROR = 0x03


class FakeWiimote:
    """Emulated Wiimote; see the module doc.

    ``clock`` is the time source (s) of both the device and the host receipt
    stamps; tests pass a manual clock. Reports become readable ``latency_s``
    after they are produced (``ack_latency_s`` for replies to output reports).
    """

    def __init__(self, blob_source: BlobSource | None = None, *,
                 clock: Callable[[], float] = time.time, rate_hz: float = 100.0,
                 phase_s: float = 0.0, latency_s: float = 0.005,
                 ack_latency_s: float = 0.004) -> None:
        self.blob_source = blob_source
        self.clock = clock
        self.period_s = 1.0 / rate_hz
        self.phase_s = phase_s
        self.latency_s = latency_s
        self.ack_latency_s = ack_latency_s
        self.present = True
        self._open = False
        self.written: list[bytes] = []
        self.error_on_address: dict[int, int] = {}
        self.acks_to_drop = 0
        self.opens = 0
        self._outbox: list[tuple[float, int, bytes]] = []   # heap (ready time, seq, bytes)
        self._seq = 0
        self._power_on()

    # ------------------------------------------------------------ device state
    def _power_on(self) -> None:
        self.ir_clock = False
        self.ir_logic = False
        self.registers: dict[int, int] = {}
        self.report_mode = hp.IN_BUTTONS
        self.continuous = False
        self._next_frame_k: int | None = None
        self._outbox = []

    @property
    def camera_ready(self) -> bool:
        """The IR camera is on and configured for extended mode."""
        return (self.ir_clock and self.ir_logic
                and self.registers.get(hp.REG_IR_CONTROL) == hp.IR_CONTROL_ENABLE
                and self.registers.get(hp.REG_IR_MODE) == hp.IR_MODE_EXTENDED)

    @property
    def streaming(self) -> bool:
        """The device is sending 0x33 reports."""
        return self.report_mode == hp.IN_BUTTONS_ACCEL_IR12 and self.continuous

    def frame_time(self, k: int) -> float:
        """Capture time (s) of camera frame k on the fake's clock."""
        return self.phase_s + k * self.period_s

    # ------------------------------------------------------------ test hooks
    def inject(self, data: bytes, delay_s: float = 0.0) -> None:
        """Queue raw bytes as an input report, readable after ``delay_s``."""
        self._queue(bytes(data), self.clock() + delay_s)

    def unplug(self) -> None:
        """The device disappears (out of range, battery): reads and writes fail."""
        self.present = False
        self._open = False

    def plug(self) -> None:
        """The device is back, in power-on state (IR camera off, reporting 0x30)."""
        self.present = True
        self._power_on()

    def drop_acks(self, count: int) -> None:
        """Lose the next ``count`` acknowledgements (as on a lossy link)."""
        self.acks_to_drop = count

    # ------------------------------------------------------------ transport interface
    @property
    def is_open(self) -> bool:
        """True when opened and still present."""
        return self._open and self.present

    def open(self) -> None:
        """Open the (emulated) device."""
        if not self.present:
            raise TransportError(errno.ENODEV, 'fake Wiimote not present')
        self._open = True
        self.opens += 1

    def close(self) -> None:
        """Close it."""
        self._open = False

    def _queue(self, data: bytes, ready: float) -> None:
        self._seq += 1
        heapq.heappush(self._outbox, (ready, self._seq, data))

    def _reply(self, data: bytes) -> None:
        self._queue(data, self.clock() + self.ack_latency_s)

    def _ack(self, report_id: int, error: int = 0) -> None:
        if self.acks_to_drop > 0:
            self.acks_to_drop -= 1
            return
        self._reply(hp.encode_ack(report_id, error))

    def write(self, report: bytes) -> None:
        """Receive one output report and react like the device."""
        if not self.is_open:
            raise TransportDisconnectedError(errno.ENODEV, 'fake Wiimote not connected')
        report = bytes(report)
        self.written.append(report)
        if not report:
            return
        rid = report[0]
        flags = report[1] if len(report) > 1 else 0
        if rid in (hp.OUT_IR_ENABLE, hp.OUT_IR_ENABLE2) and len(report) >= 2:
            on = bool(flags & hp.FLAG_ENABLE)
            if rid == hp.OUT_IR_ENABLE:
                self.ir_clock = on
            else:
                self.ir_logic = on
            if flags & hp.FLAG_ACK:
                self._ack(rid)
        elif rid == hp.OUT_WRITE_MEMORY:
            self._write_memory(report)
        elif rid == hp.OUT_REPORTING_MODE and len(report) >= 3:
            was = self.streaming
            self.report_mode = report[2]
            self.continuous = bool(flags & hp.FLAG_ENABLE)
            if self.streaming and not was:
                now = self.clock()
                self._next_frame_k = max(0, math.ceil((now - self.phase_s) / self.period_s))
            if flags & hp.FLAG_ACK:
                self._ack(rid)
        elif rid == hp.OUT_STATUS_REQUEST:
            self._reply(hp.encode_status(ir_on=self.ir_clock and self.ir_logic))

    def _write_memory(self, report: bytes) -> None:
        if len(report) < 22 or not report[1] & hp.MEMORY_REGISTERS:
            self._ack(hp.OUT_WRITE_MEMORY, ACK_ERROR)
            return
        address = (report[2] << 16) | (report[3] << 8) | report[4]
        size = report[5]
        if not 1 <= size <= 16:
            self._ack(hp.OUT_WRITE_MEMORY, ACK_ERROR)
            return
        error = self.error_on_address.get(address, 0)
        if error == 0:
            for i in range(size):
                self.registers[address + i] = report[6 + i]
        self._ack(hp.OUT_WRITE_MEMORY, error)

    def _produce_frames(self, now: float) -> None:
        if not self.streaming or self._next_frame_k is None:
            return
        while self.frame_time(self._next_frame_k) + self.latency_s <= now:
            t = self.frame_time(self._next_frame_k)
            self._next_frame_k += 1
            blobs = np.zeros((0, 3))
            if self.camera_ready and self.blob_source is not None:
                blobs = np.asarray(self.blob_source(t), dtype=float).reshape(-1, 3)
                ok = ((blobs[:, 0] >= 0) & (blobs[:, 0] <= hp.IR_MAX_X)
                      & (blobs[:, 1] >= 0) & (blobs[:, 1] <= hp.IR_MAX_Y))
                blobs = np.clip(blobs[ok][:hp.IR_SLOTS], 0, None)
                blobs[:, 2] = np.minimum(blobs[:, 2], 15)
            self._queue(hp.encode_ir_report(blobs), t + self.latency_s)

    def read_reports(self) -> list[tuple[bytes, float]]:
        """Every report ready by now, stamped with its ready time (host receipt)."""
        if not self.is_open:
            raise TransportDisconnectedError(errno.ENODEV, 'fake Wiimote not connected')
        now = self.clock()
        self._produce_frames(now)
        out = []
        while self._outbox and self._outbox[0][0] <= now:
            ready, _, data = heapq.heappop(self._outbox)
            out.append((data, ready))
        return out


class SimBlobSource:
    """Blob source for ``FakeWiimote`` from the sim backend's image model.

    Returns what ``render_blobs`` gives for the markers of ``truth(t)``; noise is
    seeded by (seed, camera_id, round(t * 1e6)) so a replay is identical.
    """

    def __init__(self, camera: PinholeCamera, truth: TruthProvider,
                 params: SimParams | None = None, seed: int = 0) -> None:
        self.camera = camera
        self.truth = truth
        self.params = params if params is not None else SimParams()
        self.seed = seed

    def __call__(self, t: float) -> np.ndarray:
        """(K, 3) blob rows for capture time t (s)."""
        rng = np.random.default_rng([self.seed, self.camera.camera_id,
                                     int(round(t * 1e6)) & 0xFFFFFFFFFFFF])
        return render_blobs(self.camera, self.truth(t), self.params, rng)
