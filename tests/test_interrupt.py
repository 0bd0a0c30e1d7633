"""Ctrl-C ends a run with the best solution so far, written as usual."""

import json
import signal
import subprocess
import sys
import time

# seconds to wait before the signal: the first is enough on an idle machine; a loaded one (CI on
# two cores) may still be importing, and a signal then ends the process before any generation
# ("error: interrupted", exit 130, tested apart), so the run is started again and given longer
WAITS_S = (6, 15, 40)


def interrupted_run(out, wait_s):
    proc = subprocess.Popen(
        [sys.executable, "-m", "cgaplan", "solve", "puma-path1", "--no-early-stop",
         "--max-generations", "1000000", "--json", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(wait_s)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, stderr


def test_sigint_writes_the_best_so_far(tmp_path):
    # compile the kernels into numba's on-disk cache first, so the signal below arrives
    # during the generations and not during a cold compile
    subprocess.run([sys.executable, "-m", "cgaplan", "solve", "puma-path1", "--max-generations", "2",
                    "--json", str(tmp_path / "warm.json")], capture_output=True, timeout=300)
    out = tmp_path / "r.json"
    for wait_s in WAITS_S:
        returncode, stderr = interrupted_run(out, wait_s)
        assert "Traceback" not in stderr
        if out.exists():
            break
        # too early: before the run loop, nothing to write
        assert returncode == 130 and "interrupted" in stderr, stderr
    data = json.loads(out.read_text())
    assert data["termination"] == "interrupted"
    assert data["generations"] > 0 and len(data["joint_path_rad"]) == 100
    assert returncode == (0 if data["success"] else 1)
