"""Counter-based Gaussian noise: a pure function of (seed, vehicle, step, channel).

The batch simulator runs vehicles in parallel threads; a shared stateful generator would make
results depend on thread scheduling. Hashing the counters with splitmix64 gives the same numbers
for a vehicle whether it flies alone or in a batch of 1000.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True)
def splitmix64(z):
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform01(seed, vehicle, step, channel):
    """A uniform number in (0, 1) for the given counters."""
    h = splitmix64(np.uint64(seed) * np.uint64(1000003) + np.uint64(vehicle))
    h = splitmix64(h ^ (np.uint64(step) * np.uint64(64) + np.uint64(channel)))
    return (float(h >> np.uint64(11)) + 0.5) / 9007199254740992.0


@njit(cache=True)
def gaussian(seed, vehicle, step, channel):
    """A standard normal number (Box-Muller on two counter-derived uniforms)."""
    u1 = uniform01(seed, vehicle, step, 2 * channel)
    u2 = uniform01(seed, vehicle, step, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
