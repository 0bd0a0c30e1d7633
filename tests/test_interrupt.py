"""Ctrl-C ends a run with the best solution so far, written as usual."""

import json
import signal
import subprocess
import sys
import time


def test_sigint_writes_the_best_so_far(tmp_path):
    # compile the kernels into numba's on-disk cache first, so the signal below arrives
    # during the generations and not during a cold compile
    subprocess.run([sys.executable, "-m", "cgaplan", "solve", "puma-path1", "--max-generations", "2",
                    "--json", str(tmp_path / "warm.json")], capture_output=True, timeout=300)
    out = tmp_path / "r.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cgaplan", "solve", "puma-path1", "--no-early-stop",
         "--max-generations", "1000000", "--json", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        # wait until the run is under way (imports and kernel loading done)
        time.sleep(6)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=max(1, deadline - time.time()))
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "Traceback" not in stderr
    data = json.loads(out.read_text())
    assert data["termination"] == "interrupted"
    assert data["generations"] > 0 and len(data["joint_path_rad"]) == 100
    assert proc.returncode == (0 if data["success"] else 1)
