"""The host build of the board firmware, loaded through ctypes.

:func:`build_firmware` compiles ``firmware/`` (the same C logic that runs on the PIC16F877,
on simulated hardware) into ``firmware/build/libfastmap_fw.so`` with gcc, only when a
source is newer than the library. :class:`FirmwareBoard` is one simulated board: feed it
USB bytes, advance time in 100 us ticks, set what its sensors see, read its replies and
its potentiometer outputs. The fake USB bus (:mod:`.usb_bus`) puts these boards
behind 0403:6001 devices.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import threading
from pathlib import Path

from fastmap_cli import atomic
from fastmap_cli.paths import ROOT

FIRMWARE_DIR = ROOT / "firmware"
LIB_NAME = "libfastmap_fw.so"
SOURCES = (
    "sensor_board/sensor_logic.c",
    "motor_board/motor_logic.c",
    "host/hal_host.c",
    "host/fw_api.c",
)
CFLAGS = ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared")

SENSOR = 0
MOTOR = 1
TICK_S = 1e-4  # one firmware interrupt tick

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None


class FirmwareBuildError(RuntimeError):
    """The host build of the firmware failed (compiler missing or a compile error)."""


def _inputs() -> list[Path]:
    files = [FIRMWARE_DIR / s for s in SOURCES]
    for sub in ("common", "sensor_board", "motor_board", "host"):
        files += sorted((FIRMWARE_DIR / sub).glob("*.h"))
    return files


def build_firmware(out_dir: str | os.PathLike | None = None, *, force: bool = False) -> Path:
    """Compile the host firmware library if it is missing or stale; return its path."""
    out = Path(out_dir) if out_dir is not None else FIRMWARE_DIR / "build"
    lib = out / LIB_NAME
    inputs = _inputs()
    if not force and lib.exists() and all(lib.stat().st_mtime >= f.stat().st_mtime for f in inputs):
        return lib
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise FirmwareBuildError("no C compiler (gcc) found to build the host firmware")
    out.mkdir(parents=True, exist_ok=True)
    with atomic.replacing(lib) as tmp:  # a concurrent loader sees the old or the new library
        cmd = [cc, *CFLAGS, "-o", str(tmp), *(str(FIRMWARE_DIR / s) for s in SOURCES)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FirmwareBuildError(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    return lib


def load_firmware() -> ctypes.CDLL:
    """The host firmware library (built on first use), with its C signatures declared."""
    global _lib
    with _lock:
        if _lib is None:
            lib = ctypes.CDLL(str(build_firmware()))
            P, U8P, INT = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8), ctypes.c_int
            U32, U64 = ctypes.c_uint32, ctypes.c_uint64
            sigs = {
                "fw_create": (P, [INT, INT]),
                "fw_boot": (None, [P]),
                "fw_destroy": (None, [P]),
                "fw_kind": (INT, [P]),
                "fw_run": (None, [P, U32]),
                "fw_now_ticks": (U64, [P]),
                "fw_usb_write": (INT, [P, U8P, INT]),
                "fw_usb_read": (INT, [P, U8P, INT]),
                "fw_usb_pending": (INT, [P]),
                "fw_tx_overflow": (U32, [P]),
                "fw_set_adc": (None, [P, INT, INT]),
                "fw_set_echo_us": (None, [P, INT, INT]),
                "fw_trigger_count": (U32, [P, INT]),
                "fw_trigger_log": (INT, [P, U8P, ctypes.POINTER(ctypes.c_uint64), INT]),
                "fw_pot": (INT, [P, INT]),
                "fw_pot_latches": (U32, [P]),
            }
            for name, (res, args) in sigs.items():
                fn = getattr(lib, name)
                fn.restype = res
                fn.argtypes = args
            _lib = lib
        return _lib


class FirmwareBoard:
    """One simulated DLP-245PB running the real board logic.

    ``kind`` is ``"sensor"`` or ``"motor"``. With ``boot=False`` the board is powered but
    its program has not started (the AD7376 pots sit at their power-up code 0 = full speed).
    Time advances only through :meth:`run` (ticks of 100 us) or :meth:`run_to`.
    """

    def __init__(self, kind: str, *, boot: bool = True):
        if kind not in ("sensor", "motor"):
            raise ValueError(f"kind must be 'sensor' or 'motor', not {kind!r}")
        self.kind = kind
        self._lib = load_firmware()
        self._dev = self._lib.fw_create(SENSOR if kind == "sensor" else MOTOR, 1 if boot else 0)
        if not self._dev:
            raise MemoryError("fw_create failed")

    def boot(self) -> None:
        self._lib.fw_boot(self._dev)

    def close(self) -> None:
        if self._dev:
            self._lib.fw_destroy(self._dev)
            self._dev = None

    def __del__(self):  # the C side is a plain calloc
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # time
    @property
    def ticks(self) -> int:
        """100 us ticks since power-up."""
        return int(self._lib.fw_now_ticks(self._dev))

    @property
    def seconds(self) -> float:
        return self.ticks * TICK_S

    def run(self, ticks: int) -> None:
        """Advance ``ticks`` interrupts (100 us each), running the main loop in between."""
        while ticks > 0:
            n = min(int(ticks), 1 << 30)
            self._lib.fw_run(self._dev, n)
            ticks -= n

    def run_seconds(self, seconds: float) -> None:
        self.run(int(round(seconds / TICK_S)))

    def run_to(self, seconds: float) -> None:
        """Advance to ``seconds`` since power-up (no-op if already there)."""
        target = int(seconds / TICK_S)
        if target > self.ticks:
            self.run(target - self.ticks)

    # USB FIFO
    def write(self, data: bytes) -> int:
        """Bytes from the laptop; returns how many the FIFO took (the rest would wait)."""
        buf = (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(bytes(data) or b"\0")
        return int(self._lib.fw_usb_write(self._dev, buf, len(data)))

    def read(self, max_bytes: int = 4096) -> bytes:
        """Bytes the board has sent to the laptop (and removes them)."""
        buf = (ctypes.c_uint8 * max_bytes)()
        n = self._lib.fw_usb_read(self._dev, buf, max_bytes)
        return bytes(buf[:n])

    @property
    def pending(self) -> int:
        return int(self._lib.fw_usb_pending(self._dev))

    @property
    def tx_overflow(self) -> int:
        return int(self._lib.fw_tx_overflow(self._dev))

    # simulated sensors
    def set_adc(self, channel: int, value: int) -> None:
        """The voltage an IR sensor puts on A/D channel ``channel``, as a 10-bit code."""
        self._lib.fw_set_adc(self._dev, int(channel), int(value))

    def set_echo_us(self, sonar: int, width_us: int) -> None:
        """What sonar ``sonar`` hears: echo width in us (>0), 0 = nothing (36 ms time-out), <0 = no sensor."""
        self._lib.fw_set_echo_us(self._dev, int(sonar), int(width_us))

    def trigger_count(self, sonar: int) -> int:
        return int(self._lib.fw_trigger_count(self._dev, int(sonar)))

    def take_trigger_log(self, max_events: int = 512) -> list[tuple[int, int]]:
        """``[(sonar, tick), ...]`` of the bursts fired since the last call (at most 512 kept)."""
        sonar = (ctypes.c_uint8 * max_events)()
        tick = (ctypes.c_uint64 * max_events)()
        n = self._lib.fw_trigger_log(self._dev, sonar, tick, max_events)
        return [(int(sonar[i]), int(tick[i])) for i in range(n)]

    # potentiometers
    def pots(self) -> tuple[int, int, int]:
        """The codes the three AD7376 output now (what the motor controllers see)."""
        return tuple(int(self._lib.fw_pot(self._dev, i)) for i in range(3))  # type: ignore[return-value]

    @property
    def pot_latches(self) -> int:
        """How many SPI writes the pots have latched."""
        return int(self._lib.fw_pot_latches(self._dev))
