"""The package carries its defaults: configs and missions are package data found through
importlib.resources, a mission can be named instead of given as a path, and the defaults can be
copied out to edit. (`.ci/run`'s wheel job installs a real wheel outside the checkout.)"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import pytest
from setuptools import find_packages

from asmc_offboard.cli import main
from asmc_offboard.config import load_controller
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULTS_PACKAGE,
    bundled_missions,
    config_dir,
    export_defaults,
    mission_path,
)
from asmc_offboard.errors import ConfigError, MissionError
from asmc_offboard.mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_that_the_package_list_names_every_package_folder_and_the_defaults():
    found = set(find_packages(str(ROOT), include=["asmc_offboard*", "sitl_mock*"]))
    assert set(PYPROJECT["packages"]) == found | {DEFAULTS_PACKAGE}
    assert PYPROJECT["package-dir"] == {DEFAULTS_PACKAGE: "configs"}


def test_that_every_file_in_configs_is_shipped_as_package_data():
    globs = PYPROJECT["package-data"][DEFAULTS_PACKAGE]
    configs = ROOT / "configs"
    files = [p for p in configs.rglob("*") if p.is_file() and "__pycache__" not in p.parts
             and p.name != "__init__.py"]
    assert files
    unshipped = [p for p in files if not any(p.relative_to(configs).match(g) for g in globs)]
    assert unshipped == []


def test_that_the_defaults_are_found_through_importlib_resources():
    assert config_dir() == Path(str(resources.files(DEFAULTS_PACKAGE)))
    assert DEFAULT_CONTROLLER.parent == config_dir()
    assert load_controller(DEFAULT_CONTROLLER).source == str(DEFAULT_CONTROLLER)
    assert set(bundled_missions()) >= {"hover", "rising_circle", "tour"}


@pytest.mark.parametrize("arg", ["rising_circle", "rising_circle.yaml"])
def test_that_a_bundled_mission_is_found_by_its_name(arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing of that name here
    assert load_mission(mission_path(arg)).name == "rising-circle"


def test_that_an_existing_path_wins_over_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    own = tmp_path / "hover.yaml"
    own.write_text((bundled_missions()["tour"]).read_text())
    assert mission_path("hover.yaml") == Path("hover.yaml")


def test_that_an_unknown_mission_names_both_readings_and_the_bundled_ones(tmp_path, capsys,
                                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MissionError, match="neither a mission file nor a bundled mission"):
        mission_path("no_such_mission")
    assert main(["fly", "no_such_mission", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no_such_mission" in err and "rising_circle" in err
    assert not (tmp_path / "logs").exists()


def test_that_export_copies_every_default_and_refuses_to_overwrite(tmp_path, capsys):
    dest = tmp_path / "mine"
    assert main(["configs", "export", str(dest)]) == 0
    assert (dest / "controller.yaml").read_text() == DEFAULT_CONTROLLER.read_text()
    assert (dest / "missions" / "hover.yaml").is_file()
    load_controller(dest / "controller.yaml")
    (dest / "controller.yaml").write_text("edited")
    assert main(["configs", "export", str(dest)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (dest / "controller.yaml").read_text() == "edited"
    with pytest.raises(ConfigError, match="already holds"):
        export_defaults(dest)
    assert main(["configs", "export", str(dest), "--force"]) == 0
    assert (dest / "controller.yaml").read_text() == DEFAULT_CONTROLLER.read_text()
