"""The one-line first-run notice that the kernels compile once (asmc_offboard/warmup.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from asmc_offboard.warmup import FIRST_RUN_NOTICE

pytestmark = pytest.mark.e2e


def test_that_the_first_run_says_the_kernels_compile_once_and_the_second_does_not(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}

    def simulate():
        return subprocess.run([sys.executable, "-m", "asmc_offboard", "simulate", "--scenario",
                               "A", "--controller", "asmc", "--no-plots", "--out",
                               str(tmp_path / "out")], capture_output=True, text=True,
                              env=env, timeout=300, check=False)

    first, second = simulate(), simulate()
    assert first.returncode == second.returncode == 0, first.stderr
    assert first.stderr.splitlines()[0] == FIRST_RUN_NOTICE
    assert FIRST_RUN_NOTICE not in second.stderr
    assert (tmp_path / "cache" / "asmc-offboard").is_dir()


def test_that_commands_that_compile_nothing_show_no_notice(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "check", "hover", "--no-plot"],
                          capture_output=True, text=True, env=env, timeout=120, check=False)
    assert proc.returncode == 0 and FIRST_RUN_NOTICE not in proc.stderr
