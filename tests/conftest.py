"""Session set-up shared by every test module."""

from __future__ import annotations

import os
from pathlib import Path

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


ROOT = Path(__file__).resolve().parent.parent
# where the commands write by default: a test writes only under its temporary directories
DEFAULT_OUTPUTS = ("logs", "out")


def _listing() -> dict[str, set[str] | None]:
    """Entries of logs/ and out/ in the checkout (None: the folder does not exist)."""
    return {d: {p.name for p in (ROOT / d).iterdir()} if (ROOT / d).is_dir() else None
            for d in DEFAULT_OUTPUTS}


@pytest.fixture(scope="session", autouse=True)
def writes_only_to_temporary_directories():
    """Fails the run (an error at the end) if a test left a folder or file in the checkout's
    logs/ or out/ (a command run without --log / --out), or created either folder."""
    before = _listing()
    yield
    after = _listing()
    left = {d: sorted((after[d] or set()) - (before[d] or set())) or "created"
            for d in DEFAULT_OUTPUTS if after[d] != before[d] and after[d] is not None
            and (before[d] is None or after[d] - before[d])}
    assert not left, f"tests wrote into the checkout: {left}"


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


@pytest.fixture
def mock_factory(tmp_path):
    """make(autopilot, scenario=None, ideal=False, speedup=None, extra=None): a mock vehicle in its own
    process (tests/e2e_flight.py), logging into tmp_path; every one made is stopped afterwards."""
    from e2e_flight import Mock

    mocks: list[Mock] = []

    def make(autopilot, scenario: str | None = None, ideal: bool = False,
             speedup: float | None = None, extra: list[str] | None = None) -> Mock:
        m = Mock(autopilot, tmp_path, scenario, ideal, speedup, extra)
        mocks.append(m)
        return m

    yield make
    for m in mocks:
        m.stop()
