"""A target's autopilot process (a PX4 or ArduPilot SITL) started and stopped by the campaign.

`SitlProcess` is a context manager: it starts ``launch.command`` in its own session (so the
terminal's Ctrl-C reaches the campaign, which lands the flight first, and not the autopilot),
waits ``ready_after_s``, and on every exit stops the whole process group: SIGTERM, then SIGKILL
after ``stop_timeout_s``. Its stdout and stderr go to a log file beside the flights.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import IO, Self

from asmc_offboard.campaign.config import Launch
from asmc_offboard.errors import AsmcError


class SitlFailed(AsmcError):
    """The autopilot process could not start, or exited while it was waited for."""


def expand(text: str, campaign_dir: Path, workdir: Path) -> str:
    """{campaign_dir} and {workdir} in a launch command or folder."""
    return text.replace("{campaign_dir}", str(campaign_dir)).replace("{workdir}", str(workdir))


class SitlProcess:
    """One start of a target's launch command; workdir: the folder it runs in when the launch
    gives no cwd (created fresh, empty), and where {workdir} points."""

    def __init__(self, launch: Launch, campaign_dir: Path, workdir: Path, log_path: Path,
                 sleep=time.sleep) -> None:
        self.launch = launch
        self.campaign_dir = campaign_dir
        self.workdir = workdir.absolute()   # the command may run elsewhere (its cwd)
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None
        self._log: IO[str] | None = None
        self._sleep = sleep

    def start(self) -> Self:
        cwd = (Path(expand(self.launch.cwd, self.campaign_dir, self.workdir))
               if self.launch.cwd is not None else self.workdir)
        if self.launch.cwd is None:
            if self.workdir.exists() and any(self.workdir.iterdir()):
                raise SitlFailed(f"{self.workdir}: the fresh folder for the autopilot is not "
                                 "empty (left by an earlier start); remove it")
            self.workdir.mkdir(parents=True, exist_ok=True)
        argv = [expand(a, self.campaign_dir, self.workdir) for a in self.launch.command]
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed in stop
        try:
            self.proc = subprocess.Popen(argv, cwd=cwd, env={**os.environ, **dict(self.launch.env)},
                                         stdin=subprocess.DEVNULL, stdout=self._log,
                                         stderr=subprocess.STDOUT, start_new_session=True)
        except OSError as exc:
            self.stop()
            raise SitlFailed(f"cannot start {argv[0]} in {cwd}: {exc.strerror or exc}") from None
        deadline = time.monotonic() + self.launch.ready_after_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                code = self.proc.returncode
                self.stop()
                raise SitlFailed(f"{argv[0]} exited with code {code} before it was ready "
                                 f"(its output: {self.log_path})")
            self._sleep(min(0.1, max(deadline - time.monotonic(), 0.0)))
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        """Stop the process group (SIGTERM, then SIGKILL); safe to call twice."""
        if self.proc is not None and self.proc.poll() is None:
            _signal_group(self.proc, signal.SIGTERM)
            try:
                self.proc.wait(timeout=self.launch.stop_timeout_s)
            except subprocess.TimeoutExpired:
                _signal_group(self.proc, signal.SIGKILL)
                self.proc.wait(timeout=10.0)
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)   # its own session: the group id is its pid
    except ProcessLookupError:
        pass
