"""Real signals sent to ``fxtquad campaign run`` (fxtquad.lifeline): no traceback, no survivor.

* Ctrl-C at any moment of the start (importing fxtquad, checking the flights, starting the
  forkserver) ends the command with no traceback;
* SIGTERM (what ``kill`` and ``timeout`` send) behaves like Ctrl-C: the chunks in flight are
  committed, one line says how to resume, the exit status is 143;
* after SIGKILL of the command, every process it started (forkserver, workers, resource
  tracker) is gone within a few seconds.

The command runs as the console script in its own session, as from a terminal; signals go
to its process group, as a terminal's Ctrl-C and ``timeout`` send them.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fxtquad import lifeline

FXTQUAD = Path(sys.executable).with_name("fxtquad")
CAMPAIGN = """\
[campaign]
name = "signals"
base = "hover"
controllers = ["pid"]
samples = {samples}
[set]
"scenario.duration" = {duration}
[random]
"initial.position" = {{ normal = {{ mean = [0.0, 0.0, 0.0], std = [0.3, 0.3, 0.3] }} }}
"""

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _start(tmp_path, samples=40, duration=0.2, workers=2):
    camp = tmp_path / "c.toml"
    camp.write_text(CAMPAIGN.format(samples=samples, duration=duration))
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    return subprocess.Popen([str(FXTQUAD), "campaign", "run", str(camp), "--out", str(tmp_path / "out"),
                             "-j", str(workers), "-q", "--no-report"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _children(pid: int) -> set:
    """Every live descendant of ``pid`` (from /proc)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            parent[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parent.items() if p in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited (only its parent's wait is missing)


def _stored(tmp_path) -> int:
    try:
        con = sqlite3.connect(tmp_path / "out" / "campaign.sqlite", timeout=1.0)
        try:
            return con.execute("SELECT COUNT(*) FROM flights").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def _wait_for(cond, seconds, step=0.05):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()


def _finish(proc, seconds=60):
    try:
        out, err = proc.communicate(timeout=seconds)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"did not end within {seconds} s after the signal: {err}")
    return proc.returncode, out, err


@pytest.mark.parametrize("delay", [0.4, 1.5, 3.0, pytest.param(2.2, marks=pytest.mark.slow),
                                   pytest.param(4.5, marks=pytest.mark.slow)])
def test_ctrl_c_during_start_prints_no_traceback(tmp_path, delay):
    proc = _start(tmp_path)
    time.sleep(delay)
    kids = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole foreground group
    code, out, err = _finish(proc)
    assert "Traceback" not in err and "Error" not in err.replace("error: ", ""), err
    if code == 0:  # it finished before the signal
        assert "stored in" in out
    else:
        assert code == 130, (code, err)
        assert len(err.splitlines()) <= 1, err
        if err:
            assert err.startswith("interrupted (Ctrl-C): ") and "resume with: fxtquad campaign run" in err
    assert _wait_for(lambda: not any(_alive(p) for p in kids | _children(proc.pid)), 10)


def test_sigterm_commits_says_how_to_resume_and_leaves_no_process(tmp_path):
    proc = _start(tmp_path, samples=400, duration=4.0)
    assert _wait_for(lambda: _stored(tmp_path) > 0, 120), proc.stderr.read() if proc.poll() is not None else ""
    kids = _children(proc.pid)
    assert len(kids) >= 3  # forkserver, two workers (and the resource tracker)
    os.killpg(proc.pid, signal.SIGTERM)  # what `timeout` does: the whole group
    code, out, err = _finish(proc)
    assert code == 143, (code, err)
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    stored = _stored(tmp_path)
    assert lines[0].startswith(f"interrupted (SIGTERM): {stored} of 400 flights stored in ")
    assert lines[0].endswith("resume with: fxtquad campaign run c.toml --out " + str(tmp_path / "out")) or \
        "resume with: fxtquad campaign run" in lines[0]
    assert 0 < stored < 400
    assert _wait_for(lambda: not any(_alive(p) for p in kids), 5), [p for p in kids if _alive(p)]


def test_sigkill_leaves_no_child_behind(tmp_path):
    proc = _start(tmp_path, samples=400, duration=4.0)
    assert _wait_for(lambda: _stored(tmp_path) > 0, 120)
    kids = _children(proc.pid)
    assert len(kids) >= 3
    os.kill(proc.pid, signal.SIGKILL)  # the command only: its children must notice on their own
    proc.communicate()
    assert _wait_for(lambda: not any(_alive(p) for p in kids), 5), \
        [(p, Path(f"/proc/{p}/cmdline").read_bytes()[:80]) for p in kids if _alive(p)]
    # the store holds whole chunks only: a second run completes it
    assert 0 < _stored(tmp_path) < 400


@pytest.mark.parametrize("pidfd", [True, False])
def test_watchdog_ends_a_worker_whose_owner_is_gone(tmp_path, pidfd):
    """The fallback without the kernel's help: the watchdog alone ends an orphaned child
    (waiting on a pidfd, or polling getppid() and the owner's pid)."""
    script = tmp_path / "w.py"
    script.write_text(
        "import os, sys, time\n"
        "from fxtquad import lifeline\n"
        "lifeline._die_with_parent = lambda: False  # as on a system without prctl\n"
        + ("" if pidfd else "del os.pidfd_open\n") +
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    owner = os.getppid()\n"
        "    lifeline.child_init(owner, poll=0.05)\n"
        "    time.sleep(60)\n"
        "    os._exit(0)\n"
        "print(pid, flush=True)\n"
        "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    child = int(proc.stdout.readline())
    assert _alive(child)
    proc.kill()
    proc.wait()
    assert _wait_for(lambda: not _alive(child), 30)  # a loaded machine may take seconds to run the watchdog


def test_terminated_is_an_interrupt_with_the_signal_status():
    err = lifeline.Terminated(signal.SIGTERM)
    assert isinstance(err, KeyboardInterrupt)
    assert lifeline.exit_status(err) == 143 and lifeline.exit_status(KeyboardInterrupt()) == 130
    assert lifeline.signal_name(err) == "SIGTERM" and lifeline.signal_name(KeyboardInterrupt()) == "Ctrl-C"
    before = signal.getsignal(signal.SIGTERM)
    with lifeline.terminate_as_interrupt():
        with pytest.raises(lifeline.Terminated) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    assert info.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before
