"""numba's compiled kernels go to a per-user cache folder, never into the package
(asmc_offboard/numba_cache.py; STYLE 19): the folder chosen, and real processes compiling a kernel
with the package's folders left untouched, read-only or not."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import asmc_offboard
from asmc_offboard import numba_cache

PACKAGE = Path(asmc_offboard.__file__).resolve().parent
# a small cache=True kernel: compiling it takes a second, not the simulator's tens
KERNEL = ("from asmc_offboard.core.converter import clip_acceleration; "
          "print(clip_acceleration(9.0, 0.0, 0.0, 6.0, -6.0, 8.0))")


def test_that_the_folder_follows_xdg_cache_home(tmp_path):
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "HOME": str(tmp_path / "home")}
    assert numba_cache.configure(env) == str(tmp_path / "xdg" / "asmc-offboard" / "numba")
    assert env["NUMBA_CACHE_DIR"] == str(tmp_path / "xdg" / "asmc-offboard" / "numba")
    assert (tmp_path / "xdg" / "asmc-offboard" / "numba").is_dir()


@pytest.mark.parametrize("xdg", [None, "", "relative/cache"])
def test_that_without_an_absolute_xdg_cache_home_it_is_under_home(tmp_path, xdg):
    env = {"HOME": str(tmp_path)} | ({"XDG_CACHE_HOME": xdg} if xdg is not None else {})
    assert numba_cache.configure(env) == str(tmp_path / ".cache" / "asmc-offboard" / "numba")


def test_that_a_numba_cache_dir_the_user_set_is_left_alone(tmp_path):
    env = {"NUMBA_CACHE_DIR": "/somewhere/else", "XDG_CACHE_HOME": str(tmp_path)}
    assert numba_cache.configure(env) == "/somewhere/else"
    assert env["NUMBA_CACHE_DIR"] == "/somewhere/else" and not any(tmp_path.iterdir())


def test_that_an_unusable_cache_home_falls_back_to_a_private_temporary_folder(tmp_path,
                                                                             monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")  # a file where the folder would go: no mkdir can succeed, even as root
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    env = {"XDG_CACHE_HOME": str(blocker)}
    chosen = Path(numba_cache.configure(env))
    assert chosen == tmp_path / "tmp" / f"asmc-offboard-{os.getuid()}" / "numba"
    assert chosen.is_dir()


def _package_files() -> set[Path]:
    return {p for p in PACKAGE.rglob("*") if p.is_file()}


def _run_kernel(env: dict[str, str], cwd: Path, prefix: list[str] = ()) -> str:
    proc = subprocess.run([*prefix, sys.executable, "-P", "-c", KERNEL], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return env | extra


@pytest.mark.e2e
def test_that_a_process_compiling_a_kernel_writes_it_to_the_user_cache_only(tmp_path):
    before = _package_files()
    out = _run_kernel(_clean_env(XDG_CACHE_HOME=str(tmp_path / "cache")), tmp_path)
    assert out.strip() == "(6.0, 0.0, 0.0, True)"
    cached = list((tmp_path / "cache" / "asmc-offboard" / "numba").rglob("converter.*.nbi"))
    assert cached, "no index file of the kernel in the user cache"
    assert _package_files() - before == set()


@pytest.mark.e2e
def test_that_a_process_uses_the_numba_cache_dir_the_user_set(tmp_path):
    before = _package_files()
    _run_kernel(_clean_env(NUMBA_CACHE_DIR=str(tmp_path / "mine"),
                           XDG_CACHE_HOME=str(tmp_path / "xdg")), tmp_path)
    assert list((tmp_path / "mine").rglob("converter.*.nbi"))
    assert not (tmp_path / "xdg").exists()
    assert _package_files() - before == set()


def _read_only_runner() -> list[str] | None:
    """A command prefix under which PACKAGE is read-only: a private read-only bind mount in a
    user namespace (works as root, where permissions do not stop writes), else None."""
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-rm", "sh", "-c",
                            f"mount --bind -o ro '{PACKAGE}' '{PACKAGE}' && "
                            f"! touch '{PACKAGE}/.ro-probe' 2>/dev/null"],
                           capture_output=True, timeout=30, check=False)
    if probe.returncode != 0:
        return None
    return ["unshare", "-rm", "sh", "-c",
            f"mount --bind -o ro '{PACKAGE}' '{PACKAGE}' && exec \"$@\"", "ro"]


@pytest.mark.e2e
def test_that_a_read_only_package_compiles_and_caches_its_kernels(tmp_path):
    prefix = _read_only_runner()
    if prefix is None:
        pytest.skip("no user namespaces (unshare -rm) to mount the package read-only")
    before = _package_files()
    out = _run_kernel(_clean_env(XDG_CACHE_HOME=str(tmp_path / "cache")), tmp_path, prefix)
    assert out.strip() == "(6.0, 0.0, 0.0, True)"
    assert list((tmp_path / "cache" / "asmc-offboard" / "numba").rglob("converter.*.nbi"))
    assert _package_files() - before == set()
