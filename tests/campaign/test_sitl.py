"""The autopilot processes a campaign starts: started in a fresh folder, waited for, and stopped
with everything they started (real processes; a Python one-liner stands in for the SITL)."""

from __future__ import annotations

import os
import sys
import time

import pytest

from asmc_offboard.campaign.config import Launch
from asmc_offboard.campaign.sitl import SitlFailed, SitlProcess

pytestmark = pytest.mark.e2e

# a stand-in autopilot: starts a child of its own (as px4 or a shell wrapper may), says both pids
PARENT = ("import subprocess, sys, time, pathlib; "
          "c = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)']); "
          "pathlib.Path('pids').write_text(f'{__import__(\"os\").getpid()} {c.pid}'); "
          "print('ready', flush=True); time.sleep(120)")


def _launch(*command: str, cwd: str | None = None, ready: float = 0.5) -> Launch:
    return Launch(command=command, cwd=cwd, env=(("ASMC_TEST_VAR", "42"),), ready_after_s=ready,
                  per="flight", stop_timeout_s=3.0)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its parent) is gone for our purposes
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().split()[2] != "Z"


def test_that_stop_ends_the_autopilot_and_what_it_started(tmp_path):
    work = tmp_path / "sitl" / "1"
    with SitlProcess(_launch(sys.executable, "-c", PARENT), tmp_path, work,
                     tmp_path / "sitl.log") as sitl:
        deadline = time.monotonic() + 10
        while not (work / "pids").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        parent, child = map(int, (work / "pids").read_text().split())
        assert sitl.alive() and _alive(parent) and _alive(child)
    time.sleep(0.2)
    assert not _alive(parent) and not _alive(child)
    assert "ready" in (tmp_path / "sitl.log").read_text()


def test_that_the_command_gets_its_folder_env_and_placeholders(tmp_path):
    work = tmp_path / "w"
    script = "import os, sys; open(sys.argv[1], 'w').write(os.environ['ASMC_TEST_VAR']); " \
             "import time; time.sleep(30)"
    launch = _launch(sys.executable, "-c", script, "{workdir}/seen", ready=0.5)
    with SitlProcess(launch, tmp_path, work, tmp_path / "l.log"):
        deadline = time.monotonic() + 10
        while not (work / "seen").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
    assert (work / "seen").read_text() == "42"
    # a folder that is not empty is not a fresh one
    with pytest.raises(SitlFailed, match="not empty"):
        SitlProcess(launch, tmp_path, work, tmp_path / "l.log").start()


def test_that_an_autopilot_exiting_before_it_is_ready_is_an_error(tmp_path):
    launch = _launch(sys.executable, "-c", "import sys; print('bad params'); sys.exit(3)",
                     cwd=str(tmp_path), ready=5.0)
    t0 = time.monotonic()
    with pytest.raises(SitlFailed, match="exited with code 3 before it was ready"):
        SitlProcess(launch, tmp_path, tmp_path / "w", tmp_path / "l.log").start()
    assert time.monotonic() - t0 < 3.0   # at once, not after ready_after_s
    assert "bad params" in (tmp_path / "l.log").read_text()


def test_that_a_missing_binary_says_what_could_not_start(tmp_path):
    launch = _launch(str(tmp_path / "no-such-px4"), "-d")
    with pytest.raises(SitlFailed, match="cannot start .*no-such-px4"):
        SitlProcess(launch, tmp_path, tmp_path / "w", tmp_path / "l.log").start()
