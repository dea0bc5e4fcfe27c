"""Session set-up shared by every test module."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

# Hypothesis profiles. "ci" is derandomised: the same examples every run and no example
# database, so every run (CI, .ci/run, a developer's) tests the same cases and a failure
# reproduces exactly. It is the default, and what CI=... or HYPOTHESIS_PROFILE=ci select.
# "explore" (HYPOTHESIS_PROFILE=explore) draws new random examples each run, to hunt for cases
# the fixed set misses. Neither has a deadline: a loaded machine must not fail a test by being slow.
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or "ci")


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile and disk-cache the numba kernels before any test (and any mock subprocess) runs,
    so that no timing-bounded test pays the one-off compilation."""
    from asmc_offboard.warmup import warm_up
    warm_up()


def pytest_collection_modifyitems(config, items):
    """Every test that is neither `e2e` nor `sitl` is `fast`: `pytest -m fast` runs the unit tests
    (no sockets, no processes, simulated time only)."""
    for item in items:
        if item.get_closest_marker("e2e") is None and item.get_closest_marker("sitl") is None:
            item.add_marker(pytest.mark.fast)
