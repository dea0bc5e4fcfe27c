"""Ordinary mistakes on the command line (issue 21, items 2 and 4): one line naming what is wrong,
a non-zero exit, never a traceback. Each case runs the command as a user does, in a subprocess."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e


def run_cli(*args, env=None, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "asmc_offboard", *args], capture_output=True,
                          text=True, timeout=timeout, check=False, env=env, cwd=cwd)


def _one_line_error(proc, code: int = 2) -> str:
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("asmc-offboard: error:")]
    assert len(errors) == 1, proc.stderr
    return errors[0]


def _free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_that_a_mavsdk_url_without_the_mavsdk_extra_says_what_to_install(tmp_path):
    # a `mavsdk` package that fails to import as an absent one does, first on the path
    shadow = tmp_path / "shadow" / "mavsdk"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'mavsdk'\", name='mavsdk')\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path / "shadow")}
    proc = run_cli("fly", "hover", "--connect", "mavsdk+udpin://127.0.0.1:1", "--quiet",
                   "--log", str(tmp_path / "log"), env=env)
    line = _one_line_error(proc)
    assert "pip install asmc-offboard[mavsdk]" in line


def test_that_simulate_out_naming_an_existing_file_is_refused_before_simulating(tmp_path):
    existing = tmp_path / "results.txt"
    existing.write_text("keep me\n")
    t0 = time.monotonic()
    proc = run_cli("simulate", "--scenario", "A", "--out", str(existing))
    line = _one_line_error(proc)
    assert f"--out {existing}: is an existing file; --out takes a folder" in line
    assert existing.read_text() == "keep me\n"
    assert time.monotonic() - t0 < 30  # refused before the simulation, not after


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_that_fly_log_on_an_unwritable_path_is_one_line(tmp_path, where):
    (tmp_path / "afile").write_text("")
    log = tmp_path / "afile" / "log" if where == "under_a_file" else Path("/proc/asmc-test/log")
    proc = run_cli("fly", "hover", "--log", str(log), "--quiet")
    line = _one_line_error(proc)
    assert f"--log {log}:" in line
    assert ("is a file" in line) if where == "under_a_file" else ("cannot write in /proc" in line)


def test_that_check_out_on_an_unwritable_path_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / "preview.png"
    proc = run_cli("check", "hover", "--out", str(out))
    line = _one_line_error(proc)
    assert f"--out {out}: {tmp_path / 'afile'} is a file" in line


def test_that_report_on_the_tlog_names_the_folder_to_pass(tmp_path):
    log = tmp_path / "hover-1"
    log.mkdir()
    (log / "flight.tlog").write_bytes(bytes(range(256)) * 4)  # binary, as a tlog is
    proc = run_cli("report", str(log / "flight.tlog"))
    line = _one_line_error(proc)
    assert "is the raw MAVLink recording" in line and f"pass the log folder {log}" in line


def test_that_report_on_a_binary_csv_is_one_line(tmp_path):
    (tmp_path / "flight.csv").write_bytes(b"\xff\xfe\x00binary")
    proc = run_cli("report", str(tmp_path))
    line = _one_line_error(proc)
    assert "flight.csv: is not a text flight.csv" in line


@pytest.mark.parametrize("url, translated", [
    ("udp://:{udp}", "udpin:0.0.0.0:{udp}"),
    ("udpin://127.0.0.1:{udp}", "udpin:127.0.0.1:{udp}"),
    ("tcp://127.0.0.1:{tcp}", "tcp:127.0.0.1:{tcp}"),
])
def test_that_mavsdk_style_urls_are_flown_as_their_pymavlink_form(tmp_path, url, translated):
    ports = {"udp": _free_port(), "tcp": _free_port(socket.SOCK_STREAM)}  # nothing listens there
    t0 = time.monotonic()
    proc = run_cli("fly", "hover", "--connect", url.format(**ports), "--connect-timeout", "1",
                   "--quiet", "--log", str(tmp_path / "log"))
    line = _one_line_error(proc)
    assert time.monotonic() - t0 < 15  # no 17 s DNS lookup of "//"
    assert "Name or service not known" not in line
    assert translated.format(**ports) in line


def test_that_a_missing_serial_device_is_reported_at_once(tmp_path):
    t0 = time.monotonic()
    proc = run_cli("fly", "hover", "--connect", "serial:///dev/ttyACM-absent:57600", "--quiet",
                   "--log", str(tmp_path / "log"))
    line = _one_line_error(proc)
    assert "serial device /dev/ttyACM-absent does not exist" in line
    assert time.monotonic() - t0 < 10  # the command's start-up, no 16 s wait


def test_that_an_unknown_url_scheme_names_the_accepted_forms(tmp_path):
    proc = run_cli("fly", "hover", "--connect", "http://127.0.0.1:80", "--quiet",
                   "--log", str(tmp_path / "log"))
    line = _one_line_error(proc)
    assert "no such scheme http://" in line and "udp://:PORT" in line
