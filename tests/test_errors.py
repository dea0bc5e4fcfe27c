"""The exception hierarchy: distinct outcomes are siblings (STYLE 17), and each maps to its own
exit reason whatever order a handler names them in."""

import pytest

from asmc_offboard import errors
from asmc_offboard.flight.handback import exit_reason
from asmc_offboard.flight.types import ExitReason


def test_that_implausible_telemetry_is_not_a_kind_of_link_timeout():
    assert not issubclass(errors.ImplausibleTelemetry, errors.LinkTimeout)
    assert not issubclass(errors.LinkTimeout, errors.ImplausibleTelemetry)
    assert not issubclass(errors.ImplausibleTelemetry, TimeoutError)


@pytest.mark.parametrize("name", ["ConfigError", "MissionError", "LinkTimeout",
                                  "ImplausibleTelemetry", "LinkTooSlow", "SigningError",
                                  "SigningRequired", "SessionInterrupted", "MissingExtra",
                                  "MockExited", "CommandRejected", "ControlRelinquished",
                                  "VehicleTakenOver", "VehicleAlreadyArmed"])
def test_that_every_error_of_the_package_lives_in_errors_and_is_an_asmc_error(name):
    assert issubclass(getattr(errors, name), errors.AsmcError)


@pytest.mark.parametrize(("exc_type", "reason"), [
    (None, ExitReason.FINISHED),
    (KeyboardInterrupt, ExitReason.INTERRUPTED),
    (errors.ImplausibleTelemetry, ExitReason.SAFETY_BREACH),
    (errors.LinkTimeout, ExitReason.LINK_LOST),
    (errors.CommandRejected, ExitReason.ERROR),
])
def test_that_exit_reason_maps_each_outcome_to_its_own_reason(exc_type, reason):
    assert exit_reason(exc_type) is reason
