"""Bytes to and from one DLP-245PB board: its FT245BM FIFO through pyftdi over pyusb.

pyftdi does the FTDI framing (modem status bytes, latency timer, purges); this module only
finds devices, opens one by serial number, and turns pyftdi/pyusb failures into
:class:`TransportError` (with ``unplugged`` set when the device has gone away).

The ``fastmap.usb`` logger traces every byte at DEBUG level (``fastmap --debug`` shows it):
``SERIAL > 02 01`` for a request, ``SERIAL < 96 00 ...`` for what came back.
"""

from __future__ import annotations

import errno
import logging
import time
from dataclasses import dataclass

FTDI_VID = 0x0403
FT245_PID = 0x6001
LATENCY_MS = 1  # FT245BM latency timer: short replies reach the laptop after at most 1 ms
POLL_S = 0.0005  # pause between two empty reads while waiting for a reply

log = logging.getLogger("fastmap.usb")


class TransportError(Exception):
    """A USB failure; ``unplugged`` is True when the device is no longer there."""

    def __init__(self, message: str, *, unplugged: bool = False):
        super().__init__(message)
        self.unplugged = unplugged


@dataclass(frozen=True)
class UsbDeviceInfo:
    serial: str
    description: str
    bus: int | None
    address: int | None


def _unplugged(exc: BaseException) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if getattr(exc, "errno", None) == errno.ENODEV or getattr(exc, "backend_error_code", None) == -4:
            return True
        if "No such device" in str(exc) or "disconnected" in str(exc):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def _error(action: str, exc: BaseException) -> TransportError:
    gone = _unplugged(exc)
    text = "device unplugged" if gone else f"{type(exc).__name__}: {exc}"
    return TransportError(f"{action}: {text}", unplugged=gone)


def list_devices() -> list[UsbDeviceInfo]:
    """Every 0403:6001 device on the USB, sorted by serial number (fresh enumeration)."""
    from pyftdi.usbtools import UsbTools

    try:
        UsbTools.flush_cache()
        found = UsbTools.find_all([(FTDI_VID, FT245_PID)], nocache=True)
    except ValueError as exc:  # pyftdi: "No backend available"
        raise TransportError(f"no USB backend: install libusb-1.0 ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - pyusb raises several types on permission problems
        raise _error("listing USB devices", exc) from None
    infos = {UsbDeviceInfo(d.sn or "", d.description or "", d.bus, d.address) for d, _ in found}
    return sorted(infos, key=lambda i: (i.serial, i.bus or 0, i.address or 0))


class FtdiTransport:
    """An open FT245BM FIFO, addressed by the device's serial number."""

    def __init__(self, serial: str, *, latency_ms: int = LATENCY_MS):
        from pyftdi.ftdi import Ftdi

        self.serial = serial
        self._ftdi = Ftdi()
        try:
            self._ftdi.open(FTDI_VID, FT245_PID, serial=serial)
            self._ftdi.set_latency_timer(latency_ms)
            self._ftdi.purge_buffers()
        except Exception as exc:  # noqa: BLE001 - pyftdi, pyusb and OS errors alike
            self._close_quietly()
            raise _error(f"opening {serial}", exc) from None
        self._open = True

    def _trace(self, arrow: str, data: bytes, note: str = "") -> None:
        if log.isEnabledFor(logging.DEBUG):
            log.debug("%s %s %s%s", self.serial, arrow, data.hex(" ") if data else "nothing", note)

    def write(self, data: bytes) -> None:
        self._trace(">", data)
        try:
            n = self._ftdi.write_data(bytes(data))
        except Exception as exc:  # noqa: BLE001
            raise _error("writing", exc) from None
        if n != len(data):
            raise TransportError(f"writing: only {n} of {len(data)} bytes went out")

    def read_available(self) -> bytes:
        """Whatever the board has sent so far (may be empty); never waits."""
        try:
            data = bytes(self._ftdi.read_data(4096))
        except Exception as exc:  # noqa: BLE001
            raise _error("reading", exc) from None
        if data:
            self._trace("<", data, " (stale)")
        return data

    def read(self, n: int, timeout_s: float) -> bytes:
        """Up to ``n`` bytes, waiting at most ``timeout_s`` for them (short on time-out)."""
        got = bytearray()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                got += self._ftdi.read_data(n - len(got))
            except Exception as exc:  # noqa: BLE001
                raise _error("reading", exc) from None
            if len(got) >= n or time.monotonic() >= deadline:
                self._trace("<", bytes(got), "" if len(got) >= n else f" ({len(got)} of {n} bytes: time-out)")
                return bytes(got)
            time.sleep(POLL_S)

    def drain(self) -> bytes:
        """Read and return everything pending (stale bytes before a new request)."""
        out = bytearray()
        while True:
            chunk = self.read_available()
            if not chunk:
                return bytes(out)
            out += chunk

    def _close_quietly(self) -> None:
        try:
            self._ftdi.close()
        except Exception:  # noqa: BLE001 - closing a vanished device
            pass

    def close(self) -> None:
        if getattr(self, "_open", False):
            self._open = False
            self._close_quietly()
