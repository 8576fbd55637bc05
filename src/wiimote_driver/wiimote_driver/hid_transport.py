"""HID transports for the Wiimote: the interface, and Linux hidraw (ROS-free).

A transport moves whole HID reports (report id first, as hidraw does) and
stamps every input report with the host time at receipt. ``fake_wiimote``
implements the same interface for tests and bring-up without hardware.

Linux notes: a Wiimote paired over Bluetooth appears as ``/dev/hidrawN``
(vendor 0x057e, product 0x0306 "Nintendo RVL-CNT-01" or 0x0330 "-TR"). The
kernel's hid-wiimote driver also talks to the device; unbind it (or blacklist
the module) so that it does not change the reporting mode behind our back. The
user needs read/write access to the node (udev rule, see docs/wiimote_driver.md).
"""

from __future__ import annotations

from collections import deque
import errno
import os
from pathlib import Path
import select
import threading
import time
from typing import Callable, Protocol

WIIMOTE_VENDOR_ID = 0x057E
WIIMOTE_PRODUCT_IDS = (0x0306, 0x0330)
WIIMOTE_NAME_PREFIX = 'Nintendo RVL-CNT-01'
MAX_REPORT_BYTES = 64


class TransportError(OSError):
    """The device cannot be opened (not present, no permission)."""


class TransportDisconnectedError(TransportError):
    """The device went away while open; ``open`` it again to reconnect."""


class Transport(Protocol):
    """What the hid backend needs from a transport."""

    def open(self) -> None:
        """Open the device; raises TransportError when it is not there."""

    def close(self) -> None:
        """Close the device (idempotent)."""

    @property
    def is_open(self) -> bool:
        """True between a successful ``open`` and ``close`` / a disconnect."""

    def write(self, report: bytes) -> None:
        """Send one output report; raises TransportDisconnectedError."""

    def read_reports(self) -> list[tuple[bytes, float]]:
        """All input reports received so far, as (bytes, host receipt time s); never blocks.

        Raises TransportDisconnectedError when the device has gone away (after
        returning what was received before).
        """


def _parse_uevent(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition('=')
        out[key.strip()] = value.strip()
    return out


def find_wiimote_hidraw(sys_root: str | Path = '/sys/class/hidraw') -> list[str]:
    """Paths ``/dev/hidrawN`` of the Wiimotes the kernel knows, sorted.

    A device matches when its HID_ID has vendor 0x057e and a Wiimote product id,
    or its HID_NAME starts with "Nintendo RVL-CNT-01".
    """
    found = []
    root = Path(sys_root)
    if not root.is_dir():
        return []
    for entry in sorted(root.iterdir()):
        try:
            info = _parse_uevent((entry / 'device' / 'uevent').read_text())
        except OSError:
            continue
        match = info.get('HID_NAME', '').startswith(WIIMOTE_NAME_PREFIX)
        parts = info.get('HID_ID', '').split(':')
        if len(parts) == 3:
            try:
                vendor, product = int(parts[1], 16), int(parts[2], 16)
            except ValueError:
                vendor, product = -1, -1
            match = match or (vendor == WIIMOTE_VENDOR_ID and product in WIIMOTE_PRODUCT_IDS)
        if match:
            found.append(f'/dev/{entry.name}')
    return found


class HidrawTransport:
    """A Wiimote on a Linux hidraw node.

    ``device``: '/dev/hidrawN', or '' to take the first Wiimote ``find_wiimote_hidraw``
    lists at each ``open``. A reader thread blocks in select() and stamps each report
    with ``clock()`` (s) the moment read() returns it, so the stamp does not depend
    on how often the node polls.
    """

    def __init__(self, device: str = '', clock: Callable[[], float] = time.time,
                 sys_root: str | Path = '/sys/class/hidraw') -> None:
        self.device = device
        self.clock = clock
        self.sys_root = sys_root
        self.path = ''
        self._fd: int | None = None
        self._queue: deque[tuple[bytes, float]] = deque()
        self._lock = threading.Lock()
        self._gone = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def is_open(self) -> bool:
        """True while the device is open and present."""
        return self._fd is not None and not self._gone.is_set()

    def open(self) -> None:
        """Open the device node read/write, non-blocking, and start the reader."""
        self.close()
        path = self.device
        if not path:
            candidates = find_wiimote_hidraw(self.sys_root)
            if not candidates:
                raise TransportError(errno.ENODEV, 'no Wiimote hidraw device found')
            path = candidates[0]
        try:
            fd = os.open(path, os.O_RDWR | os.O_NONBLOCK)
        except OSError as exc:
            raise TransportError(exc.errno, f'{path}: {exc.strerror}') from exc
        self.path = path
        self._fd = fd
        self._gone.clear()
        self._stop.clear()
        self._thread = threading.Thread(target=self._reader, name=f'hidraw:{path}',
                                        daemon=True)
        self._thread.start()

    def _reader(self) -> None:
        fd = self._fd
        while not self._stop.is_set() and fd is not None:
            try:
                ready, _, _ = select.select([fd], [], [], 0.05)
                if not ready:
                    continue
                while True:
                    try:
                        data = os.read(fd, MAX_REPORT_BYTES)
                    except BlockingIOError:
                        break
                    stamp = self.clock()
                    if not data:
                        raise OSError(errno.ENODEV, 'end of file')
                    with self._lock:
                        self._queue.append((data, stamp))
            except (OSError, ValueError):
                self._gone.set()
                return

    def close(self) -> None:
        """Stop the reader and close the node."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
        self._fd = None

    def write(self, report: bytes) -> None:
        """Write one output report (report id first)."""
        if self._fd is None or self._gone.is_set():
            raise TransportDisconnectedError(errno.ENODEV, 'device not open')
        try:
            os.write(self._fd, bytes(report))
        except OSError as exc:
            self._gone.set()
            raise TransportDisconnectedError(exc.errno, f'{self.path}: {exc.strerror}') from exc

    def read_reports(self) -> list[tuple[bytes, float]]:
        """Drain the reports the reader thread stamped."""
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
        if not out and self._gone.is_set() and self._fd is not None:
            self.close()
            raise TransportDisconnectedError(errno.ENODEV, f'{self.path}: device went away')
        return out
