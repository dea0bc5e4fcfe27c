"""Wrong configuration files are rejected with a message naming the file, the key and the range."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from bundled_configs import bundled_controller, bundled_scenario, bundled_vehicle

from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_VEHICLE
from asmc_offboard.errors import ConfigError


def write(tmp_path: Path, data, name="cfg.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


def vehicle_with(**changes):
    data = yaml.safe_load(DEFAULT_VEHICLE.read_text())
    data["vehicle"].update(changes)
    return data


def controller_with(channel, **changes):
    data = yaml.safe_load(DEFAULT_CONTROLLER.read_text())
    data["asmc"]["channels"][channel].update(changes)
    return data


def test_that_default_configs_load_with_spec_values():
    v = bundled_vehicle()
    c = bundled_controller()
    assert (v.mass_kg, v.arm_m, v.izz_kg_m2, v.thrust_coeff) == (0.65, 0.23, 1.3e-2, 3.13e-5)
    z = c.asmc.channel("z")
    assert (z.k1, z.k2, z.c2, z.gamma, z.gamma_max) == (4.0, 4.0, 3.0, 0.2, 4.0)
    assert c.asmc.channel("yaw").c1 == 0.5 and c.asmc.q_sign == 1


@pytest.mark.parametrize("change, key, fragment", [
    (dict(mass_kg=-1.0), "vehicle.mass_kg", "allowed: (0, 100]"),
    (dict(mass_kg="heavy"), "vehicle.mass_kg", "must be a number"),
    (dict(g_m_s2=3.0), "vehicle.g_m_s2", "allowed: [9, 10]"),
    (dict(mass_kg=float("inf")), "vehicle.mass_kg", "= inf is not a finite number"),
    (dict(jr_kg_m2=float("nan")), "vehicle.jr_kg_m2", "= nan is not a finite number"),
    (dict(rotor_limits="yes"), "vehicle.rotor_limits", "true or false"),
    (dict(arm_lenght_m=0.2), "vehicle.arm_lenght_m", "not a known key"),
])
def test_that_bad_vehicle_values_name_file_key_and_range(tmp_path, change, key, fragment):
    path = write(tmp_path, vehicle_with(**change))
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    msg = str(err.value)
    assert str(path) in msg and f"'{key}'" in msg and fragment in msg


def test_that_missing_key_is_named(tmp_path):
    data = vehicle_with()
    del data["vehicle"]["izz_kg_m2"]
    with pytest.raises(ConfigError, match=r"vehicle\.izz_kg_m2'.*missing"):
        load_vehicle(write(tmp_path, data))


@pytest.mark.parametrize("channel, change, key", [
    ("x", dict(k1=0.0), "asmc.channels.x.k1"),
    ("roll", dict(gamma=-0.1), "asmc.channels.roll.gamma"),
    ("z", dict(c_hat0=9.0), "asmc.channels.z.c_hat0"),
])
def test_that_bad_gains_are_rejected(tmp_path, channel, change, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_controller(write(tmp_path, controller_with(channel, **change)))


def test_that_q_sign_must_be_plus_or_minus_one(tmp_path):
    data = controller_with("x")
    data["asmc"]["q_sign"] = 0
    with pytest.raises(ConfigError, match=r"asmc\.q_sign.*allowed: 1, -1"):
        load_controller(write(tmp_path, data))


def test_that_unreadable_and_invalid_files_are_reported(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        load_vehicle(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle(write(tmp_path, "vehicle: [1, 2"))


def test_that_unknown_scenario_lists_the_defined_ones():
    with pytest.raises(ConfigError, match="defined: A, B, C"):
        bundled_scenario("D")


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
@pytest.mark.parametrize("bounds", [{}, {"lo": 0.0, "lo_open": True}, {"hi": 1e9}])
def test_that_a_non_finite_value_is_refused_whatever_the_bounds(value, bounds):
    from asmc_offboard.config import Section

    with pytest.raises(ConfigError, match="is not a finite number"):
        Section({"x": value}, "f.yaml", "s").number("x", **bounds)
