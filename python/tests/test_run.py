"""`run`: the real-time loop on the simulated device, and Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import hapbrake


def test_half_a_second_on_the_simulated_device(tmp_path):
    log = tmp_path / "run.csv"
    r = hapbrake.run(duration=0.5, log=log, no_rt=True)
    s = r.summary
    assert r.exit_code == 0 and r.error is None
    assert s["exit_reason"] == "completed" and s["state"] == "deactivated"
    assert s["backend"] == "sim" and s["duration_s"] == 0.5 and s["ticks"] == 500
    assert s["log"] == str(log) and s["exit_code"] == 0
    rows = hapbrake.read_log(log)
    assert len(rows["t"]) == s["log_written"] == s["ticks"] - s["log_dropped"]
    assert rows["tick"].tolist() == list(range(len(rows["t"])))
    assert not np.isnan(rows["lateness_us"]).any(), "the loop's timing is logged"
    assert "completed" in r.line


def test_the_summary_has_the_binarys_keys(cli, tmp_path):
    want = json.loads(cli("run", "--duration", "0.2", "--json", "--no-rt").stdout)
    got = hapbrake.run(duration=0.2, no_rt=True).summary
    assert list(got) == list(want)
    for k in ["backend", "config", "overlays", "sets", "controller", "rate_hz", "delta_e_nd", "ve_rate_hz", "duration_s", "ticks", "exit_reason", "state", "exit_code", "error"]:
        assert got[k] == want[k], k


CONFIGS = os.path.join(os.path.dirname(__file__), "..", "..", "configs")


def test_a_described_device_runs_and_logs_its_own_axes(tmp_path):
    # the spatial arm: 3 brakes, 3 task axes; its log has z and q3, no fourth brake
    log = tmp_path / "arm.csv"
    arm = os.path.join(CONFIGS, "spatial.toml")
    r = hapbrake.run(device=arm, lockstep=True, controller="bounded", log=log, no_rt=True)
    s = r.summary
    assert r.exit_code == 0 and s["exit_reason"] == "completed" and s["ticks"] == 3000
    assert s["device_file"] == arm and s["device"]["brakes"] == 3
    rows = hapbrake.read_log(log)
    assert len(rows["t"]) == 3000
    assert not np.isnan(rows["z"]).any() and not np.isnan(rows["q3"]).any()
    assert np.isnan(rows["q4"]).all(), "no fourth brake: empty, not 0"
    # the knob: one axis, one brake; y and q2 empty
    knob = hapbrake.run(device=os.path.join(CONFIGS, "knob.toml"), lockstep=True,
                        log=tmp_path / "knob.csv", no_rt=True)
    rows = hapbrake.read_log(tmp_path / "knob.csv")
    assert knob.exit_code == 0 and "z" not in rows
    assert np.isnan(rows["y"]).all() and np.isnan(rows["q2"]).all()
    assert not np.isnan(rows["q1"]).any()


def test_errors_before_the_loop_raise(tmp_path):
    with pytest.raises(hapbrake.ConfigError, match="--duration -1 is invalid"):
        hapbrake.run(duration=-1)
    with pytest.raises(hapbrake.ConfigError, match="--duration NaN is invalid"):
        hapbrake.run(duration=float("nan"))
    existing = tmp_path / "x.csv"
    existing.write_text("keep me")
    with pytest.raises(hapbrake.ConfigError, match="exists: refusing to overwrite"):
        hapbrake.run(duration=0.1, log=existing)
    assert existing.read_text() == "keep me"
    with pytest.raises(hapbrake.RunError) as e:
        hapbrake.run(backend="serial:/nonexistent/tty", duration=0.1)
    assert e.value.exit_code == 3 and e.value.result is None
    with pytest.raises(ValueError, match="backend"):
        hapbrake.run(backend="usb", duration=0.1)


def test_a_fault_raises_run_error_with_the_result(tmp_path):
    # a workspace that the hand's path leaves: the loop's safety fault
    cfg = hapbrake.Config.load(set={"loop.workspace_max": [0.3, 0.1905]})
    with pytest.raises(hapbrake.RunError) as e:
        hapbrake.run(cfg, duration=3.0, no_rt=True)
    assert e.value.exit_code == 4
    assert e.value.result.summary["exit_reason"] == "left_workspace"
    assert e.value.result.summary["state"] == "deactivated", "released and deactivated"


CHILD = textwrap.dedent(
    """
    import json, sys, time, hapbrake
    try:
        hapbrake.run(duration=30, log=sys.argv[1], no_rt=True)
    except KeyboardInterrupt as e:
        caught = time.time()  # after the run ended: brakes released, log flushed
        print(json.dumps(dict(e.result.summary, caught=caught)), flush=True)
        sys.exit(7)
    sys.exit(1)
    """
)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 7), (signal.SIGTERM, 5)])
def test_a_signal_ends_the_run_with_the_release(tmp_path, sig, code):
    log = tmp_path / "run.csv"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    # wait until the loop runs: the logger writes whole rows every 100 ms
    start = time.monotonic()
    while not (log.exists() and log.read_text().count("\n") > 100):
        assert time.monotonic() - start < 25, "no log rows"
        assert child.poll() is None, child.communicate()
        time.sleep(0.02)
    sent, sent_wall = time.monotonic(), time.time()
    child.send_signal(sig)
    out, err = child.communicate(timeout=10)
    assert time.monotonic() - sent < 5
    assert child.returncode == code, err
    if sig == signal.SIGINT:
        s = json.loads(out)
        released = s["caught"] - sent_wall
        print(f"MEASURED SIGINT -> KeyboardInterrupt raised after the release: {1e3 * released:.1f} ms")
        assert released < 1.0, released
        assert s["exit_reason"] == "interrupted" and s["exit_code"] == 5
        assert s["state"] == "deactivated", "the brakes were released and the device deactivated"
        assert s["error"] == "interrupted by a signal; brakes released"
        assert 100 < s["ticks"] < 30000
        rows = log.read_text().count("\n") - 1
        assert rows == s["log_written"] and rows + s["log_dropped"] == s["ticks"], "the log is whole"
    else:
        assert "SystemExit" not in err and "Traceback" not in err
        assert log.read_text().endswith("\n"), "the log ends at a whole row"
