"""The record loop: tick timing, channels, dead reckoning for the controller, clean exits."""

from __future__ import annotations

import jsonschema
import numpy as np
import pytest

from fastmap_cli.devices.controllers import DeadReckoning
from fastmap_cli.devices.record_loop import STOP, record
from fastmap_cli.kinematics import body_velocity_to_pots, integrate_pose, pots_to_body_velocity
from fastmap_cli.log import validate_message
from fastmap_cli.log.schemas import schema_for_topic
from fastmap_cli.robot_description import thesis_robot


class FakeSource:
    """Records what the loop asked for; readings are made up from the clock."""

    def __init__(self, truth=True, fail_at=None):
        self.description = thesis_robot()
        self.t = 0.0
        self.pots = []
        self.stopped = False
        self._truth = truth
        self.fail_at = fail_at

    def clock(self):
        return self.t

    def wait_until(self, t):
        assert t >= self.t - 1e-12, "time went backwards"
        if self.fail_at is not None and t >= self.fail_at:
            raise RuntimeError("board unplugged")
        self.t = t

    def set_pots(self, pots):
        self.pots.append((self.t, tuple(pots)))

    def stop(self):
        self.stopped = True

    def read_ir(self):
        return self.t, [100 + i for i in range(6)]

    def read_us(self):
        return self.t, [50] * 6, [max(0.0, self.t - 0.01)] * 6

    def truth(self):
        return (1.0, 2.0, 0.5) if self._truth else None

    def close(self):
        pass


class ListWriter:
    def __init__(self):
        self.messages = []
        self.closed = False
        self.flushes = 0

    def write(self, topic, t_ns, msg):
        assert not self.closed
        self.messages.append((topic, t_ns, msg))

    def flush(self):
        self.flushes += 1

    def close(self):
        self.closed = True

    def topic(self, name):
        return [(t, m) for topic, t, m in self.messages if topic == name]


class Constant:
    """Drive at one velocity; records the pose estimates it was given."""

    def __init__(self, v=(0.2, 0.0, 0.0), start_pose=(0.0, 0.0, 0.0), stop_after=None):
        self.v = v
        self.start_pose = start_pose
        self.seen = []
        self.stop_after = stop_after

    def command(self, t, pose):
        self.seen.append((t, tuple(pose)))
        if self.stop_after is not None and t >= self.stop_after:
            return None
        return self.v


def test_ticks_and_channels_for_a_fixed_duration():
    src, w = FakeSource(), ListWriter()
    res = record(src, w, Constant(), duration=1.0)
    ir, us, pots, truth = (w.topic(t) for t in ("/ir/adc", "/us/ticks", "/motor/pots", "/truth/pose"))
    assert [m["t"] for _, m in ir] == pytest.approx([k * 0.1 for k in range(11)])
    assert [m["t"] for _, m in pots] == pytest.approx([0.0, 0.3, 0.6, 0.9])
    assert len(us) == len(truth) == 11
    assert res.measure_ticks == 11 and res.motion_ticks == 4 and not res.finished
    for topic, t_ns, msg in w.messages:
        assert t_ns == round(msg["t"] * 1e9)
        validate_message(schema_for_topic(topic), msg)
    assert src.stopped and w.closed


def test_pots_message_has_the_velocity_of_its_codes():
    src, w = FakeSource(), ListWriter()
    record(src, w, Constant((0.1, 0.05, 0.2)), duration=0.3)
    _, msg = w.topic("/motor/pots")[0]
    expected = body_velocity_to_pots((0.1, 0.05, 0.2), src.description)
    assert tuple(msg["pots"]) == expected
    v = pots_to_body_velocity(expected, src.description)
    assert [msg["velocity"][k] for k in ("vx", "vy", "omega")] == pytest.approx(v, abs=1e-8)
    assert src.pots[0] == (0.0, expected)


def test_controller_sees_dead_reckoning_of_commanded_velocities():
    src, w = FakeSource(), ListWriter()
    ctl = Constant((0.2, 0.0, 0.1), start_pose=(1.0, 1.0, 0.0))
    record(src, w, ctl, duration=0.9)
    v = pots_to_body_velocity(body_velocity_to_pots((0.2, 0.0, 0.1), src.description), src.description)
    pose = np.array([1.0, 1.0, 0.0])
    for _t, seen in ctl.seen:
        assert np.allclose(seen, pose, atol=1e-9)
        pose = integrate_pose(pose, v, 0.3)


def test_finished_controller_stops_and_takes_a_last_measurement():
    src, w = FakeSource(), ListWriter()
    res = record(src, w, Constant(stop_after=0.6), duration=10.0)
    assert res.finished
    pots = w.topic("/motor/pots")
    assert tuple(pots[-1][1]["pots"]) == STOP
    assert pots[-1][1]["velocity"] == {"vx": 0.0, "vy": 0.0, "omega": 0.0}
    assert w.topic("/ir/adc")[-1][1]["t"] == pytest.approx(0.6)
    assert src.stopped and w.closed


def test_no_truth_channel_for_a_real_robot():
    src, w = FakeSource(truth=False), ListWriter()
    record(src, w, Constant(), duration=0.5)
    assert w.topic("/truth/pose") == []
    assert len(w.topic("/ir/adc")) == 6


def test_error_mid_run_stops_robot_and_closes_writer():
    src, w = FakeSource(fail_at=0.55), ListWriter()
    with pytest.raises(RuntimeError, match="unplugged"):
        record(src, w, Constant(), duration=5.0)
    assert src.stopped and w.closed
    assert len(w.topic("/ir/adc")) == 6  # 0.0 .. 0.5 were recorded


def test_flush_every_uses_source_time():
    src, w = FakeSource(), ListWriter()
    record(src, w, Constant(), duration=2.0, flush_every=0.5)
    assert w.flushes == 4  # at 0.5, 1.0, 1.5, 2.0


def test_progress_callback():
    seen = []
    record(FakeSource(), ListWriter(), Constant(), duration=0.3, progress=lambda t, r: seen.append(t))
    assert seen == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_dead_reckoning_integrates_piecewise():
    dr = DeadReckoning((0.0, 0.0, 0.0))
    dr.set_velocity((1.0, 0.0, 0.0), 0.0)
    dr.set_velocity((0.0, 1.0, 0.0), 1.0)
    assert np.allclose(dr.advance(2.0), (1.0, 1.0, 0.0))


def test_schema_rejects_a_bad_message():
    with pytest.raises(jsonschema.ValidationError):
        validate_message("fastmap.IrAdc", {"t": 0.0, "adc": [2000]})
