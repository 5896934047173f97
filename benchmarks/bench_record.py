"""Tick-timing jitter of `fastmap record` over fake boards (no hardware).

Runs the real driver stack (Robot -> boards -> pyftdi -> pyusb) against the fake USB
backend with the host-built firmware behind it, through the shared record loop, in wall
time. For each measurement tick it compares when the IR reading was actually taken with the
tick's scheduled time (the thesis's 100 ms grid), and reports lateness and jitter, plus the
round-trip time of one measurement (IR + sonar request). ``--latency-ms`` makes the fake
FT245BM hold replies back like a real latency timer would.

    python benchmarks/bench_record.py --duration 10 --latency-ms 0,1,4
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fastmap_cli.course import load_course
from fastmap_cli.devices.controllers import course_controller
from fastmap_cli.devices.record_loop import record
from fastmap_cli.devices.robot import Robot
from fastmap_cli.log import LogWriter

REPO = Path(__file__).resolve().parents[1]  # the fake boards live in the repo's tests/fakes/


class Timed:
    """Wraps the robot: remembers (scheduled t, actual t) of every measurement."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.scheduled = 0.0
        self.samples: list[tuple[float, float, float]] = []  # (scheduled, taken, round trip)

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def wait_until(self, t):
        self.robot.wait_until(t)
        self.scheduled = t

    def read_ir(self):
        t0 = time.perf_counter()
        t, adc = self.robot.read_ir()
        self._ir = (t, t0)
        return t, adc

    def read_us(self):
        r = self.robot.read_us()
        t, t0 = self._ir
        self.samples.append((self.scheduled, t, time.perf_counter() - t0))
        return r


def run_once(duration: float, latency_ms: float) -> dict:
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from tests.fakes.usb_bus import FakeUsbBus

    bus = FakeUsbBus()
    sensor = bus.add_board("sensor", latency_s=latency_ms / 1000)
    bus.add_board("motor", latency_s=latency_ms / 1000)
    for i in range(6):
        sensor.board.set_adc(i, 200 + 60 * i)
        sensor.board.set_echo_us(i, 2000 + 1500 * i)
    course = load_course("assault")
    with bus.installed(), tempfile.TemporaryDirectory() as tmp:
        robot = Robot.open(description=course.robot)
        timed = Timed(robot)
        try:
            writer = LogWriter(Path(tmp) / "bench.mcap", metadata={"robot": robot.description, "source": {
                "kind": "robot", "course": course.name, "seed": None, "version": "bench"}})
            record(timed, writer, course_controller(course), duration=duration)
        finally:
            robot.close()
    s = np.array(timed.samples)
    late_ms = (s[:, 1] - s[:, 0]) * 1e3
    period_ms = np.diff(s[:, 1]) * 1e3
    return {
        "latency_ms": latency_ms,
        "ticks": len(s),
        "late_mean": float(late_ms.mean()),
        "late_p99": float(np.percentile(late_ms, 99)),
        "late_max": float(late_ms.max()),
        "period_std": float(period_ms.std()),
        "period_min": float(period_ms.min()),
        "period_max": float(period_ms.max()),
        "rtt_mean": float(s[:, 2].mean() * 1e3),
        "rtt_max": float(s[:, 2].max() * 1e3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of recording per run")
    ap.add_argument("--latency-ms", default="0,1,4", help="comma-separated fake FT245BM reply latencies")
    args = ap.parse_args()
    rows = [run_once(args.duration, float(x)) for x in args.latency_ms.split(",")]
    print(f"record loop on fake boards, {args.duration:g} s per run, measurement tick 100 ms")
    head = ("latency", "ticks", "late mean", "late p99", "late max", "period std", "period min..max",
            "IR+US round trip mean/max")
    print(" | ".join(head))
    for r in rows:
        print(f"{r['latency_ms']:5.1f} ms | {r['ticks']:5d} | {r['late_mean']:6.2f} ms | {r['late_p99']:6.2f} ms | "
              f"{r['late_max']:6.2f} ms | {r['period_std']:6.2f} ms | "
              f"{r['period_min']:6.1f}..{r['period_max']:6.1f} ms | "
              f"{r['rtt_mean']:5.2f} / {r['rtt_max']:5.2f} ms")
    print(f"(median over runs of the mean lateness: {statistics.median(r['late_mean'] for r in rows):.2f} ms)")


if __name__ == "__main__":
    main()
