"""Session set-up shared by every test module."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile and disk-cache the numba kernels before any test (and any mock subprocess) runs,
    so that no timing-bounded test pays the one-off compilation."""
    from asmc_offboard.warmup import warm_up
    warm_up()
