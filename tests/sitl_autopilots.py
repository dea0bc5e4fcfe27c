"""Real PX4 and ArduPilot SITL as test fixtures (trees built by the SITL recipe, docs/sitl.md).

Each `Autopilot` starts one real autopilot process at speed-up 1, knows the URL to fly it over and
always stops it (and removes what it wrote: PX4's ``rootfs/log`` and parameter files, ArduPilot's
working folder). Where the binaries are absent (CI) `missing()` says why, so the tests skip.

Locations come from the environment, defaulting to where the recipe builds (``SITL_DIR=/opt/sitl``):

    ASMC_PX4_DIR        PX4-Autopilot tree     (default $SITL_DIR/PX4-Autopilot)
    ASMC_ARDUPILOT_DIR  ArduPilot tree         (default $SITL_DIR/ardupilot)

Also a command for flying by hand: ``python tests/sitl_autopilots.py px4`` (or ``ardupilot``)
starts one, prints its URL and runs until Ctrl-C.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Self

SITL_DIR = Path(os.environ.get("SITL_DIR", "/opt/sitl"))
PX4_DIR = Path(os.environ.get("ASMC_PX4_DIR", SITL_DIR / "PX4-Autopilot"))
ARDUPILOT_DIR = Path(os.environ.get("ASMC_ARDUPILOT_DIR", SITL_DIR / "ardupilot"))

PX4_VERSION = "PX4 v1.16.0 (SIH sihsim_quadx)"
ARDUPILOT_VERSION = "ArduPilot Copter 4.7-dev (90700977, SITL --model +)"


class Autopilot:
    """One real SITL process; use as a context manager."""

    name = ""
    version = ""
    url = ""

    def __init__(self, log_path: Path | None = None) -> None:
        self.proc: subprocess.Popen | None = None
        self.log_path = log_path
        self._out = None

    @classmethod
    def missing(cls) -> str | None:
        """Why this autopilot cannot run here (None if it can)."""
        raise NotImplementedError

    def _argv_env_cwd(self) -> tuple[list[str], dict[str, str], Path]:
        raise NotImplementedError

    def already_running(self) -> str:
        """'pid N' of a process running this autopilot's binary already, or ''."""
        binary = self._binary_name()
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                cmd = (proc / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
            except OSError:
                continue
            if cmd.endswith(binary):
                return f"pid {proc.name}"
        return ""

    def _binary_name(self) -> str:
        raise NotImplementedError

    def start(self) -> Self:
        busy = self.already_running()
        if busy:
            raise RuntimeError(f"another {self.name} SITL is already running ({busy}); stop it "
                               "first: two would share the same ports")
        argv, env, cwd = self._argv_env_cwd()
        self._out = (open(self.log_path, "w") if self.log_path is not None  # noqa: SIM115
                     else subprocess.DEVNULL)
        self.proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self._out, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        return self

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=10)
        if self._out not in (None, subprocess.DEVNULL):
            self._out.close()
        self._cleanup()

    def _cleanup(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class Px4Sitl(Autopilot):
    """PX4 v1.16 with its built-in SIH quadrotor; sends the offboard link to udp 14540."""

    name = "px4"
    version = PX4_VERSION
    url = "udpin:127.0.0.1:14540"

    @staticmethod
    def build_dir() -> Path:
        return PX4_DIR / "build" / "px4_sitl_offboard"

    @classmethod
    def missing(cls) -> str | None:
        binary = cls.build_dir() / "bin" / "px4"
        if not binary.is_file():
            return (f"real PX4 SITL not built: {binary} is absent (build it with the SITL recipe, "
                    "or set ASMC_PX4_DIR to a PX4-Autopilot tree with build/px4_sitl_offboard)")
        return None

    def _argv_env_cwd(self) -> tuple[list[str], dict[str, str], Path]:
        rootfs = self.build_dir() / "rootfs"
        self._cleanup()  # a fresh boot: default parameters, no old logs
        env = dict(os.environ, PX4_SIM_MODEL="sihsim_quadx", PX4_SIMULATOR="sihsim")
        return [str(self.build_dir() / "bin" / "px4"), "-d"], env, rootfs

    def _binary_name(self) -> str:
        return "/bin/px4"

    def _cleanup(self) -> None:
        rootfs = self.build_dir() / "rootfs"
        shutil.rmtree(rootfs / "log", ignore_errors=True)
        for pattern in ("parameters*.bson", "dataman", "eeprom/*"):
            for p in rootfs.glob(pattern):
                if p.is_file():
                    p.unlink()


class ArduPilotSitl(Autopilot):
    """ArduPilot Copter SITL (``--model +``) in a temporary folder; serves tcp 5760."""

    name = "ardupilot"
    version = ARDUPILOT_VERSION
    url = "tcp:127.0.0.1:5760"
    HOME = "-35.363261,149.165230,584,353"

    def __init__(self, log_path: Path | None = None, extra_params: dict[str, float] | None = None,
                 extra_args: list[str] | None = None, keep_dataflash: Path | None = None) -> None:
        super().__init__(log_path)
        self.extra_params = extra_params or {}
        self.extra_args = extra_args or []
        # copy the dataflash logs (logs/*.BIN: SITL's SIM / SIM2 ground truth and the EKF on the
        # autopilot's own clock) here before the working folder is removed
        self.keep_dataflash = keep_dataflash
        self.workdir: Path | None = None

    @staticmethod
    def binary() -> Path:
        return ARDUPILOT_DIR / "build" / "sitl" / "bin" / "arducopter"

    @classmethod
    def missing(cls) -> str | None:
        if not cls.binary().is_file():
            return (f"real ArduPilot SITL not built: {cls.binary()} is absent (build it with the "
                    "SITL recipe, or set ASMC_ARDUPILOT_DIR to an ardupilot tree with build/sitl)")
        return None

    def _argv_env_cwd(self) -> tuple[list[str], dict[str, str], Path]:
        self.workdir = Path(tempfile.mkdtemp(prefix="asmc-ardupilot-"))
        defaults = str(ARDUPILOT_DIR / "Tools" / "autotest" / "default_params" / "copter.parm")
        if self.extra_params:
            extra = self.workdir / "extra.parm"
            extra.write_text("".join(f"{k} {v:g}\n" for k, v in self.extra_params.items()))
            defaults += f",{extra}"
        argv = [str(self.binary()), "--model", "+", "--speedup", "1", "-I0", "--wipe",
                "--defaults", defaults, "--home", self.HOME, *self.extra_args]
        return argv, dict(os.environ), self.workdir

    def _binary_name(self) -> str:
        return "/bin/arducopter"

    def _cleanup(self) -> None:
        if self.workdir is not None:
            if self.keep_dataflash is not None:
                self.keep_dataflash.mkdir(parents=True, exist_ok=True)
                for binlog in sorted((self.workdir / "logs").glob("*.BIN")):
                    shutil.copy2(binlog, self.keep_dataflash / binlog.name)
            shutil.rmtree(self.workdir, ignore_errors=True)
            self.workdir = None


AUTOPILOTS = {"px4": Px4Sitl, "ardupilot": ArduPilotSitl}
MAVSDK_URLS = {"px4": "mavsdk+udpin://0.0.0.0:14540", "ardupilot": "mavsdk+tcpout://127.0.0.1:5760"}


def fly_argv(ap_cls: type[Autopilot], mission: Path, log_dir: Path, level: str = "attitude",
             backend: str = "pymavlink", controller: str = "asmc",
             extra: list[str] | None = None) -> list[str]:
    """The `asmc-offboard fly` command line that flies `mission` on this autopilot's SITL."""
    url = MAVSDK_URLS[ap_cls.name] if backend == "mavsdk" else ap_cls.url
    argv = [sys.executable, "-m", "asmc_offboard.cli", "fly", str(mission), "--connect", url,
            "--autopilot", ap_cls.name, "--level", level, "--controller", controller,
            "--log", str(log_dir), "--quiet", "--connect-timeout", "60", *(extra or [])]
    if ap_cls is ArduPilotSitl:
        argv.append("--set-guid-options")  # ArduPilot SITL boots with GUID_OPTIONS = 0
    return argv


def main(argv: list[str]) -> int:
    if len(argv) != 1 or argv[0] not in AUTOPILOTS:
        print(f"usage: python {Path(__file__).name} {{{'|'.join(AUTOPILOTS)}}}", file=sys.stderr)
        return 2
    cls = AUTOPILOTS[argv[0]]
    # SIGTERM (what `kill` and a background job's shell send) stops it as Ctrl-C does
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    why = cls.missing()
    if why:
        print(why, file=sys.stderr)
        return 1
    with cls(log_path=Path(f"sitl-{cls.name}.log")) as ap:
        print(f"{ap.version} running (pid {ap.proc.pid}); fly it with --connect {ap.url} "
              f"--autopilot {ap.name}; Ctrl-C stops it", flush=True)
        try:
            while ap.proc.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
