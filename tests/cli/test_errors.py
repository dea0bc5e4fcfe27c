"""Bad input on the command line is a clear one-line error with exit code 2, never a traceback."""

from __future__ import annotations

import pytest

from asmc_offboard.cli import main

MISSION = "configs/missions/hover.yaml"


@pytest.mark.parametrize("argv, fragment", [
    (["fly", MISSION, "--connect", "foo:bar", "--quiet"], "is not a usable connection URL"),
    (["fly", MISSION, "--connect", "udpin:127.0.0.1:99999", "--quiet"], "port must be 0-65535"),
])
def test_that_a_bad_connection_url_is_named(argv, fragment, capsys, tmp_path):
    argv = [*argv, "--log", str(tmp_path / "log")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--connect" in err and fragment in err and "Traceback" not in err


def test_that_binary_mission_and_config_files_are_refused_by_name(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\xff\xfe\x00bad")
    assert main(["fly", str(bad)]) == 2
    assert f"{bad}: is not UTF-8 text" in capsys.readouterr().err
    assert main(["simulate", "--scenario", "A", "--vehicle", str(bad), "--out", str(tmp_path)]) == 2
    assert "is not UTF-8 text" in capsys.readouterr().err


def test_that_a_flight_refused_before_its_link_leaves_no_logs_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the default log folder is logs/<mission>-<time> under the cwd
    assert main(["fly", "hover", "--connect", "foo:bar", "--quiet"]) == 2
    assert "is not a usable connection URL" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
