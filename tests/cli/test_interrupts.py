"""Ctrl-C: every command ends within 5 s with exit code 130, one line, no traceback, and no worker process
left running (joblib's loky workers included). Each test runs ``vvsteer`` in its own process group and
sends SIGINT to the main process only, as a terminal's Ctrl-C would reach it first."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGINT") or not Path("/proc").is_dir(),
                                reason="needs POSIX signals and /proc")


def _group(pgid: int) -> list:
    """Live processes of a process group (psutil if installed, else /proc)."""
    try:
        import psutil

        out = []
        for p in psutil.process_iter(["pid", "status"]):
            try:
                if os.getpgid(p.info["pid"]) == pgid and p.info["status"] != psutil.STATUS_ZOMBIE:
                    out.append(p.info["pid"])
            except (ProcessLookupError, psutil.Error):
                pass
        return out
    except ImportError:
        pass
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d))
    return out


def _start(*args):
    return subprocess.Popen([sys.executable, "-m", "vvsteer.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True)


def _interrupt(proc, command):
    t = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("still running 5 s after Ctrl-C")
    elapsed = time.monotonic() - t
    deadline = time.monotonic() + 5 - elapsed
    while _group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _group(proc.pid)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not left, f"processes left after Ctrl-C: {left}"
    assert proc.returncode == 130, err
    # our warnings, and the native solver's own note that it saw the interrupt, are not errors
    lines = [ln for ln in err.splitlines() if ln.strip() and "warning:" not in ln and not ln.startswith("CasADi")]
    assert lines == [f"vvsteer {command}: interrupted"], err
    return out


def _wait_for_workers(proc, n=2, timeout=60.0):
    """Wait until the command has started ``n`` processes besides itself (its joblib workers)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            pytest.fail(f"ended before its workers started: {proc.communicate()[1]}")
        if len(_group(proc.pid)) >= 1 + n:
            time.sleep(0.5)
            return
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail("no workers started")


def test_ctrl_c_during_a_long_simulation(tmp_path):
    proc = _start("simulate", "--runs", "300000", "--force", "--out", str(tmp_path / "o"))
    time.sleep(4.0)  # loading or simulating: either way one line and exit 130
    _interrupt(proc, "simulate")
    assert not (tmp_path / "o").exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no temporary sibling folder left


@pytest.mark.slow
def test_ctrl_c_with_joblib_workers_leaves_none(tmp_path):
    proc = _start("kalman-vs-cue", "--quick", "--jobs", "1000", "--no-progress", "--out", str(tmp_path / "o"))
    _wait_for_workers(proc)
    _interrupt(proc, "kalman-vs-cue")
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_ctrl_c_in_reproduce_keeps_the_previous_set(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    (out / "results.json").write_text('{"seed": 1}')
    proc = _start("reproduce", "--quick", "--jobs", "2", "--no-progress", "--out", str(out))
    _wait_for_workers(proc)
    _interrupt(proc, "reproduce")
    assert [p.name for p in out.iterdir()] == ["results.json"]
    assert (out / "results.json").read_text() == '{"seed": 1}'


@pytest.mark.slow
def test_ctrl_c_inside_a_native_solver_still_ends_the_command(tmp_path):
    """casadi turns Ctrl-C into a stop of the one ipopt solve and the study goes on: the program's timer
    ends it anyway (within the 5 s), removing the partial output set."""
    proc = _start("motion-cueing", "--quick", "--no-progress", "--out", str(tmp_path / "o"))
    time.sleep(12.0)  # into the ipopt searches
    _interrupt(proc, "motion-cueing")
    assert [p.name for p in tmp_path.iterdir()] == []
