"""The bundled mock vehicle that `fly` starts when no --connect is given: its command line, its
up-front checks, its process and the watch on it.

The child runs ``python -P -m sitl_mock``: ``-P`` (Python >= 3.11) keeps the current folder off
``sys.path``, so started from the root of a checkout it still imports the *installed* package (the
checkout's ``asmc_offboard/`` has no ``asmc_offboard.defaults``: that package exists only in an
install, where pyproject maps ``configs/`` to it). Its stdout and stderr go to the flight's
``mock.log``; if it exits while `fly` still needs it, `MockProcess.race` raises `MockExited`
with the log's last lines at once, instead of `fly` waiting out its connect timeout.
"""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
from collections.abc import Awaitable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from asmc_offboard.errors import ConfigError, MockExited
from asmc_offboard.link.loopback import loopback_urls, stop_process
from asmc_offboard.link.modes import AutopilotKind

T = TypeVar("T")

POLL_S = 0.05        # how often the watch looks at the child
LOG_TAIL_LINES = 4   # lines of mock.log quoted when the child died



def check_mock_options(speedup: float, scenario: str | None) -> None:
    """ConfigError naming the option for a --speedup or --scenario the mock would refuse, before
    anything is started (the mock's own limits, sitl_mock/options.py)."""
    from sitl_mock.options import SCENARIOS, SPEEDUP_RANGE  # only fly's embedded-mock path

    lo, hi = SPEEDUP_RANGE
    if not (math.isfinite(speedup) and lo <= speedup <= hi):
        raise ConfigError("--speedup", "speedup", f"= {speedup:g} is out of range; allowed "
                          f"{lo:g} .. {hi:g} (simulated seconds per wall second)")
    if scenario is not None and scenario not in SCENARIOS:
        raise ConfigError("--scenario", "scenario", f"= {scenario!r} is not a scenario of the "
                          f"bundled mock; allowed: {', '.join(SCENARIOS)}")


def mock_command(autopilot: AutopilotKind, speedup: float, scenario: str | None,
                 extra: list[str]) -> tuple[list[str], str]:
    """(argv of the mock process, the URL this computer connects to) on a free loopback port."""
    # PX4 SITL sends to the offboard port; ArduPilot SITL serves TCP (docs/mock.md). With
    # --lockstep the mock's clock waits for fly's answers: a busy machine slows the flight down,
    # it never changes it (docs/mock.md, lockstep)
    mock_conn, url = loopback_urls("udp" if autopilot is AutopilotKind.PX4 else "tcp")
    argv = [sys.executable, "-P", "-m", "sitl_mock",
            "--autopilot", autopilot.value, "--connect", mock_conn, "--speedup", f"{speedup:g}",
            "--lockstep"]
    if scenario:
        argv += ["--scenario", scenario]
    return argv + list(extra), url


def log_tail(path: Path | None, lines: int = LOG_TAIL_LINES) -> str:
    """The last non-empty lines of the mock's log, joined into one line."""
    if path is None:
        return "(no mock.log)"
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        return f"({path} unreadable: {exc.strerror})"
    tail = [ln.strip() for ln in text.splitlines() if ln.strip()][-lines:]
    return " | ".join(tail) if tail else f"({path} is empty)"


@dataclass
class MockProcess:
    """The bundled mock vehicle in its own process, the URL to reach it and its log file."""

    proc: subprocess.Popen
    url: str
    log_path: Path | None = None

    def stop(self, timeout_s: float = 3.0) -> None:
        stop_process(self.proc, timeout_s)

    def exited(self) -> bool:
        return self.proc.poll() is not None

    def exit_message(self, while_doing: str) -> str:
        """One line: how the child ended, while doing what, and the last lines of its log."""
        code = self.proc.poll()
        how = f"was killed by signal {-code}" if code is not None and code < 0 else \
            f"exited with code {code}"
        where = f"{self.log_path}" if self.log_path is not None else "its output"
        return (f"the bundled mock vehicle (pid {self.proc.pid}) {how} while {while_doing}; "
                f"last lines of {where}: {log_tail(self.log_path)}")

    async def race(self, work: Awaitable[T], while_doing: str) -> T:
        """Await `work`; if the child exits first, cancel it and raise MockExited at once."""
        task = asyncio.ensure_future(work)
        try:
            while not task.done():
                if self.exited():
                    task.cancel()
                    await asyncio.gather(task, return_exceptions=True)
                    raise MockExited(self.exit_message(while_doing))
                await asyncio.wait({task}, timeout=POLL_S)
            return task.result()
        finally:
            if not task.done():  # the caller was cancelled (Ctrl-C): take the work with it
                task.cancel()
                await asyncio.gather(task, return_exceptions=True)


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Linux: the mock gets SIGTERM when the fly process dies, even by SIGKILL."""
    try:
        import ctypes
        import signal as _signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(_signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def start_mock(autopilot: AutopilotKind, speedup: float, scenario: str | None,
               extra: list[str], log_dir: Path | None = None) -> MockProcess:
    argv, url = mock_command(autopilot, speedup, scenario, extra)
    log_path = log_dir / "mock.log" if log_dir is not None else None
    # the child owns this handle from here; the parent's copy closes with the process
    out = (open(log_path, "w")  # noqa: SIM115
           if log_path is not None else subprocess.DEVNULL)
    # own session: a Ctrl-C in the terminal reaches the controller, which lands the mock
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True,
                            # no threads exist yet when the mock is started (before the link)
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None)  # noqa: PLW1509
    if log_path is not None:
        out.close()  # the child has its own copy of the descriptor
    return MockProcess(proc, url, log_path)
