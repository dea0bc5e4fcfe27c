"""The bundled default configs, loaded explicitly for the tests.

The library resolves no defaults (docs/architecture.md, rule 1: only the command lines do), so a
test that flies the bundled vehicle, controller, scenarios, offboard settings, realism model or
sweep ranges asks for them here, by name.
"""

from __future__ import annotations

from asmc_offboard.config import ControllerConfig, VehicleParams, load_controller, load_vehicle
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_OFFBOARD,
    DEFAULT_REALISM,
    DEFAULT_SCENARIOS,
    DEFAULT_SWEEP,
    DEFAULT_VEHICLE,
)


def bundled_vehicle() -> VehicleParams:
    return load_vehicle(DEFAULT_VEHICLE)


def bundled_controller() -> ControllerConfig:
    return load_controller(DEFAULT_CONTROLLER)


def bundled_scenario(name: str):  # -> sim.scenarios.Scenario
    """Scenario ``name`` of the bundled scenarios.yaml on the bundled vehicle's mass."""
    from asmc_offboard.sim.scenarios import load_scenario

    return load_scenario(name, DEFAULT_SCENARIOS, nominal_mass_kg=bundled_vehicle().mass_kg)


def bundled_offboard(**session_overrides: object):  # -> flight.settings.OffboardConfig
    from asmc_offboard.flight.settings import load_offboard

    return load_offboard(DEFAULT_OFFBOARD, **session_overrides)


def bundled_realism(personality: str):  # -> sitl_mock.realism.RealismModel
    from sitl_mock.realism import load_realism

    return load_realism(personality, DEFAULT_REALISM)


def bundled_sweep():  # -> sim.sweep.SweepRanges
    from asmc_offboard.sim.sweep import load_sweep_config

    return load_sweep_config(DEFAULT_SWEEP)


def bundled_mock_options(**options: object):  # -> sitl_mock.options.MockOptions
    """MockOptions(**options) flying the bundled configs (as `sitl-mock` does) unless
    ``options`` names its own."""
    from sitl_mock.cli import bundled_configs
    from sitl_mock.options import MockOptions

    return MockOptions(**{**bundled_configs(), **options})
