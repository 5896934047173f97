"""Online mapping (issue 15): `record --slam`, `slam --follow`, the SLAM process beside the recorder.

The SLAM child is a real `python -m fastmap_cli slam --follow ... --from-recorder` process; the
robot is the simulator or the fake boards. What is checked: online == offline bit for bit for
the same seed, a killed SLAM process leaves the recording complete and its result readable,
--follow over a file still being written gives the finished log's result, SIGINT stops both
(motors first), and the one-line errors of the new options.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fastmap_cli.log import LogReader, LogWriter
from fastmap_cli.online.builder import IterationBuilder
from fastmap_cli.paths import ROOT
from fastmap_cli.slam.flat_params import params_from_flat
from tests.cli_runner import run_cli

STOP = [0x40, 0x40, 0x40]
TIMING_KEYS = {"seconds_per_iteration_mean", "seconds_per_iteration_p95", "seconds_total", "jit_seconds",
               "peak_memory_mb", "online", "log"}


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("online")
    code, _, err = run_cli(["record", "-o", d / "sim.mcap", "--sim", "assault", "--duration", "9", "--seed", "4",
                            "-q"])
    assert code == 0, err
    return d / "sim.mcap"


def result_topics(path: Path) -> dict[str, list]:
    """Every message of a result by topic; the stats rows without their wall-clock seconds."""
    r = LogReader(path)
    out: dict[str, list] = {}
    for topic, _, msg in r.messages():
        if topic == "/slam/stats":
            msg = {k: v for k, v in msg.items() if k != "seconds"}
        out.setdefault(topic, []).append(msg)
    return out


def same_metrics(a: dict, b: dict) -> None:
    keys = (set(a) | set(b)) - TIMING_KEYS
    assert {k: a.get(k) for k in keys} == {k: b.get(k) for k in keys}


def slam_children(marker: str) -> list[int]:
    """PIDs of the SLAM processes whose command line names ``marker`` (their output folder)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"--from-recorder" in cmd and any(marker.encode() in c for c in cmd):
            pids.append(int(entry.name))
    return pids


def wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


# -- online == offline ---------------------------------------------------------------------

def test_record_slam_equals_offline_slam_for_the_same_seed(tmp_path):
    log, out = tmp_path / "run.mcap", tmp_path / "online"
    code, _, err = run_cli(["record", "-o", log, "--sim", "assault", "--duration", "6", "--slam", "-n", "80",
                            "--slam-seed", "3", "--slam-output", out])
    assert code == 0, err
    assert "slam: wrote" in err and "behind when the recording ended" in err
    code, _, err = run_cli(["slam", log, "-n", "80", "--seed", "3", "-o", tmp_path / "offline", "-q"])
    assert code == 0, err
    online, offline = result_topics(out / "result.mcap"), result_topics(tmp_path / "offline" / "result.mcap")
    assert len(online["/slam/pose"]) == LogReader(log).counts()["/motor/pots"]   # every motion tick
    assert online == offline
    m_on = json.loads((out / "metrics.json").read_text())
    m_off = json.loads((tmp_path / "offline" / "metrics.json").read_text())
    same_metrics(m_on, m_off)
    on = m_on["online"]
    assert on["lag_from"] == "recorded" and on["late_readings"] == 0 and not on["stopped_early"]
    assert 0 <= on["lag_p50_s"] <= on["lag_p95_s"] <= on["lag_max_s"] and on["iterations_unprocessed"] == 0


def test_a_log_without_a_course_maps_on_its_map_frame_grid_online_and_offline(sim_log, tmp_path):
    # a course-less recording (the robot driven by arrow keys) carries a map_frame record instead
    bare = tmp_path / "bare.mcap"
    r = LogReader(sim_log)
    with LogWriter(bare, metadata={"robot": r.metadata["robot"], "source": r.metadata["source"],
                                   "map_frame": {"world": [-1.0, -1.0, 6.0, 6.0], "start": [0.6, 0.6, 0.0]}}) as w:
        for topic, _, t, data in r.raw_messages():
            w.write_raw(topic, t, data, r.channel_format(topic))
    code, _, err = run_cli(["slam", bare, "-n", "40", "-o", tmp_path / "off", "-q"])
    assert code == 0, err
    code, _, err = run_cli(["slam", "--follow", bare, "-n", "40", "-o", tmp_path / "on", "-q"])
    assert code == 0, err
    assert result_topics(tmp_path / "on" / "result.mcap") == result_topics(tmp_path / "off" / "result.mcap")
    grid = [m for m in result_topics(tmp_path / "off" / "result.mcap")["/slam/map"]][-1]
    assert grid["pose"]["position"]["x"] == pytest.approx(-2.0)   # world x0 - map.margin (1 m)


def test_follow_a_log_written_slowly_gives_the_finished_logs_result(sim_log, tmp_path):
    growing = tmp_path / "growing.mcap"
    r = LogReader(sim_log)
    started = threading.Event()

    def slow_writer():
        with LogWriter(growing, metadata=dict(r.metadata), attachments=dict(r.attachments),
                       attachment_time_ns=0) as w:
            started.set()
            for i, (topic, _, t, data) in enumerate(r.raw_messages()):
                w.write_raw(topic, t, data, r.channel_format(topic))
                if i % 20 == 19:
                    w.flush()  # a chunk at a time, as the recorder's timed flushes
                    time.sleep(0.02)

    writer = threading.Thread(target=slow_writer)
    writer.start()
    started.wait(10)
    code, _, err = run_cli(["slam", "--follow", growing, "-n", "60", "-o", tmp_path / "follow", "-q"])
    writer.join()
    assert code == 0, err
    code, _, err = run_cli(["slam", growing, "-n", "60", "-o", tmp_path / "offline", "-q"])
    assert code == 0, err
    assert result_topics(tmp_path / "follow" / "result.mcap") == result_topics(tmp_path / "offline" / "result.mcap")
    m = json.loads((tmp_path / "follow" / "metrics.json").read_text())
    same_metrics(m, json.loads((tmp_path / "offline" / "metrics.json").read_text()))
    assert m["online"]["lag_from"] == "read" and m["iterations"] == r.counts()["/motor/pots"]


def test_follow_a_recording_in_progress_by_its_final_name(tmp_path):
    """`slam --follow run.mcap` in a second terminal while `record -o run.mcap` writes run.mcap.partial."""
    log = tmp_path / "run.mcap"
    rec = subprocess.Popen([sys.executable, "-m", "fastmap_cli", "record", "-o", str(log), "--sim", "corridor",
                            "--realtime", "--duration", "3", "-q"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (tmp_path / "run.mcap.partial").exists(), 60, "the recording to start")
        code, _, err = run_cli(["slam", "--follow", log, "-n", "40", "-o", tmp_path / "follow", "-q"])
        assert rec.wait(timeout=60) == 0, rec.stderr.read()
    finally:
        if rec.poll() is None:
            rec.kill()
    assert code == 0, err
    code, _, err = run_cli(["slam", log, "-n", "40", "-o", tmp_path / "offline", "-q"])
    assert code == 0, err
    assert result_topics(tmp_path / "follow" / "result.mcap") == result_topics(tmp_path / "offline" / "result.mcap")


# -- crash safety and stopping -------------------------------------------------------------

def test_killing_the_slam_process_leaves_the_recording_complete_and_the_result_readable(tmp_path):
    log, out = tmp_path / "run.mcap", tmp_path / "live"
    rec = subprocess.Popen([sys.executable, "-m", "fastmap_cli", "record", "-o", str(log), "--sim", "assault",
                            "--realtime", "--duration", "5", "--slam", "-n", "50", "--slam-output", str(out), "-q"],
                           cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (out / "metrics.json").exists(), 90, "the first running metrics.json")
        running = json.loads((out / "metrics.json").read_text())
        assert running["complete"] is False and running["iterations"] >= 1 and "lag_p95_s" in running["online"]
        (pid,) = slam_children(str(out))
        os.kill(pid, signal.SIGKILL)
        _, err = rec.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, err
    assert "ended with status -9" in err and "Traceback" not in err
    r = LogReader(log)
    assert not r.damaged and r.counts()["/ir/adc"] == 51   # t = 0 .. 5 s: the recording went on to its end
    result = LogReader(out / "result.mcap")
    poses = result.read_topic("/slam/pose")
    assert result.damaged and len(poses) >= running["iterations"]   # every iteration flushed before the kill
    code, stdout, _ = run_cli(["info", out / "result.mcap"])
    assert "/slam/pose" in stdout


def _record_on_fake_boards(log, seconds, out) -> list[str]:
    return [sys.executable, "-m", "tests.fakes.record_on_fake_boards", "-o", str(log), "--course", "assault",
            "--duration", str(seconds), "--slam", "-n", "50", "--slam-output", str(out)]


def test_sigint_stops_the_recorder_motors_first_then_the_slam_process(tmp_path):
    log, out = tmp_path / "run.mcap", tmp_path / "live"
    proc = subprocess.Popen(_record_on_fake_boards(log, 60, out), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (out / "result.mcap").exists() and slam_children(str(out)), 90, "the SLAM process")
        (child,) = slam_children(str(out))
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    result = json.loads(stdout.strip().splitlines()[-1])
    assert result["code"] == 130 and result["pots"] == STOP, stderr
    assert "Traceback" not in stderr and "Ctrl-C" in stderr
    assert not Path(f"/proc/{child}").exists() or b"zombie" in Path(f"/proc/{child}/status").read_bytes().lower()
    assert not LogReader(log).damaged
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["iterations"] >= 1 and "online" in metrics and "complete" not in metrics  # the final metrics
    assert not LogReader(out / "result.mcap").damaged


def test_record_slam_on_fake_boards_ends_with_the_motors_stopped_and_every_tick_mapped(tmp_path):
    log, out = tmp_path / "run.mcap", tmp_path / "live"
    proc = subprocess.run(_record_on_fake_boards(log, 1.5, out), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["code"] in (None, 0) and result["pots"] == STOP, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["iterations"] == LogReader(log).counts()["/motor/pots"] == 6   # t = 0, 0.3, ..., 1.5
    assert metrics["online"]["iterations_unprocessed"] == 0 and metrics["online"]["late_readings"] == 0
    # the boards' readings are timed by the wall clock: online == offline holds for them too
    code, _, err = run_cli(["slam", log, "-n", "50", "-o", tmp_path / "offline", "-q"])
    assert code == 0, err
    assert result_topics(out / "result.mcap") == result_topics(tmp_path / "offline" / "result.mcap")


# -- the iteration builder -----------------------------------------------------------------

def _events(path: Path):
    r = LogReader(path)
    yield from (("meta", k, v) for k, v in r.metadata.items())
    yield from (("attach", k, v) for k, v in r.attachments.items())
    for i, (topic, t, msg) in enumerate(r.messages()):
        yield ("msg", topic, t, msg, float(i))


def test_iterations_are_made_once_their_readings_are_complete(sim_log):
    b = IterationBuilder(params_from_flat({"particles": 10}), sim_log)
    made_at = []
    for ev in _events(sim_log):
        b.add(ev)
        for it, wall in b.ready():
            made_at.append((it.t0, it.t1, b.us_t[-1] if b.us_t else None, wall))
    b.add(("end", 1e9, "finished"))
    last = b.ready()
    # the log's last measurement is at 9.0 s: the ticks at 8.7 s (it would need 9.1 s) and 9.0 s wait for its end
    assert [it.t0 for it, _ in last] == pytest.approx([8.7, 9.0]) and all(w == 1e9 for _, w in last) and b.done
    for _t0, t1, us_now, _ in made_at:
        assert us_now == pytest.approx(t1 + 0.1)                 # one measurement after the tick's end, not later
    assert len(made_at) + 2 == len(b.pots_t) and b.late_readings == 0


def test_a_reading_older_than_an_iteration_already_made_is_counted_late(sim_log):
    b = IterationBuilder(params_from_flat({"particles": 10}), sim_log)
    events = list(_events(sim_log))
    for ev in events:
        b.add(ev)
        b.ready()
    n_us = len(b.us_st[-1])
    b.add(("msg", "/us/ticks", 0, {"t": 1.0, "ticks": [20] * n_us, "sample_t": [0.5] * n_us}, 0.0))
    b.add(("end", 0.0, "finished"))
    b.ready()
    assert b.late_readings == n_us


def test_motion_ticks_out_of_order_are_refused(sim_log):
    b = IterationBuilder(params_from_flat({"particles": 10}), sim_log)
    for ev in _events(sim_log):
        b.add(ev)
    with pytest.raises(Exception, match="not in time order"):
        b.add(("msg", "/motor/pots", 0, {"t": 0.0, "pots": [64, 64, 64]}, 0.0))


# -- bad options: one line, exit 2 ---------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["slam", "--follow", "{tmp}/missing.mcap", "-o", "{tmp}/o"], "missing.mcap: no such file"),
    (["slam", "--follow", "{log}", "-n", "10,20", "-o", "{tmp}/o"], "--follow: runs one job"),
    (["slam", "{log}", "--view", "-o", "{tmp}/o"], "--view: goes with --follow"),
    (["slam", "--follow", "{log}", "--set", "hierarchy.segment=10", "-o", "{tmp}/o"], "two-level filter"),
    (["record", "-o", "{tmp}/r.mcap", "--sim", "corridor", "--view"], "--view: goes with --slam"),
    (["record", "-o", "{tmp}/r.mcap", "--course", "assault", "--realtime"], "--realtime: paces the simulator"),
])
def test_bad_online_options_are_one_line_errors(sim_log, tmp_path, argv, needle):
    argv = [a.format(tmp=tmp_path, log=sim_log) for a in argv]
    code, _, err = run_cli(argv)
    assert code == 2 and needle in err and "Traceback" not in err, err
    assert len([ln for ln in err.splitlines() if ln.startswith("fastmap: error:")]) == 1


def test_metrics_online_section_of_a_follow_run(sim_log, tmp_path):
    code, _, err = run_cli(["slam", "--follow", sim_log, "-n", "30", "-o", tmp_path / "o"])
    assert code == 0, err
    on = json.loads((tmp_path / "o" / "metrics.json").read_text())["online"]
    assert set(on) >= {"lag_p50_s", "lag_p95_s", "lag_max_s", "iterations_behind_at_end", "late_readings"}
    # a finished file: every iteration is complete at once; all but the last two (see above) were before its end
    n = LogReader(sim_log).counts()["/motor/pots"]
    assert on["iterations_behind_at_end"] == n - 2 and np.isfinite(on["lag_max_s"])
    assert "lag p50" in err


def test_view_without_a_display_saves_a_live_rrd_next_to_the_result(sim_log, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = run_cli(["slam", "--follow", sim_log, "-n", "30", "-o", tmp_path / "o", "--view"])
    assert code == 0, err
    assert "no display, saving to" in err
    assert (tmp_path / "o" / "live.rrd").read_bytes()[:4] == b"RRF2"   # a complete rerun recording
    assert not list((tmp_path / "o").glob(".*.tmp"))


def test_the_map_frame_record_of_a_course_less_recording_matches_its_schema():
    from fastmap_cli.log import validate_message
    from fastmap_cli.slam.inputs import map_frame, map_frame_record

    rec = map_frame_record((0.0, 0.0, 0.0), 15.0)
    validate_message("fastmap.MapFrame", rec)
    frame = map_frame({"map_frame": rec}, "run.mcap")
    assert frame.world == (-7.5, -7.5, 7.5, 7.5) and frame.start == (0.0, 0.0, 0.0)
    with pytest.raises(Exception, match="bad map_frame"):
        map_frame({"map_frame": {"world": [1, 0, 0, 1], "start": [0, 0, 0]}}, "run.mcap")


def test_follow_a_log_whose_writer_died_stops_after_the_idle_timeout_with_what_was_written(sim_log, tmp_path):
    chunked = tmp_path / "chunked.mcap"
    r = LogReader(sim_log)
    with LogWriter(chunked, metadata=dict(r.metadata), attachments=dict(r.attachments)) as w:
        for i, (topic, _, t, data) in enumerate(r.raw_messages()):
            w.write_raw(topic, t, data, r.channel_format(topic))
            if i % 20 == 19:
                w.flush()
    dead = tmp_path / "dead.mcap"
    dead.write_bytes(chunked.read_bytes()[: chunked.stat().st_size // 2])   # no footer: the writer was killed
    code, _, err = run_cli(["slam", "--follow", dead, "-n", "40", "--idle-timeout", "0.3", "-o", tmp_path / "f", "-q"])
    assert code == 0, err
    code, _, err = run_cli(["slam", dead, "-n", "40", "-o", tmp_path / "off", "-q"])
    assert code == 0, err
    follow = result_topics(tmp_path / "f" / "result.mcap")
    assert follow == result_topics(tmp_path / "off" / "result.mcap")
    assert 3 < len(follow["/slam/pose"]) < r.counts()["/motor/pots"]


def test_a_laser_log_is_refused_online_with_a_pointer_to_offline(tmp_path):
    b = IterationBuilder(params_from_flat({"particles": 10}), tmp_path / "loop5.mcap")
    b.add(("meta", "robot", {"sensors": [], "wheels": {}, "motion": {"model": "differential"}}))
    with pytest.raises(Exception, match="mapped offline only"):
        b.add(("msg", "/laser/scan", 0, {}, 0.0))


def test_q_ends_a_hand_driven_recording_and_the_slam_process_finishes_every_tick(tmp_path):
    from tests.test_record_teleop import UP, _wait_for, keys_recording

    log, out = tmp_path / "keys.mcap", tmp_path / "live"
    with keys_recording(["-o", str(log), "--sim", "corridor", "--keys", "--speed", "0.1", "--duration", "20",
                         "--slam", "-n", "50", "--slam-output", str(out)], 90, cwd=ROOT) as (proc, master, seen):
        os.write(master, UP)
        time.sleep(1.0)
        os.write(master, b"q")      # stops the robot and ends the recording; the filter then finishes
        proc.wait(timeout=60)
        err = seen + _wait_for(proc.stderr.fileno(), b"recorded", 5)
    assert proc.returncode == 0, err
    r = LogReader(log)
    assert r.read_topic("/motor/pots")[-1][1]["pots"] == STOP
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["iterations"] == r.counts()["/motor/pots"] and not metrics["online"]["stopped_early"]
    assert b"slam: wrote" in err
