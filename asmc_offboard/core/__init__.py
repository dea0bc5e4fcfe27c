"""Compiled math kernels (numba): the Eq. 8 model, the sliding channel, the loops and the batch simulator.

Everything in here is pure math on float64 arrays: no I/O, no clocks, no randomness beyond the
counter-based generator in `noise.py` that is a pure function of (seed, vehicle, step, channel).
The same kernels serve one vehicle (N = 1) and a batch of N vehicles, so there is one implementation.
"""
